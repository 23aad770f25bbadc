1
missing.jpg 0 0 1
