# @package _global_
# Settings that suit one scene better than the defaults, applied after the groups (optional: most scenes have none).
# Real Kinect depth beyond 3 m (the far floor at grazing angles) misleads ICP on this sequence: with ground-truth
# neighbours and a constant-velocity prior, the per-step error of icp rose from a median of 2.4 cm (3 m) to
# 5.0 cm (5 m); the twins' default of 5 m keeps their far walls.
registration:
  max_depth: 3.0
