# Synthetic twin of BenchBot's miniroom:4, laid out from its real ground-truth object map.
name: miniroom_4
kind: twin
environment: "miniroom:4"
