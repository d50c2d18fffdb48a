# Voxel-hashed coloured point map (memory bounded by the scene).
voxel_size: 0.02
max_depth: 5.0
stride: 2
point_budget: 500000
tsdf: false
