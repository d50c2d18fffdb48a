# Map-only detectors combined by class: bev and geometric run on the same map points, and each class is
# reported by the member it is routed to (semmap/data/models/ensemble/, fitted on random validation rooms
# by experiments/fit_ensemble.py; detector.weights names another routing file).
name: ensemble
