# The point map plus a TSDF volume, exported as mesh.ply.
defaults:
  - points
  - _self_
tsdf: true
