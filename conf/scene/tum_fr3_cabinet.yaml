# @package _global_
# Real Kinect data: 58 keyframes of TUM RGB-D fr3/cabinet with motion-capture poses (bundled). Register them
# with registration=sparse_keyframes (ICP; registration.method=multiway for the pose graph): the default,
# online, loses these sparse keyframes without odometry (reports/tum_cabinet.md).
scene:
  name: tum_fr3_cabinet
  kind: tum
  root: ""
detector:
  # a real camera has no renderer masks: lift2d reads the sequence's bundled YOLO boxes instead
  mask_provider: tum_yolo
