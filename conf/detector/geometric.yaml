# No learning in the segmentation: floor and walls removed (RANSAC planes), clusters boxed, each classified
# by a small shape-and-colour classifier trained on random rooms (experiments/train_geometric.py).
name: geometric
