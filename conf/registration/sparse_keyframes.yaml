# ICP for sparse keyframes from a real Kinect without odometry, such as the bundled TUM fr3/cabinet's (0.67 s
# apart: median step 0.155 m and 6.7 degrees, at most 0.23 m and 17 degrees). `registration.method=multiway`
# runs the pose graph on the same settings. What each setting changed: reports/tum_cabinet.md.
method: icp
clouds:
  # the Kinect's floor is not flat in its depth and turned every step too far; snapped flat it does not
  snap_planes: 1
  # few frames: fine clouds are affordable, each point the mean of a 3x3 pixel block (the Kinect's depth noise
  # averaged before the voxel grid: reports/tum_cabinet.md, "Registration with the preset's settings")
  voxel_size: 0.015
  stride: 3
  average_blocks: true
  # (with icp.scales and the guard below) no odometry: a constant-velocity guess is up to 15 cm and 17
  # degrees off at this spacing, so ICP's first pass reaches 16 cm (8 cm clouds) and the guard allows what the
  # sequence moves
  distance_voxels: 2.0
icp:
  # coloured ICP's photometric term keeps a yaw bias on these frames even with the floor snapped
  method: point_to_plane
  scales: [5.33, 2.0, 1.0]
  # ICP (icp, fgr_icp, multiway's streaming) also from the previous pose: a constant-velocity guess refused
  # once lost the track for good
  from_previous: true
guard:
  max_jump_m: 0.5
  max_jump_deg: 30.0
multiway:
  # each keyframe joined to the next ten, and edges pruned only beyond 10 cm of disagreement
  graph_window: 10
  graph_distance_m: 0.1
anchor:
  # keyframe 0's motion-capture pose is tilted about 2 degrees against its floor: level it on the floor
  level_initial_pose: true
