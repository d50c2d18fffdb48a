# VGICP tracking (small_gicp) against a persistent Gaussian voxel model, fused with the odometry; a keyframe pose
# graph closed online when the camera comes back to a place (registration.online.* sets it).
method: online
clouds:
  # Depth out to 4.5 m: within 3 m a camera in a large room often sees only floor, which leaves the heading to
  # the odometry; farther, the Kinect's depth noise outgrows the model's correspondence distance
  # (reports/registration.md, "Depth range and odometry calibration").
  max_depth: 4.5
prior:
  # The odometry's heading drift, fitted from the registered steps and removed from its prior.
  odometry_calibration: true
