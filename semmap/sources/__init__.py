"""Frame sources: synthetic twins and random rooms (rendered on the fly), TUM RGB-D, sequence folders, BenchBot.

``open_source`` turns a scene spec into a ``FrameSource``: the frames (read or rendered lazily, in order),
how many there are, and the ground-truth object map when the scene has one.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from semmap.sources.spec import SceneSpec
from semmap.types import Frame, GroundTruthMap


@dataclass(frozen=True)
class FrameSource:
    """A scene's frames in order; ``frame(i)`` produces frame ``i`` (rendering or reading it)."""

    name: str
    n_frames: int
    frame: Callable[[int], Frame]
    ground_truth: GroundTruthMap | None

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(i) for i in range(self.n_frames))


def open_source(spec: SceneSpec, path=None, sensor=None, seed: int = 0, max_frames: int | None = None,
                cache=None) -> FrameSource:
    """The frames of ``spec``; ``path``, ``sensor`` and ``seed`` drive the synthetic kinds.

    ``cache`` (a ``FrameCacheConfig``) keeps the synthetic kinds' rendered frames on disk; None renders them all.
    """
    if spec.kind in ("twin", "random"):
        from semmap.sources.synthetic.cache import FrameCache, cached, job_key
        from semmap.sources.synthetic.generate import RenderJob, job_frames

        job = RenderJob(scene=spec, seed=seed, **({"path": path} if path is not None else {}),
                        **({"sensor": sensor} if sensor is not None else {}))
        scene, robot_path, render = job_frames(job)
        if cache is not None and cache.enabled:
            render = cached(render, FrameCache(cache, job_key(job)))
        n = len(robot_path.camera_poses)
        return FrameSource(spec.name, min(n, max_frames or n), render, scene.ground_truth)
    if spec.kind == "tum":
        from semmap.sources.tum import bundled_tum_cabinet_dir, load_tum_sequence

        seq = load_tum_sequence(Path(spec.root) if spec.root else bundled_tum_cabinet_dir())
        n = len(seq)
        return FrameSource(spec.name, min(n, max_frames or n), seq.frame, None)
    from semmap.sources.sequence import load_sequence

    folder = load_sequence(spec.root)
    n = len(folder)
    return FrameSource(spec.name, min(n, max_frames or n), folder.frame, folder.ground_truth)
