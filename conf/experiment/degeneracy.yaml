# @package _global_
# Degeneracy-aware odometry fusion on and off, for the two ICP variants on the five minirooms, where it lowered the
# mean ATE, and three houses, where it raised icp's (registration only:
# the trajectories' ATE and RPE in each job's metrics.json; reports/registration_options.md, "Degenerate motions"):
#   semmap run -m +experiment=degeneracy
# One 300-frame ATE moves by centimetres with tiny differences, so read the means over the scenes.
defaults:
  - override /hydra/launcher: processes
  - override /detector: none

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      scene: miniroom_1,miniroom_2,miniroom_3,miniroom_4,miniroom_5,house_1,house_2,house_3
      registration: icp,fgr_icp
      registration.prior.degeneracy_ratio: 0,0.003
  sweep:
    dir: outputs/multirun/degeneracy/${now:%Y-%m-%d_%H-%M-%S}
