# A 640x480 Kinect-like RGB-D camera with its depth and colour noise.
width: 640
height: 480
fx: 525.0
fy: 525.0
cx: 319.5
cy: 239.5
noise:
  enabled: true
