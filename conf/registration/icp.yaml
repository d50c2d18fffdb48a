# Coloured ICP (registration.icp.method=point_to_plane for the geometric one) onto the local map from the odometry prior.
method: icp
clouds:
  # One point per 3x3 pixel block, the mean of its pixels': lower ATE on the minirooms and smaller clouds
  # (reports/registration.md, "The ICP family on a persistent local model").
  stride: 3
  average_blocks: true
