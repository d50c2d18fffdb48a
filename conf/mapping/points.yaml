# Voxel-hashed coloured point map (memory bounded by the scene).
voxel_size: 0.02
max_depth: 5.0
stride: 2
point_budget: 500000
tsdf: false
# Every prune_after frames, voxels hit in one frame only, at least prune_after frames ago, are deleted as
# sensor noise (0 keeps every voxel): the map stops growing once the scene is seen.
prune_after: 50
