# Hydra's Ray launcher pointed at a running Ray cluster: semmap run -m hydra/launcher=ray_cluster ...
# The address comes from RAY_ADDRESS (or hydra.launcher.ray.init.address=HOST:PORT). The plugin's own
# `ray` option sizes an object store, which Ray refuses when joining an existing cluster; this one does not.
# Each job asks for one CPU; a job's OpenMP threads follow that (semmap.app caps them at one per job).
defaults:
  - ray

ray:
  init:
    address: ${oc.env:RAY_ADDRESS,null}
    object_store_memory: null
  remote:
    num_cpus: 1
