1
a.jpg 0 0 0
