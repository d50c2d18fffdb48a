"""semmap's sequence folder: a rendered (or recorded) RGB-D sequence with everything known about it.

```
DIR/
  sequence.json         format version, scene name, path kind, seed, frame count, the config that made it
  intrinsics.json       fx, fy, cx, cy, width, height, depth_scale (depth PNG units per metre: 1000)
  poses.txt             TUM format, camera-to-world (optical frame), row i = frame i, timestamp = i
  odometry.txt          TUM format, the dead-reckoning poses of the same frames (optional)
  ground_truth.json     BenchBot object_map_ground_truth of the scene (optional)
  instances.json        instance id -> kind (object/support/clutter), class, GT index, box (optional)
  rgb/000000.png        8-bit RGB
  depth/000000.png      16-bit depth in millimetres, 0 = invalid
  instance/000000.png   16-bit instance ids (optional, synthetic only)
  class/000000.png      8-bit class ids, 1 + index in BenchBot's class list, 0 = unlabelled (optional)
```

The reader checks the folder up front (every listed file present, counts and image sizes agreeing) and names
the file and the field of the first problem; frames are then read lazily.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Iterator
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from PIL import Image, UnidentifiedImageError

from semmap.errors import InputError
from semmap.io.benchbot import load_ground_truth, read_json, write_ground_truth
from semmap.io.files import atomic_write_text
from semmap.io.tum import read_tum_trajectory, write_tum_trajectory
from semmap.types import Frame, GroundTruthMap, Intrinsics, Trajectory

log = logging.getLogger(__name__)

FORMAT_VERSION = 1
DEPTH_SCALE = 1000.0
MASK_FOLDERS = ("instance", "class")


def frame_name(index: int) -> str:
    """The file stem of frame ``index``."""
    return f"{index:06d}"


def read_png(path: Path, mode: str | None = None) -> np.ndarray:
    """A PNG as an array; unreadable or truncated files become an InputError naming the file."""
    try:
        with Image.open(path) as img:
            img.load()
            if mode is not None and img.mode != mode:
                img = img.convert(mode)
            return np.asarray(img)
    except FileNotFoundError:
        raise InputError("file is missing", path=path) from None
    except (UnidentifiedImageError, OSError, SyntaxError, ValueError) as err:
        raise InputError(f"unreadable or truncated image ({err})", path=path) from None


def _save_png(path: Path, array: np.ndarray) -> None:
    """Write an image atomically (temporary name, then rename)."""
    tmp = path.with_name(f".{path.name}.tmp")
    Image.fromarray(array).save(tmp, format="PNG")
    tmp.replace(path)


class SequenceWriter:
    """Writes a sequence folder frame by frame; ``close()`` writes the poses and the metadata last."""

    def __init__(self, root: str | Path, intrinsics: Intrinsics, metadata: dict[str, Any] | None = None,
                 ground_truth: GroundTruthMap | None = None, instances: list[dict[str, Any]] | None = None):
        self.root = Path(root)
        self.intrinsics = intrinsics
        self.metadata = dict(metadata or {})
        for sub in ("rgb", "depth", *MASK_FOLDERS):
            (self.root / sub).mkdir(parents=True, exist_ok=True)
        atomic_write_text(self.root / "intrinsics.json", json.dumps(
            {"fx": intrinsics.fx, "fy": intrinsics.fy, "cx": intrinsics.cx, "cy": intrinsics.cy,
             "width": intrinsics.width, "height": intrinsics.height, "depth_scale": DEPTH_SCALE}, indent=1))
        if ground_truth is not None:
            write_ground_truth(self.root / "ground_truth.json", ground_truth)
        if instances is not None:
            atomic_write_text(self.root / "instances.json", json.dumps(instances, indent=1))
        self._poses: list[np.ndarray] = []
        self._odometry: list[np.ndarray | None] = []
        self._masks = False

    def add(self, frame: Frame) -> None:
        """Append one frame (its index must be the next one)."""
        if frame.index != len(self._poses):
            raise ValueError(f"frames must arrive in order: expected index {len(self._poses)}, got {frame.index}")
        if frame.pose_gt is None:
            raise ValueError("a sequence folder frame needs its pose (pose_gt)")
        name = frame_name(frame.index) + ".png"
        _save_png(self.root / "rgb" / name, frame.rgb)
        depth_mm = np.clip(np.round(frame.depth * DEPTH_SCALE), 0, 65535).astype(np.uint16)
        _save_png(self.root / "depth" / name, depth_mm)
        if frame.instance_ids is not None and frame.class_ids is not None:
            _save_png(self.root / "instance" / name, frame.instance_ids.astype(np.uint16))
            _save_png(self.root / "class" / name, frame.class_ids.astype(np.uint8))
            self._masks = True
        self._poses.append(np.asarray(frame.pose_gt))
        self._odometry.append(None if frame.pose_odom is None else np.asarray(frame.pose_odom))

    def close(self) -> Path:
        """Write poses, odometry and ``sequence.json``; the folder is complete only after this."""
        n = len(self._poses)
        stamps = np.arange(n, dtype=float)
        write_tum_trajectory(self.root / "poses.txt", Trajectory(stamps, np.array(self._poses).reshape(n, 4, 4)),
                             header="camera-to-world, optical frame (x right, y down, z forward), row i = frame i")
        if n and all(p is not None for p in self._odometry):
            write_tum_trajectory(self.root / "odometry.txt", Trajectory(stamps, np.array(self._odometry)),
                                 header="dead-reckoning camera-to-world poses, row i = frame i")
        if not self._masks:
            for sub in MASK_FOLDERS:
                if not any((self.root / sub).iterdir()):
                    (self.root / sub).rmdir()
        atomic_write_text(self.root / "sequence.json", json.dumps(
            {"format": "semmap-sequence", "version": FORMAT_VERSION, "n_frames": n, **self.metadata}, indent=1))
        return self.root


@dataclass(frozen=True)
class SequenceFolder:
    """A checked sequence folder; ``frame(i)`` reads one frame's images."""

    root: Path
    intrinsics: Intrinsics
    poses: Trajectory
    odometry: Trajectory | None
    ground_truth: GroundTruthMap | None
    instances: list[dict[str, Any]] | None
    metadata: dict[str, Any]
    has_masks: bool

    def __len__(self) -> int:
        return len(self.poses)

    def frame(self, index: int) -> Frame:
        """Frame ``index`` with depth in metres, its pose, odometry and (synthetic) masks."""
        name = frame_name(index) + ".png"
        rgb = read_png(self.root / "rgb" / name, "RGB")
        depth_raw = read_png(self.root / "depth" / name)
        if depth_raw.dtype not in (np.uint16, np.int32) or depth_raw.ndim != 2:
            raise InputError(f"expected a 16-bit single-channel depth PNG, got {depth_raw.dtype} {depth_raw.shape}",
                             path=self.root / "depth" / name)
        size = (self.intrinsics.height, self.intrinsics.width)
        images = {"rgb": rgb, "depth": depth_raw}
        if self.has_masks:
            images |= {sub: read_png(self.root / sub / name) for sub in MASK_FOLDERS}
        for sub, img in images.items():
            if img.shape[:2] != size:
                raise InputError(f"image is {img.shape[1]}x{img.shape[0]}, intrinsics.json says "
                                 f"{size[1]}x{size[0]}", field="size", path=self.root / sub / name)
        masks = {}
        if self.has_masks:
            masks = {"instance_ids": images["instance"].astype(np.uint16),
                     "class_ids": images["class"].astype(np.uint8)}
        return Frame(index=index, timestamp=float(self.poses.timestamps[index]), rgb=np.ascontiguousarray(rgb),
                     depth=(depth_raw.astype(np.float32) / float(self.metadata.get("depth_scale", DEPTH_SCALE))),
                     intrinsics=self.intrinsics, pose_gt=self.poses.poses[index],
                     pose_odom=None if self.odometry is None else self.odometry.poses[index], **masks)

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(i) for i in range(len(self)))


def _read_intrinsics(path: Path) -> tuple[Intrinsics, float]:
    data = read_json(path)
    try:
        if not isinstance(data, dict):
            raise InputError("expected an object")
        for key in ("fx", "fy", "cx", "cy", "width", "height"):
            if key not in data:
                raise InputError("missing required key", field=key)
            if not isinstance(data[key], (int, float)) or isinstance(data[key], bool):
                raise InputError(f"expected a number, got {data[key]!r}", field=key)
            if isinstance(data[key], int) and abs(data[key]) > 2**53:  # float() would overflow or round it
                raise InputError(f"number too large, got {data[key]!r}", field=key)
        scale = data.get("depth_scale", DEPTH_SCALE)
        if (not isinstance(scale, (int, float)) or isinstance(scale, bool) or abs(scale) > 2**53
                or not np.isfinite(scale) or scale <= 0):
            raise InputError(f"expected a positive number, got {scale!r}", field="depth_scale")
        return Intrinsics(float(data["fx"]), float(data["fy"]), float(data["cx"]), float(data["cy"]),
                          data["width"], data["height"]), float(scale)
    except InputError as err:
        raise err.with_context(path=path) from None


def load_sequence(root: str | Path) -> SequenceFolder:
    """Open and check a sequence folder written by ``SequenceWriter`` (or by hand in the same layout)."""
    root = Path(root)
    if not root.is_dir():
        raise InputError("no such sequence folder", path=root)
    for required in ("intrinsics.json", "poses.txt"):
        if not (root / required).is_file():
            raise InputError("missing required file of a sequence folder", path=root / required)
    metadata = read_json(root / "sequence.json") if (root / "sequence.json").is_file() else {}
    if not isinstance(metadata, dict):
        raise InputError(f"expected an object, got {type(metadata).__name__}", path=root / "sequence.json")
    intrinsics, scale = _read_intrinsics(root / "intrinsics.json")
    metadata = {**metadata, "depth_scale": scale}
    poses = read_tum_trajectory(root / "poses.txt")
    odometry = read_tum_trajectory(root / "odometry.txt") if (root / "odometry.txt").is_file() else None
    n = len(poses)
    if n == 0:
        raise InputError("the sequence has no frames", field="rows", path=root / "poses.txt")
    has_masks = (root / "instance").is_dir() and (root / "class").is_dir()
    folders = ("rgb", "depth", *(MASK_FOLDERS if has_masks else ()))
    listing = {sub: sorted(p.name for p in (root / sub).glob("*.png")) if (root / sub).is_dir() else []
               for sub in folders}
    # When every image folder holds the same complete run of m frames (and sequence.json agrees), a
    # different row count is poses.txt's fault: name it rather than the image folders.
    m = len(listing["rgb"])
    if (m != n and m > 0 and metadata.get("n_frames", m) == m
            and all(files == [frame_name(i) + ".png" for i in range(m)] for files in listing.values())):
        agree = f"; sequence.json says {m} frames" if "n_frames" in metadata else ""
        raise InputError(f"{n} rows, but {', '.join(f'{sub}/' for sub in folders)} hold {m} images each{agree}",
                         field="rows", path=root / "poses.txt")
    if odometry is not None and len(odometry) != n:
        raise InputError(f"{len(odometry)} rows, poses.txt has {n}", field="rows", path=root / "odometry.txt")
    for sub in folders:
        files = listing[sub]
        expected = [frame_name(i) + ".png" for i in range(n)]
        if files != expected:
            missing = sorted(set(expected) - set(files))
            extra = sorted(set(files) - set(expected))
            what = f"missing {missing[0]}" if missing else f"unexpected {extra[0]}"
            raise InputError(f"{len(files)} images for {n} poses ({what})", field="frames", path=root / sub)
    if "n_frames" in metadata and metadata["n_frames"] != n:
        raise InputError(f"says {metadata['n_frames']} frames, poses.txt has {n}", field="n_frames",
                         path=root / "sequence.json")
    gt = load_ground_truth(root / "ground_truth.json") if (root / "ground_truth.json").is_file() else None
    instances = read_json(root / "instances.json") if (root / "instances.json").is_file() else None
    return SequenceFolder(root, intrinsics, poses, odometry, gt, instances, metadata, has_masks)
