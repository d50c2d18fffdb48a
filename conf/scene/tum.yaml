# @package _global_
# Any TUM RGB-D sequence: semmap run scene=tum scene.root=DIR, DIR in TUM's download layout or the keyframe
# layout (semmap.sources.tum). A real camera has no renderer masks, so lift2d runs the bundled 2D segmenter on its
# RGB-D (detector.mask_provider=learned; a provider of yours: detector.mask_provider=module:Class); the map-only
# detectors (detector=geometric, bev, ensemble) need no masks either.
scene:
  name: tum
  kind: tum
  root: ""
detector:
  mask_provider: learned
