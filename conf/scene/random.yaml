# A random room over all 30 classes (training data; never a twin layout). Pick the layout with
# scene.layout_seed=N; the name follows it. The ranges it is drawn from are scene.random_room.*
# (semmap.sources.synthetic.random_scene.RandomRoomConfig), e.g. scene.random_room.benchbot_class_share=0.
name: random_${scene.layout_seed}
kind: random
layout_seed: 0
