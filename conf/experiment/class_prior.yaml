# @package _global_
# The class prior off and on (BenchBot's class mix, each scene's own ground truth left out) for the map-only
# detectors on the ten twins, ground-truth poses (reports/detectors.md, "Settings"):
#   semmap run -m +experiment=class_prior
# then `semmap table DIR` for the OMQ per job.
defaults:
  - override /hydra/launcher: processes
  - override /registration: gt

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      scene: miniroom_1,miniroom_2,miniroom_3,miniroom_4,miniroom_5,house_1,house_2,house_3,house_4,house_5
      detector: geometric,bev
      detector.class_prior: none,benchbot
  sweep:
    dir: outputs/multirun/class_prior/${now:%Y-%m-%d_%H-%M-%S}
