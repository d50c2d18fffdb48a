# Synthetic twin of BenchBot's house:1, laid out from its real ground-truth object map.
name: house_1
kind: twin
environment: "house:1"
