# Coloured ICP (registration.icp.method=point_to_plane for the geometric one) onto the local map from the odometry prior.
method: icp
