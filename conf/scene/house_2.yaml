# Synthetic twin of BenchBot's house:2, laid out from its real ground-truth object map.
name: house_2
kind: twin
environment: "house:2"
