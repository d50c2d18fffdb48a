# Any TUM RGB-D sequence: semmap run scene=tum scene.root=DIR, DIR in TUM's download layout or the keyframe
# layout (semmap.sources.tum). A real camera has no renderer masks: run a map-only detector (detector=geometric, bev,
# ensemble) or lift2d with the learned segmenter (detector.mask_provider=learned) or a mask provider of yours
# (detector.mask_provider=module:Class).
name: tum
kind: tum
root: ""
