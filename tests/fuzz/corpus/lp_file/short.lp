2
a.jpg 0 0 1
