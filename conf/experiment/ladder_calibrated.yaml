# @package _global_
# Table 1 ladder, step 4: ... and calibrated label probabilities (each object's class histogram) instead of
# its top class at 0.9. semmap run +experiment=ladder_calibrated
defaults:
  - ladder_all_classes
  - _self_

detector:
  labels: calibrated
