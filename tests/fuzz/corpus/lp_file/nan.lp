1
a.jpg 0 nan 1
