# @package _global_
# Scene change detection on every consecutive pair of twins (miniroom:1->2 ... 4->5, house:1->2 ... 4->5):
#   semmap run -m +experiment=scd_pairs
#   semmap table outputs/multirun/scd_pairs/<time>
defaults:
  - override /task: scd
  - override /hydra/launcher: processes

scene_after: next

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      scene: miniroom_1,miniroom_2,miniroom_3,miniroom_4,house_1,house_2,house_3,house_4
  sweep:
    dir: outputs/multirun/scd_pairs/${now:%Y-%m-%d_%H-%M-%S}
