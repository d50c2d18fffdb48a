# @package _global_
# Voxel sizes against OMQ and ATE: semmap run -m +experiment=voxel_sizes
# The map's voxel (what the map-based geometric detector sees) and the registration clouds' voxel (what
# fgr_icp aligns; the report's FGR used 8 cm), swept together.
defaults:
  - override /hydra/launcher: processes
  - override /detector: geometric

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      mapping.voxel_size: 0.01,0.02,0.03,0.05
      registration.clouds.voxel_size: 0.02,0.03,0.05,0.08
  sweep:
    dir: outputs/multirun/voxel_sizes/${now:%Y-%m-%d_%H-%M-%S}
