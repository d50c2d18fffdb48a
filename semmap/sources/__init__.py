"""Frame sources: synthetic twins and random rooms (rendered on the fly), TUM RGB-D, sequence folders, BenchBot.

``open_source`` turns a scene spec into a ``FrameSource``: the frames (read or rendered lazily, in order),
how many there are, and the ground-truth object map when the scene has one. ``SOURCES`` is the one place a
``scene.kind`` is added (``SCENE_KINDS`` follows from it): each kind maps to the function that opens it. It
lives here, above the kinds' modules, because the synthetic kinds' own module reads ``SceneSpec``; so
``SceneSpec`` leaves the kind to ``open_source`` and the pipeline's config (``check_scene_kind``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from pathlib import Path

from semmap.errors import InputError
from semmap.sources.sequence import load_sequence
from semmap.sources.spec import SceneSpec
from semmap.sources.ahead import render_ahead
from semmap.sources.synthetic.cache import FrameCache, cached, job_key
from semmap.sources.synthetic.generate import RenderJob, job_frames
from semmap.sources.tum import bundled_tum_cabinet_dir, load_tum_sequence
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


def _open_synthetic(spec: SceneSpec, path, sensor, seed: int, max_frames: int | None, cache) -> FrameSource:
    """A twin or a random room, rendered on the fly (and kept on disk by ``cache`` when it is enabled)."""
    job = RenderJob(scene=spec, seed=seed, **({"path": path} if path is not None else {}),
                    **({"sensor": sensor} if sensor is not None else {}))
    scene, robot_path, render = job_frames(job)
    n = min(len(robot_path.camera_poses), max_frames or len(robot_path.camera_poses))
    store = FrameCache(cache, job_key(job)) if cache is not None and cache.enabled else None
    missing = [i for i in range(n) if store is None or not store.has(i)]
    ahead = render_ahead(job, missing, cache.workers, None if store is None else store.folder) if cache is not None else None
    return FrameSource(spec.name, n, cached(render, store, ahead), scene.ground_truth)


def _open_tum(spec: SceneSpec, path, sensor, seed: int, max_frames: int | None, cache) -> FrameSource:
    """A TUM RGB-D sequence at ``spec.root``, or the bundled cabinet keyframes."""
    seq = load_tum_sequence(Path(spec.root) if spec.root else bundled_tum_cabinet_dir())
    n = len(seq)
    return FrameSource(spec.name, min(n, max_frames or n), seq.frame, None)


def _open_sequence(spec: SceneSpec, path, sensor, seed: int, max_frames: int | None, cache) -> FrameSource:
    """A semmap sequence folder at ``spec.root``."""
    folder = load_sequence(spec.root)
    n = len(folder)
    return FrameSource(spec.name, min(n, max_frames or n), folder.frame, folder.ground_truth)


#: Every ``scene.kind`` and the function that opens it (``open_source``'s arguments).
SOURCES: dict[str, Callable[..., FrameSource]] = {
    "twin": _open_synthetic,
    "random": _open_synthetic,
    "tum": _open_tum,
    "sequence": _open_sequence,
}
#: Every ``scene.kind``.
SCENE_KINDS = tuple(SOURCES)


def check_scene_kind(spec: SceneSpec) -> None:
    """Raise ``InputError`` unless ``spec.kind`` is one of ``SCENE_KINDS``, listing them."""
    if spec.kind not in SOURCES:
        raise InputError(f"unknown scene kind {spec.kind!r}; known: {', '.join(SCENE_KINDS)}", field="scene.kind")


def open_source(spec: SceneSpec, path=None, sensor=None, seed: int = 0, max_frames: int | None = None,
                cache=None) -> FrameSource:
    """The frames of ``spec``; ``path``, ``sensor`` and ``seed`` drive the synthetic kinds.

    ``cache`` (a ``FrameCacheConfig``) keeps the synthetic kinds' rendered frames on disk and says how many worker
    processes render them ahead of the caller (``semmap.sources.ahead``); None renders them all in this
    process.
    """
    check_scene_kind(spec)
    return SOURCES[spec.kind](spec, path, sensor, seed, max_frames, cache)
