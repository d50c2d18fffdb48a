"""semmap: a research workbench for object-level 3D semantic mapping from RGB-D.

A robot's RGB-D frames become a map of object cuboids with class probabilities, scored with BenchBot's
Object Map Quality (OMQ). One module per pipeline stage; typed values (``semmap.types``) between them.
"""

__version__ = "0.1.0"
