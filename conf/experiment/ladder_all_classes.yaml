# @package _global_
# Table 1 ladder, step 3: ... and a detector for all 30 classes instead of SUN RGB-D's 5.
# semmap run +experiment=ladder_all_classes
defaults:
  - ladder_icp
  - _self_

detector:
  classes: []
