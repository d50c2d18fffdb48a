"""Fault injection for reliability studies: broken frames, crashing and killed jobs, on purpose.

``FaultConfig`` (the ``fault:`` block of ``semmap run``; everything off by default) bends a scene's frame
stream the way real robots and clusters break:

- ``swap_at=K``: frames K and K+1 arrive in swapped order (images, depth, masks, ground truth), while the
  odometry and the timestamps stay in order, as when a camera driver reorders two frames;
- ``jump_at=K``: from frame K on, the frames that turn the camera by less than ``jump_deg`` from frame K-1
  are dropped, so the next frame arrives after a ``jump_deg`` turn (odometry and ground truth follow the
  frames, as when the camera stalls during a turn);
- ``blank_at=K``, ``blank_frames=N``: frames K..K+N-1 have no depth at all (a sensor dropout);
- ``raise_at=K`` raises at frame K (a job that crashes), ``kill_at=K`` sends the process SIGKILL at frame K
  (a worker killed by the scheduler or the OOM killer).
"""

from __future__ import annotations

import dataclasses
import os
import signal
from dataclasses import dataclass

import numpy as np

from semmap.sources import FrameSource
from semmap.types import Frame


class InjectedFault(RuntimeError):
    """The error ``raise_at`` raises."""


@dataclass(frozen=True)
class FaultConfig:
    """Faults to inject into a run (frame indices count the frames as the source delivers them; -1 = off)."""

    #: Frames K and K+1 arrive in swapped order (the odometry and timestamps stay in order).
    swap_at: int = -1
    #: From frame K on, frames are dropped until the camera has turned ``jump_deg`` degrees: a large jump
    #: with consistent odometry.
    jump_at: int = -1
    jump_deg: float = 90.0
    #: Frames K to K + ``blank_frames`` - 1 have no depth (a sensor dropout).
    blank_at: int = -1
    blank_frames: int = 0
    #: The job raises at frame K (a job that crashes).
    raise_at: int = -1
    #: The job's process gets SIGKILL at frame K.
    kill_at: int = -1

    @property
    def any(self) -> bool:
        return any(v >= 0 for v in (self.swap_at, self.jump_at, self.blank_at, self.raise_at, self.kill_at))


def inject(source: FrameSource, faults: FaultConfig) -> FrameSource:
    """``source`` with ``faults`` applied to its frames (the same source when there are none)."""
    if not faults.any:
        return source
    order = list(range(source.n_frames))
    if faults.jump_at > 0:
        order = _jump(source, order, faults)
    n = len(order)

    def frame(i: int) -> Frame:
        if faults.kill_at == i:
            os.kill(os.getpid(), signal.SIGKILL)
        if faults.raise_at == i:
            raise InjectedFault(f"fault injected at frame {i} (fault.raise_at)")
        own = source.frame(order[i])
        if faults.swap_at >= 0 and i in (faults.swap_at, faults.swap_at + 1) and faults.swap_at + 1 < n:
            other = source.frame(order[2 * faults.swap_at + 1 - i])
            own = dataclasses.replace(other, index=own.index, timestamp=own.timestamp, pose_odom=own.pose_odom)
        if faults.blank_at >= 0 and faults.blank_at <= i < faults.blank_at + faults.blank_frames:
            own = dataclasses.replace(own, depth=np.zeros_like(own.depth))
        return dataclasses.replace(own, index=i) if own.index != i else own

    return FrameSource(source.name, n, frame, source.ground_truth)


def _jump(source: FrameSource, order: list[int], faults: FaultConfig) -> list[int]:
    """Drop the frames after ``jump_at - 1`` until the camera has turned ``jump_deg`` (ground-truth poses)."""
    k = faults.jump_at
    before = source.frame(order[k - 1]).pose_gt
    if before is None:
        raise ValueError("fault.jump_at needs frames with ground-truth poses")
    for j in range(k, len(order)):
        pose = source.frame(order[j]).pose_gt
        cos = (np.trace(before[:3, :3].T @ pose[:3, :3]) - 1.0) / 2.0
        if np.degrees(np.arccos(np.clip(cos, -1.0, 1.0))) >= faults.jump_deg - 1e-6:
            return order[:k] + order[j:]
    raise ValueError(f"fault.jump_at={k}: the camera never turns {faults.jump_deg} degrees after it")
