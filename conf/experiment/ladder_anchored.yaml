# @package _global_
# Table 1 ladder, step 1: the report's pipeline, anchored at the known start pose instead of its hard-coded
# camera-to-world matrix. semmap run +experiment=ladder_anchored
defaults:
  - report_pipeline
  - _self_

registration:
  anchor:
    kind: initial_pose
