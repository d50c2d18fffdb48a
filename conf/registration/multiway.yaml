# ICP odometry, then a pose graph with loop closures between keyframes, optimised globally.
method: multiway
