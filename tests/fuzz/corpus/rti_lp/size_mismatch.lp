2
img_001.jpg 0 0 1
small.png 0 0 1
