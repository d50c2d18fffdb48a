# Open3D RGB-D odometry (hybrid photometric + geometric) between consecutive frames.
method: rgbd_odometry
