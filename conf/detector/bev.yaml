# Learned, map-only: the fused map as a bird's-eye-view grid (5 cm cells; height slices, colour) into a small
# 2D CNN with CenterPoint-style heads (a heatmap per class, axis-aligned box regression). Trained on random
# rooms only (experiments/train_detector.py); weights semmap/data/models/bev/. The CPU's learned detector.
name: bev
