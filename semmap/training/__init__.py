"""What the training and evaluation scripts in ``experiments/`` share: the learned detectors' data, training
and provenance.

Every learned model is fitted on random rooms only, never on a twin, so the twins stay a test:

- ``rooms``: the random rooms' fused maps (rendered once, cached) with their ground truth, the seed splits;
- ``augment``: a fresh view of a room for each training step;
- ``evaluate``: OMQ of a learned detector on random rooms, and the label calibration fitted to OMQ's matches;
- ``cards``: the model card and note a run writes beside its weights;
- ``options``: the command-line options the scripts share and the start of a run;
- ``bev``, ``votenet``, ``geometric``, ``ensemble``, ``calibration``: each model's training or fit.

This package sits above the pipeline's stages: it imports them, and no stage imports it
(``tests/test_imports.py``).
"""
