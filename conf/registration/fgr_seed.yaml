# The student report's Algorithm 1 as written: FGR with FPFH between the accumulated map (full clouds merged)
# and each new frame, no guard. Its voxel size 8e-5 was in millimetre-scaled units: 8 cm in metres.
method: fgr_seed
fgr:
  seed_voxel_size: 0.08
