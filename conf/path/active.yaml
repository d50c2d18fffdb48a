# The student report's active path: a 360 degree turn in 10 degree steps, then 0.5 m moves and 10 degree
# turns exploring the free space, one frame per action.
kind: active
max_frames: 300
step: 0.5
turn_deg: 10.0
