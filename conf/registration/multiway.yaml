# ICP odometry, then a pose graph with loop closures between keyframes, optimised globally. Its clouds keep every
# second pixel: averaged pixel blocks made it faster but less accurate on the minirooms (reports/registration.md,
# "The ICP family on a persistent local model").
method: multiway
