# The same camera without any noise: exact depth and colour, for tests and ceilings.
defaults:
  - kinect
  - _self_
noise:
  enabled: false
