# Synthetic twin of BenchBot's miniroom:3, laid out from its real ground-truth object map.
name: miniroom_3
kind: twin
environment: "miniroom:3"
