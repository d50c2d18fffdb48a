# VGICP tracking (small_gicp) against a persistent Gaussian voxel model, fused with the odometry; a keyframe pose
# graph closed online when the camera comes back to a place (registration.online.* sets it).
method: online
