# A closed smooth loop through the free space at constant speed, looking slightly inwards.
kind: smooth
max_frames: 300
spacing: 0.05
