# Real Kinect data: 58 keyframes of TUM RGB-D fr3/cabinet with motion-capture poses (bundled).
name: tum_fr3_cabinet
kind: tum
root: ""
