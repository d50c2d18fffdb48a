# @package _global_
# The student report's pipeline as faithfully as semmap can express it: semmap run +experiment=report_pipeline
# - registration: its Algorithm 1 (FGR with FPFH between the accumulated map and each new frame, no guard,
#   8 cm voxels) started from a hard-coded camera-to-world matrix instead of the known start pose;
# - detection: a detector that knows only the 5 challenge classes of SUN RGB-D's 10 (bed, table, couch,
#   chair, toilet) and labels each box with its top class at 0.9, nothing else. semmap has no trained
#   VoteNet yet, so lift2d's degraded masks stand in for it: the class set and the labels are the report's,
#   the boxes are better than its bottom-centred, rotation-dropped VoteNet boxes.
defaults:
  - override /registration: fgr_seed
  - override /detector: lift2d

registration:
  anchor:
    kind: fixed
detector:
  classes: [bed, table, couch, chair, toilet]
  labels: one_hot
  one_hot_confidence: 0.9
mapping:
  point_budget: 500000

hydra:
  run:
    dir: outputs/run/report_pipeline/${scene.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/report_pipeline/${now:%Y-%m-%d_%H-%M-%S}
