"""A disk cache of rendered frames, so that a sweep's jobs and a second run of a scene render nothing.

Frames are keyed by everything that decides their pixels: the render job (scene, path, sensor, seed) and the
source code of the synthetic package itself (a digest of its files), so a changed renderer, layout or path
planner never reads frames rendered by the old one. Each frame is one compressed ``.npz`` written under a
temporary name and renamed into place, so two jobs filling the same entry at once, or a job killed mid-write,
leave whole frames or none; frames are compressed and written by a background thread, beside the run's own work.
A frame that cannot be read is rendered again. The cache is bounded: when a job
opens its entry, the least recently used entries of other jobs are deleted until the cache is under
``max_gb``.
"""

from __future__ import annotations

import ast
import hashlib
import json
import logging
import os
import shutil
import tempfile
import zipfile
from concurrent.futures import ThreadPoolExecutor
from dataclasses import asdict, dataclass
from pathlib import Path

import numpy as np

from semmap.threads import DEFAULT_THREADS
from semmap.types import Frame, Intrinsics

log = logging.getLogger(__name__)
#: Deflate level of the cached frames: level 1 writes a 640x480 frame much faster than level 6 (numpy's
#: ``savez_compressed``) for slightly more bytes.
COMPRESS_LEVEL = 1
#: The files whose code decides a rendered frame: every module of this package.
_PACKAGE = Path(__file__).resolve().parent


@dataclass(frozen=True)
class FrameCacheConfig:
    """Where rendered frames are kept (``frame_cache.*``); ``enabled=false`` renders every frame. Also how many
    processes render them."""

    #: Keep and reuse rendered frames.
    enabled: bool = True
    #: The cache folder (relative to the working directory).
    dir: str = "outputs/cache/frames"
    #: The cache's bound, GB: older entries (one per render job) are deleted past it.
    max_gb: float = 20.0
    #: Worker processes that render the frames not yet cached ahead of the run, in order, while it registers
    #: the earlier ones (``semmap.sources.ahead``); 0 renders every frame in the run's own process,
    #: -1 takes one worker per core OpenMP takes by default (``semmap.threads``), none in a sweep's one-core job.
    #: The frames are the same either way.
    render_workers: int = -1

    def __post_init__(self) -> None:
        if self.max_gb <= 0:
            raise ValueError(f"frame_cache.max_gb must be > 0, got {self.max_gb!r}")
        if self.render_workers < -1:
            raise ValueError(f"frame_cache.render_workers must be -1 (one per core), 0 or more, got "
                             f"{self.render_workers!r}")

    @property
    def workers(self) -> int:
        """``render_workers`` resolved: -1 becomes ``DEFAULT_THREADS`` where that is more than one, else 0."""
        if self.render_workers >= 0:
            return self.render_workers
        return DEFAULT_THREADS if DEFAULT_THREADS > 1 else 0


def code_digest() -> str:
    """A digest of the synthetic package's code (the renderer's version, as the code is).

    Comments, docstrings and layout are left out (the digest is of each module's syntax tree), so editing the
    documentation re-renders nothing, while any change to what the code does is a new renderer.
    """
    return source_digest(sorted(_PACKAGE.rglob("*.py")), _PACKAGE)


def source_digest(paths: list[Path], root: Path) -> str:
    """A digest of the Python files ``paths`` (named relative to ``root``), docstrings and comments left out."""
    digest = hashlib.sha256()
    for path in paths:
        tree = ast.parse(path.read_text(), filename=str(path))
        for node in ast.walk(tree):
            body = getattr(node, "body", None)
            if (isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)) and body
                    and isinstance(body[0], ast.Expr) and isinstance(body[0].value, ast.Constant)
                    and isinstance(body[0].value.value, str)):
                node.body = body[1:] or [ast.Pass()]
        digest.update(path.relative_to(root).as_posix().encode())
        digest.update(ast.dump(tree).encode())
    return digest.hexdigest()


def job_key(job) -> str:
    """The cache key of a render job (``generate.RenderJob``): its scene, path, sensor and seed, and the code."""
    fields = asdict(job)
    fields.pop("out", None)
    text = json.dumps(fields, sort_keys=True, default=repr) + code_digest()
    return hashlib.sha256(text.encode()).hexdigest()[:24]


class FrameCache:
    """One render job's entry: ``get(i)`` a cached frame or None, ``put(frame)`` stores one."""

    def __init__(self, config: FrameCacheConfig, key: str):
        self.root = Path(config.dir)
        self.folder = self.root / key
        self.folder.mkdir(parents=True, exist_ok=True)
        os.utime(self.folder)   # most recently used
        prune(self.root, int(config.max_gb * 2**30), keep=self.folder)
        self._writer = ThreadPoolExecutor(max_workers=1, thread_name_prefix="frame-cache")

    def _path(self, index: int) -> Path:
        return frame_path(self.folder, index)

    def has(self, index: int) -> bool:
        """Whether frame ``index`` is stored (it may still prove unreadable: ``get``)."""
        return self._path(index).exists()

    def get(self, index: int) -> Frame | None:
        path = self._path(index)
        if not path.exists():
            return None
        try:
            with np.load(path) as data:
                k = data["intrinsics"]
                return Frame(index=int(data["index"]), timestamp=float(data["timestamp"]), rgb=data["rgb"],
                             depth=data["depth"], intrinsics=Intrinsics(*map(float, k[:4]), int(k[4]), int(k[5])),
                             pose_gt=_optional(data, "pose_gt"), pose_odom=_optional(data, "pose_odom"),
                             instance_ids=_optional(data, "instance_ids"), class_ids=_optional(data, "class_ids"))
        except (OSError, ValueError, KeyError, EOFError, zipfile.BadZipFile) as err:
            log.warning("cached frame %s cannot be read (%s); rendering it again", path, err)
            return None

    def put(self, frame: Frame) -> None:
        """Store ``frame`` (in the background: the interpreter waits for pending writes when it exits)."""
        self._writer.submit(self._write, frame)

    def flush(self) -> None:
        """Wait until every frame passed to ``put`` is written."""
        self._writer.submit(lambda: None).result()

    def _write(self, frame: Frame) -> None:
        write_frame(self.folder, frame)


def write_frame(folder: Path, frame: Frame) -> None:
    """Store ``frame`` in the cache entry ``folder``, under a temporary name renamed into place (whole or not at
    all)."""
    k = frame.intrinsics
    arrays = {"index": np.asarray(frame.index), "timestamp": np.asarray(frame.timestamp), "rgb": frame.rgb,
              "depth": frame.depth, "intrinsics": np.array([k.fx, k.fy, k.cx, k.cy, k.width, k.height], float)}
    for name in ("pose_gt", "pose_odom", "instance_ids", "class_ids"):
        if getattr(frame, name) is not None:
            arrays[name] = np.asarray(getattr(frame, name))
    tmp = None
    try:
        fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{frame.index:06d}.", suffix=".tmp.npz")
        with os.fdopen(fd, "wb") as out, zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED,
                                                         compresslevel=COMPRESS_LEVEL) as archive:
            for name, array in arrays.items():
                with archive.open(f"{name}.npy", "w", force_zip64=True) as member:
                    np.lib.format.write_array(member, np.asanyarray(array), allow_pickle=False)
        os.replace(tmp, frame_path(folder, frame.index))
    except OSError as err:   # a full disk, or the entry pruned by another job: the run goes on uncached
        log.warning("frame %d not cached in %s: %s", frame.index, folder, err)
        if tmp is not None:
            Path(tmp).unlink(missing_ok=True)


def frame_path(folder: Path, index: int) -> Path:
    """Where a cache entry keeps frame ``index``."""
    return folder / f"{index:06d}.npz"


def _optional(data, name: str) -> np.ndarray | None:
    return data[name] if name in data.files else None


def _size(folder: Path) -> int:
    return sum(p.stat().st_size for p in folder.iterdir() if p.is_file())


def prune(root: Path, max_bytes: int, keep: Path) -> list[Path]:
    """Delete the least recently used entries under ``root`` (never ``keep``) until it holds at most ``max_bytes``."""
    entries = sorted((p for p in root.iterdir() if p.is_dir() and p != keep), key=lambda p: p.stat().st_mtime)
    total = sum(_size(p) for p in entries) + _size(keep)
    removed = []
    for entry in entries:
        if total <= max_bytes:
            break
        total -= _size(entry)
        shutil.rmtree(entry, ignore_errors=True)
        removed.append(entry)
    if removed:
        log.info("frame cache over %.1f GB: removed %d older entries", max_bytes / 2**30, len(removed))
    return removed


def cached(render, cache: FrameCache | None, ahead=None):
    """``render`` (frame index -> Frame) through ``ahead`` and ``cache``: a frame rendered ahead is taken (already
    stored by its worker), else a cached frame is read, else the frame is rendered here and stored."""

    def frame(index: int) -> Frame:
        if ahead is not None and (taken := ahead.take(index)) is not None:
            return taken
        if cache is not None and (hit := cache.get(index)) is not None:
            return hit
        out = render(index)
        if cache is not None:
            cache.put(out)
        return out

    frame.cache, frame.ahead = cache, ahead
    return frame
