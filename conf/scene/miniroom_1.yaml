# Synthetic twin of BenchBot's miniroom:1, laid out from its real ground-truth object map.
name: miniroom_1
kind: twin
environment: "miniroom:1"
