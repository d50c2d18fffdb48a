# A random room over all 30 classes (training data; never a twin layout). Pick the layout with
# scene.layout_seed=N; the name follows it.
name: random_${scene.layout_seed}
kind: random
layout_seed: 0
