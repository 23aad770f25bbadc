1
img_001.jpg 0 0 0.5
