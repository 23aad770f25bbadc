2
img_001.jpg 0,0,1
img_002.jpg 1e400 0 1
