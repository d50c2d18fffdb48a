# A frontier explorer with the active path's actions (the spin, 0.5 m moves, 10 degree turns; one frame per
# action): each decision takes the turn, or turn and step, that brings the most unseen floor (within
# view_range and view_fov_deg) into view per frame; when none brings explore_min_gain_m2 (m^2 a frame), it
# drives to the nearest edge of the seen floor. When the floor is covered it starts the next of explore_passes
# coverage passes (everything unseen again, from where it stands) or stops; it also stops at max_frames.
kind: explore
max_frames: 1000
step: 0.5
turn_deg: 10.0
view_range: 4.0
view_fov_deg: 60.0
explore_min_gain_m2: 0.5
explore_passes: 2
