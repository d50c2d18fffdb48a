# @package _global_
# Table 1 ladder, step 2: ... and registration by guarded FGR onto a local map refined by coloured ICP
# (fgr_icp) instead of the report's unguarded FGR against the whole map. semmap run +experiment=ladder_icp
defaults:
  - ladder_anchored
  - _self_

registration:
  method: fgr_icp
