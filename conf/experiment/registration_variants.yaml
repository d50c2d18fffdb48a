# @package _global_
# Every registration variant on one scene, detected by the oracle so OMQ shows the mapping loss alone:
#   semmap run -m +experiment=registration_variants
# fgr_seed is the report's Algorithm 1 (unguarded FGR against the growing map); gt is the ceiling.
defaults:
  - override /hydra/launcher: processes
  - override /detector: oracle

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      registration: gt,dead_reckoning,fgr_seed,fgr,fgr_icp,icp,rgbd_odometry,multiway,online
  sweep:
    dir: outputs/multirun/registration_variants/${now:%Y-%m-%d_%H-%M-%S}
