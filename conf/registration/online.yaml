# VGICP tracking (small_gicp) against a persistent Gaussian voxel model, fused with the odometry; a keyframe pose
# graph closed online when the camera comes back to a place (registration.online.* sets it).
method: online
clouds:
  # Depth out to 4 m, the Kinect's rated range: within 3 m a camera in a large room often sees only floor, which
  # leaves the heading to the odometry (reports/registration.md, "Depth range and odometry calibration").
  # Without odometry, from guesses many degrees off, clouds to 3 m converge where these do not: set
  # registration.clouds.max_depth=3.0 there.
  max_depth: 4.0
  # One point per 3x3 pixel block, the mean of its pixels': the depth noise averaged before the voxel grid, and
  # smaller clouds (reports/registration.md, "The default (online) on every twin").
  stride: 3
  average_blocks: true
prior:
  # The odometry's heading drift, fitted from the registered steps and removed from its prior.
  odometry_calibration: true
