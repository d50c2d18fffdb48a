# FGR onto the local map, then coloured ICP refinement (from the odometry prior when FGR is rejected).
method: fgr_icp
