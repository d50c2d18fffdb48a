# Synthetic twin of BenchBot's house:3, laid out from its real ground-truth object map.
name: house_3
kind: twin
environment: "house:3"
