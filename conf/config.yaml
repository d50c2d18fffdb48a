# `semmap run`: frames from a scene, registered into the world frame, fused into a map, scored.
#   semmap run scene=miniroom_1 registration=fgr_icp
#   semmap run -m registration=gt,icp,fgr_icp mapping.voxel_size=0.02,0.05
defaults:
  - scene: miniroom_1
  - path: active
  - sensor: kinect
  - registration: fgr_icp
  - mapping: points
  - _self_

seed: 0
max_frames: 0
progress: true

hydra:
  run:
    dir: outputs/run/${scene.name}/${registration.method}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    subdir: ${hydra:job.num}_${hydra:job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [progress]
