# BenchBot's passive path: the ground-truth file's trajectory_poses.
kind: passive
max_frames: 1000
