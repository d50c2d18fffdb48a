# The odometry (BenchBot dead_reckoning task), anchored at the known initial pose.
method: dead_reckoning
