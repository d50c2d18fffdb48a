# Voxel-hashed coloured point map (memory bounded by the scene).
voxel_size: 0.02
max_depth: 5.0
stride: 2
point_budget: 500000
tsdf: false
# Every prune_after frames, voxels hit in one frame only, at least prune_after frames ago, are deleted as
# sensor noise, so the map almost stops growing once the scene is seen (50 in experiments/bench_mapping.py).
# 0 keeps every voxel: the learned detectors were trained on such maps.
prune_after: 0
