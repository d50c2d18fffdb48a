# @package _global_
# Every detector on ground-truth poses, then on fgr_icp: semmap run -m +experiment=detectors
defaults:
  - override /hydra/launcher: processes

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      detector: oracle,lift2d,geometric,bev,votenet,ensemble
      registration: gt,fgr_icp
  sweep:
    dir: outputs/multirun/detectors/${now:%Y-%m-%d_%H-%M-%S}
