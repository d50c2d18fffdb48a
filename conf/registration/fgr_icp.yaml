# Coloured ICP onto the local map from the prior; FGR onto the last keyframe where a new keyframe is due, after a
# refused step, or where ICP alone fails the guard (relocalisation), its result seeding ICP; the better fit is kept.
method: fgr_icp
clouds:
  # One point per 3x3 pixel block, the mean of its pixels': lower ATE on the minirooms and smaller clouds
  # (reports/registration.md, "The ICP family on a persistent local model").
  stride: 3
  average_blocks: true
