# `semmap scene render`: render a synthetic scene along a robot path into a sequence folder.
#   semmap scene render scene=miniroom_1 path=active out=DIR
defaults:
  - render_schema   # semmap.sources.synthetic.generate.RenderJob: every field typed and overridable
  - scene: miniroom_1
  - path: active
  - sensor: kinect
  - _self_

seed: 0
out: outputs/scenes/${scene.name}_${path.kind}
