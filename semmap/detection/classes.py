"""The classes detectors score: BenchBot's 30 object classes and background, in one module of their own.

Kept apart from ``semmap.detection.base`` so that the helpers ``base`` uses (the class priors) read the class
list without importing the detector interface back.
"""

from __future__ import annotations

from semmap.io.benchbot import DEFAULT_CLASS_LIST

#: The classes a detector scores, background last (the order of BenchBot's ``DEFAULT_CLASS_LIST``).
CLASS_LIST: tuple[str, ...] = DEFAULT_CLASS_LIST
#: The object classes (``CLASS_LIST`` without background).
OBJECT_CLASSES: tuple[str, ...] = tuple(c for c in CLASS_LIST if c != "background")
