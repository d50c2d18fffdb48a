# Synthetic twin of BenchBot's miniroom:5, laid out from its real ground-truth object map.
name: miniroom_5
kind: twin
environment: "miniroom:5"
