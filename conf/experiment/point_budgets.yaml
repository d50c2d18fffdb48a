# @package _global_
# Points handed to the map-based detector against OMQ: semmap run -m +experiment=point_budgets
# (the report fed VoteNet 500,000 points). Ground-truth poses, so only the budget varies.
defaults:
  - override /hydra/launcher: processes
  - override /registration: gt
  - override /detector: geometric

hydra:
  launcher:
    n_jobs: 2
  sweeper:
    params:
      mapping.point_budget: 20000,50000,100000,200000,500000,1000000
  sweep:
    dir: outputs/multirun/point_budgets/${now:%Y-%m-%d_%H-%M-%S}
