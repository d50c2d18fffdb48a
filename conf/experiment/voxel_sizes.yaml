# @package _global_
# Map voxel size against OMQ and ATE: semmap run -m +experiment=voxel_sizes
# The map (and the detector's per-object fusion) at 1-8 cm; registration as configured (fgr_icp).
defaults:
  - override /hydra/launcher: joblib
  - override /detector: lift2d

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      mapping.voxel_size: 0.01,0.02,0.03,0.05,0.08
      detector.voxel_size: 0.01,0.02
  sweep:
    dir: outputs/multirun/voxel_sizes/${now:%Y-%m-%d_%H-%M-%S}
