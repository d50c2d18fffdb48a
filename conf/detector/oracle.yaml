# The renderer's ground-truth instance masks fused through the estimated poses: the ceiling that the map's
# registration error (and the path's partial views) allow. Synthetic scenes only.
name: oracle
