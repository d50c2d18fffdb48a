# FGR onto the local map, then coloured ICP refinement from FGR's result and from the prior; the better fit is kept.
method: fgr_icp
