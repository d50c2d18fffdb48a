"""How many threads or processes semmap's parallel work takes by default: OpenMP's count as the process started.

A sweep runs its jobs with ``OMP_NUM_THREADS=1`` each, so a job's own parallel work (small_gicp's per-point loops,
the frames rendered ahead) stays on its one core; ``semmap run`` alone takes every core it may run on. This is
read once, at import, before ``semmap run`` sets ``OMP_NUM_THREADS=1`` for Open3D
(``semmap.pipeline.openmp_threads``).
"""

from __future__ import annotations

import os


def default_threads(environ=os.environ) -> int:
    """The threads OpenMP takes by default: ``OMP_NUM_THREADS`` where it is set (a sweep sets 1 per job), else
    every core this process may run on."""
    try:
        return max(int(environ["OMP_NUM_THREADS"].split(",")[0]), 1)
    except (KeyError, ValueError):
        return len(os.sched_getaffinity(0))


#: ``default_threads()`` as the process started.
DEFAULT_THREADS = default_threads()
