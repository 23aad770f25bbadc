2
C:\\rti\\my photo 1.jpg 0.1 0.2 0.97
my photo 2.jpg	-0.1	0.2	0.97
