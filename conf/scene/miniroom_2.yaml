# Synthetic twin of BenchBot's miniroom:2, laid out from its real ground-truth object map.
name: miniroom_2
kind: twin
environment: "miniroom:2"
