# FGR (FPFH) of each frame onto a local map of the last frames, guarded by fitness and jump checks.
method: fgr
