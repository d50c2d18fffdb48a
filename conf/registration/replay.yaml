# Replay poses from a TUM trajectory file (another run's trajectory_est.txt, or any SLAM system's output in
# the world frame), matched by timestamp: compare detectors or mappings on the same estimated poses.
#   semmap run registration=replay registration.replay.trajectory=outputs/run/.../trajectory_est.txt detector=lift2d
method: replay
replay:
  trajectory: ""   # required: registration.replay.trajectory=PATH
