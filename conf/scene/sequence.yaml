# @package _global_
# A semmap sequence folder (the layout semmap scene render writes; docs/data.md): semmap run scene=sequence
# scene.root=DIR. A user's own recording in that layout has no renderer masks, so lift2d runs the bundled 2D
# segmenter on its RGB-D (a rendered folder keeps its masks: detector.mask_provider=degraded_renderer reads them).
scene:
  name: sequence
  kind: sequence
  root: ""
detector:
  mask_provider: learned
