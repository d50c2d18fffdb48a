"""Rendering ahead: a render job's frames made by worker processes, in order, while the run works on earlier ones.

Rendering a twin's frame (ray casting, shading, the sensor model) costs more than registering it, and the run's
registration and mapping would otherwise wait for it frame by frame. ``RenderAhead`` starts ``workers``
processes (``work``, each in a new interpreter); each builds the job's scene once and renders every
``workers``-th of the frames the run will ask for, stores each in the frame cache itself (compression included)
and hands it to the run through a pipe, one frame ahead of it (a pipe holds far less than a frame, so a worker
waits for the run to take one before it renders the next after it). The frames are those the run's own process
renders: a frame's noise is seeded by (seed, index) alone (``Renderer.frame``) and ray casting keeps no state
between rays (``tests/sources/test_frame_cache.py`` compares them bit for bit).

Workers are new interpreters, not forks: the run may already hold Open3D's, OpenMP's and TBB's threads, which a
forked child would inherit as locks held by threads that do not exist; and, unlike ``multiprocessing``'s spawn,
a new interpreter does not import the caller's ``__main__``, so a script calling ``semmap.pipeline.run`` needs
no ``if __name__ == "__main__"`` guard. Each worker runs its OpenMP and OpenBLAS loops on one thread
(``WORKER_THREADS``). A frame asked for out of turn, or a worker that stops, ends the rendering ahead:
the run renders the rest itself, as it would without workers.
"""

from __future__ import annotations

import logging
import os
import pickle
import subprocess
import sys
import weakref
from collections import deque
from pathlib import Path

from semmap.sources.synthetic.cache import write_frame
from semmap.types import Frame

log = logging.getLogger(__name__)
#: Fewer frames to render than this per worker are rendered in the run's own process: a worker's start (its
#: imports and the scene) costs a few frames' time.
MIN_FRAMES_PER_WORKER = 10
#: A worker's environment is the run's with these: OpenMP and OpenBLAS on one thread, as the workers are the
#: parallelism (threads spinning in each would contend for the cores the other workers and the run need).
WORKER_THREADS = {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}


class RenderAhead:
    """Frames ``indices`` of ``job`` rendered by ``workers`` processes (and stored in ``folder``, a frame cache
    entry, when given), the i-th of them by worker ``i % workers``; ``take(i)`` hands over frame ``i``."""

    def __init__(self, job, indices: list[int], workers: int, folder: Path | None = None):
        self._turns = {index: position % workers for position, index in enumerate(indices)}
        self._next = [deque(indices[w::workers]) for w in range(workers)]   # each worker's frames still to come
        self._workers = []
        for w in range(workers):
            worker = subprocess.Popen([sys.executable, "-c", f"from {__name__} import work; work()"],
                                      stdin=subprocess.PIPE, stdout=subprocess.PIPE,
                                      env={**os.environ, **WORKER_THREADS})
            pickle.dump((job, list(self._next[w]), None if folder is None else str(folder)), worker.stdin)
            worker.stdin.close()
            self._workers.append(worker)
        self._finalizer = weakref.finalize(self, _stop, self._workers)
        log.info("rendering %d frames in %d worker processes, ahead of the run", len(indices), workers)

    def take(self, index: int) -> Frame | None:
        """Frame ``index`` from its worker (waiting for it while it renders), or None where it was not rendered
        ahead or is asked for out of turn: the caller renders it then."""
        w = self._turns.pop(index, None)
        if w is None or not self._workers:
            return None
        if self._next[w][0] != index:
            log.info("frame %d asked for out of turn: the run renders the rest of its frames itself", index)
            self.close()
            return None
        self._next[w].popleft()
        try:
            frame = pickle.load(self._workers[w].stdout)
        except (EOFError, OSError, pickle.UnpicklingError) as err:
            status = self._workers[w].poll()
            log.warning("a render worker stopped (exit status %s: %s); the run renders the rest of its frames "
                        "itself", status, err or "no frame")
            self.close()
            return None
        if not any(self._next):
            self.close()
        return frame

    def close(self) -> None:
        """Stop the workers (frames not yet taken are dropped)."""
        self._turns.clear()
        self._finalizer()
        self._workers = []


def _stop(workers: list[subprocess.Popen]) -> None:
    for worker in workers:
        if worker.poll() is None:
            worker.kill()
        worker.wait()
        worker.stdout.close()


def render_ahead(job, indices: list[int], workers: int, folder: Path | None = None) -> RenderAhead | None:
    """A ``RenderAhead`` for ``indices``, or None where ``workers`` or the frames are too few to be worth one."""
    workers = min(workers, len(indices) // MIN_FRAMES_PER_WORKER)
    return RenderAhead(job, indices, workers, folder) if workers >= 1 else None


def work() -> None:
    """A worker: the job, its frames and the cache folder from stdin; each frame, rendered and stored, to stdout.

    Anything else written to the standard output (Open3D's C++ warnings print there) goes to stderr instead, so
    that the pipe carries only frames.
    """
    out = os.fdopen(os.dup(1), "wb")
    os.dup2(2, 1)
    sys.stdout = sys.stderr
    from semmap.sources.synthetic.generate import job_frames

    job, indices, folder = pickle.load(sys.stdin.buffer)
    render = job_frames(job)[2]
    try:
        for index in indices:
            frame = render(index)
            if folder is not None:
                write_frame(Path(folder), frame)
            pickle.dump(frame, out, protocol=pickle.HIGHEST_PROTOCOL)
            out.flush()
    except BrokenPipeError:   # the run stopped taking frames
        pass
