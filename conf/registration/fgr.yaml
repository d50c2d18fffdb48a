# FGR (FPFH) of each frame onto the last keyframe (its FPFH computed once), guarded by fitness and jump checks.
method: fgr
