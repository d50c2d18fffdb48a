# Synthetic twin of BenchBot's house:5, laid out from its real ground-truth object map.
name: house_5
kind: twin
environment: "house:5"
