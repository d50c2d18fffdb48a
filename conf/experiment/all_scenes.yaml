# @package _global_
# The ten twins (BenchBot's develop scenes): semmap run -m +experiment=all_scenes
defaults:
  - override /hydra/launcher: processes

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      scene: miniroom_1,miniroom_2,miniroom_3,miniroom_4,miniroom_5,house_1,house_2,house_3,house_4,house_5
  sweep:
    dir: outputs/multirun/all_scenes/${now:%Y-%m-%d_%H-%M-%S}
