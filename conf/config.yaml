# `semmap run`: frames from a scene, registered into the world frame, fused into a map, detected, scored.
#   semmap run scene=miniroom_1 registration=fgr_icp detector=lift2d
#   semmap run -m registration=gt,online,fgr_icp mapping.voxel_size=0.02,0.05
#   semmap run -m +experiment=registration_variants
defaults:
  - pipeline_schema   # semmap.pipeline.PipelineConfig: every field typed and overridable
  - scene: miniroom_1
  - path: active
  - sensor: kinect
  - registration: online
  - mapping: points
  - detector: lift2d
  - task: semantic_slam
  - _self_

seed: 0
max_frames: 0
progress: true
# Skip a job whose run directory already holds a finished run of the same config (sweep re-runs).
resume: true

# Rerun recording (recording.rrd in the run directory; open it with `rerun DIR/recording.rrd`).
record:
  enabled: true
  frame_stride: 5
  image_scale: 0.5

hydra:
  callbacks:
    progress:
      _target_: semmap.app.SweepProgress
  run:
    dir: outputs/run/${scene.name}/${registration.method}_${detector.name}/${now:%Y-%m-%d_%H-%M-%S}
  sweep:
    dir: outputs/multirun/${now:%Y-%m-%d_%H-%M-%S}
    # Named by the job's overrides alone, so a re-run (or a partial re-run) of a sweep finds each job's folder.
    subdir: ${hydra:job.override_dirname}
  job:
    chdir: false
    config:
      override_dirname:
        exclude_keys: [progress, resume]
