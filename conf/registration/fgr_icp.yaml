# Coloured ICP onto the local map from the prior; FGR onto the last keyframe where a new keyframe is due, after a
# refused step, or where ICP alone fails the guard (relocalisation), its result seeding ICP; the better fit is kept.
method: fgr_icp
