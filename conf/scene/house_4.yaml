# Synthetic twin of BenchBot's house:4, laid out from its real ground-truth object map.
name: house_4
kind: twin
environment: "house:4"
