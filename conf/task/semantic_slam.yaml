# BenchBot's semantic SLAM: map one scene and report its objects (object_map results).
name: semantic_slam
