"""TUM RGB-D sequences as semmap Frames: the standard download layout and the bundled fr3/cabinet keyframes.

Two folder layouts are read (``load_tum_sequence`` picks by the files present):

* the TUM RGB-D download (``rgb.txt``, ``depth.txt``, optional ``groundtruth.txt``; images under ``rgb/`` and
  ``depth/``), where colour, depth and ground truth come at different rates and are paired by timestamp;
* the keyframe layout of the bundled cabinet (``associations.txt`` with ``index timestamp rgb_path
  depth_path``, ``groundtruth.txt`` with one row per frame, and optionally ``detections_2d_yolo/`` with a
  YOLO detector's boxes per keyframe, which each frame carries as its ``boxes_2d``).

Ground-truth poses are TUM's camera-to-world rows, i.e. already semmap's ``T_world_camera``. Depth PNGs hold
uint16 values of 1/5000 m, 0 = no reading. Images are read lazily, one frame at a time. The bundled data is
read from the installed package (``bundled_tum_cabinet_dir``), never from where it was copied from.
"""

from __future__ import annotations

import logging
import re
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import numpy as np
from PIL import Image

from semmap.errors import InputError
from semmap.io.tum import parse_numbers, read_tum_rows, read_tum_trajectory
from semmap.types import Frame, Intrinsics, Trajectory

log = logging.getLogger(__name__)

#: TUM depth PNG units per metre.
DEPTH_SCALE = 5000.0

#: Image size (width, height) of every TUM RGB-D sequence (Kinect v1, VGA).
TUM_IMAGE_SIZE = (640, 480)

#: ``fx fy cx cy`` of the colour cameras as the TUM website gives them, by camera. Freiburg 3 images are
#: undistorted already; freiburg 1 and 2 images carry lens distortion that these pinhole values ignore.
TUM_DEFAULT_INTRINSICS: dict[str, tuple[float, float, float, float]] = {
    "freiburg1": (517.3, 516.5, 318.6, 255.3),
    "freiburg2": (520.9, 521.0, 325.1, 249.7),
    "freiburg3": (535.4, 539.2, 320.1, 247.6),
}

#: The keys an ``intrinsics.txt`` may set; ``width``/``height`` default to TUM_IMAGE_SIZE, ``depth_scale``
#: (depth PNG units per metre) to DEPTH_SCALE.
INTRINSICS_KEYS = ("fx", "fy", "cx", "cy", "width", "height", "depth_scale")

CUBOID_FILE = "cabinet_cuboid_gt.txt"
YOLO_FILE = "detections_2d_yolo/{index:04d}_yolo2_0.15.txt"

#: What Pillow raises for files that are not (complete) images.
_DECODE_ERRORS = (OSError, SyntaxError, ValueError, Image.DecompressionBombError)
_DEPTH_MODES = ("I;16", "I;16L", "I;16B", "I")


def bundled_tum_cabinet_dir() -> Path:
    """The TUM fr3/cabinet keyframes shipped with semmap (58 frames, poses, cabinet cuboid, YOLO boxes)."""
    return Path(str(resources.files("semmap") / "data" / "tum_fr3_cabinet"))


@dataclass(frozen=True)
class TumSequence:
    """An RGB-D sequence on disk: frame ``i`` is ``rgb_paths[i]`` and ``depth_paths[i]`` at ``timestamps[i]``.

    ``timestamps`` are the colour images' stamps. ``poses`` (``T_world_camera``) has one pose per frame, with
    the timestamps of the ground-truth rows they came from, or is None when the sequence has no ground truth.
    ``depth_scale`` is depth PNG units per metre. ``yolo_boxes``: the keyframes come with YOLO detections
    (``detections_2d_yolo/``), which each frame carries as its ``boxes_2d``.
    """

    root: Path
    intrinsics: Intrinsics
    timestamps: np.ndarray
    rgb_paths: tuple[Path, ...]
    depth_paths: tuple[Path, ...]
    poses: Trajectory | None = None
    depth_scale: float = DEPTH_SCALE
    yolo_boxes: bool = False

    def __post_init__(self) -> None:
        stamps = np.array(self.timestamps, dtype=np.float64)
        stamps.setflags(write=False)
        object.__setattr__(self, "timestamps", stamps)
        object.__setattr__(self, "rgb_paths", tuple(Path(p) for p in self.rgb_paths))
        object.__setattr__(self, "depth_paths", tuple(Path(p) for p in self.depth_paths))
        n = len(stamps)
        if len(self.rgb_paths) != n or len(self.depth_paths) != n:
            raise InputError(f"expected {n} rgb and depth paths, got {len(self.rgb_paths)} and "
                             f"{len(self.depth_paths)}", field="frames")
        if self.poses is not None and len(self.poses) != n:
            raise InputError(f"expected one pose per frame ({n}), got {len(self.poses)}", field="poses")

    def __len__(self) -> int:
        return len(self.timestamps)

    def frame(self, i: int) -> Frame:
        """Frame ``i`` (negative counts from the end), its images read now; ``pose_gt`` set when known."""
        i = range(len(self))[i]
        return Frame(
            index=i,
            timestamp=float(self.timestamps[i]),
            rgb=read_tum_rgb(self.rgb_paths[i], self.intrinsics),
            depth=read_tum_depth(self.depth_paths[i], self.intrinsics, self.depth_scale),
            intrinsics=self.intrinsics,
            pose_gt=None if self.poses is None else self.poses.poses[i],
            boxes_2d=load_yolo_boxes(self.root, i) if self.yolo_boxes else None,
        )

    def __iter__(self) -> Iterator[Frame]:
        return (self.frame(i) for i in range(len(self)))


def load_tum_sequence(root: str | Path, max_time_difference: float = 0.02) -> TumSequence:
    """Open the TUM RGB-D sequence in folder ``root`` (either layout; see the module docstring).

    Standard layout: colour and depth are paired as TUM's ``associate.py`` does (``associate_timestamps``);
    each pair then gets the ground-truth row NEAREST to its colour stamp (no interpolation; TUM's motion
    capture runs at 100 Hz, so a row is at most ~5 ms off). Pairs further than ``max_time_difference``
    seconds apart, and pairs with no ground-truth row that close, are dropped (and counted in the log).

    Keyframe layout: row ``i`` of ``associations.txt`` is frame ``i``; ``groundtruth.txt``, if present, must
    have one row per frame with a timestamp within ``max_time_difference`` of the frame's.

    Intrinsics come from ``intrinsics.txt`` if present, else from TUM's published values for the camera the
    folder name names (``freiburg1``/``fr1`` .. ``freiburg3``/``fr3``), at 640x480. Every listed image must
    exist; images are decoded (and their size checked) only when a frame is read.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError("no such folder", path=root)
    if not max_time_difference > 0:
        raise InputError(f"must be positive, got {max_time_difference!r}", field="max_time_difference")
    if (root / "rgb.txt").exists() or (root / "depth.txt").exists():
        load = _load_standard
    elif (root / "associations.txt").exists():
        load = _load_keyframes
    else:
        raise InputError("not a TUM sequence: expected rgb.txt and depth.txt (TUM download layout) or "
                         "associations.txt (keyframe layout)", path=root)
    intrinsics_path = root / "intrinsics.txt"
    if intrinsics_path.exists():
        intrinsics, depth_scale = read_intrinsics_file(intrinsics_path)
    else:
        intrinsics, depth_scale = tum_default_intrinsics(root.resolve().name, root), DEPTH_SCALE
    return load(root, intrinsics, depth_scale, max_time_difference)


def associate_timestamps(first: np.ndarray, second: np.ndarray,
                         max_difference: float) -> tuple[np.ndarray, np.ndarray]:
    """Index pairs ``(i, j)`` matching ``first[i]`` to ``second[j]`` exactly as TUM's ``associate.py`` does.

    Every pair closer than ``max_difference`` is a candidate; candidates are taken greedily, smallest
    difference first, each stamp at most once; the pairs come back sorted by ``first``'s stamp. Stamps with
    no partner are left out. Candidates are found by binary search, so long sequences stay fast.
    """
    first = np.asarray(first, dtype=np.float64)
    second = np.asarray(second, dtype=np.float64)
    order = np.argsort(second, kind="stable")
    ordered = second[order]
    lo = np.searchsorted(ordered, first - max_difference, side="left")
    counts = np.searchsorted(ordered, first + max_difference, side="right") - lo
    a = np.repeat(np.arange(len(first)), counts)
    b = order[np.repeat(lo, counts) + np.arange(counts.sum()) - np.repeat(np.cumsum(counts) - counts, counts)]
    diff = np.abs(first[a] - second[b])
    close = diff < max_difference
    a, b, diff = a[close], b[close], diff[close]
    used_a = np.zeros(len(first), dtype=bool)
    used_b = np.zeros(len(second), dtype=bool)
    pairs = []
    for k in np.lexsort((second[b], first[a], diff)):  # associate.py sorts (diff, a, b) tuples
        if not used_a[a[k]] and not used_b[b[k]]:
            used_a[a[k]] = used_b[b[k]] = True
            pairs.append((a[k], b[k]))
    pairs.sort(key=lambda p: (first[p[0]], second[p[1]]))
    out = np.array(pairs, dtype=np.int64).reshape(-1, 2)
    return out[:, 0], out[:, 1]


def read_intrinsics_file(path: str | Path) -> tuple[Intrinsics, float]:
    """An ``intrinsics.txt`` as ``(intrinsics, depth_scale)``.

    One ``KEY VALUE`` line each for fx, fy, cx, cy (pixels); optionally width, height (default 640x480) and
    depth_scale (depth PNG units per metre, default 5000).
    """
    path = Path(path)
    values: dict[str, float] = {}
    try:
        for line, fields in read_tum_rows(path):
            if len(fields) != 2 or fields[0] not in INTRINSICS_KEYS:
                raise InputError(f"expected 'KEY VALUE' with KEY one of {', '.join(INTRINSICS_KEYS)}",
                                 field=f"line {line}")
            if fields[0] in values:
                raise InputError(f"{fields[0]} given twice", field=f"line {line}")
            values[fields[0]] = parse_numbers(fields[1:], 1, fields[0], line)[0]
        missing = [key for key in ("fx", "fy", "cx", "cy") if key not in values]
        if missing:
            raise InputError(f"missing {', '.join(missing)}")
        size = [values.get(key, default) for key, default in zip(("width", "height"), TUM_IMAGE_SIZE)]
        width, height = (int(v) if float(v).is_integer() else v for v in size)
        depth_scale = values.get("depth_scale", DEPTH_SCALE)
        if depth_scale <= 0:
            raise InputError(f"depth_scale must be positive, got {depth_scale!r}")
        return Intrinsics(values["fx"], values["fy"], values["cx"], values["cy"], width, height), depth_scale
    except InputError as err:
        raise err.with_context(path=path) from None


def tum_default_intrinsics(name: str, path: str | Path | None = None) -> Intrinsics:
    """TUM's published 640x480 intrinsics for the camera that sequence name ``name`` mentions.

    ``rgbd_dataset_freiburg3_cabinet`` and ``fr3_cabinet`` both mean freiburg3. ``path`` is only for the
    error message when the name mentions no camera.
    """
    match = re.search(r"(?<![a-z])(?:freiburg|fr)([123])(?![0-9])", name.lower())
    if match is None:
        raise InputError(f"no intrinsics.txt, and the folder name {name!r} names no TUM camera "
                         "(freiburg1, freiburg2, freiburg3)", path=path)
    camera = f"freiburg{match.group(1)}"
    if camera != "freiburg3":
        log.warning("%s: using TUM's %s pinhole intrinsics; its images are distorted and are used as they are",
                    name, camera)
    return Intrinsics(*TUM_DEFAULT_INTRINSICS[camera], *TUM_IMAGE_SIZE)


def read_tum_rgb(path: str | Path, intrinsics: Intrinsics) -> np.ndarray:
    """A colour image as uint8 HxWx3 RGB; it must be the size the intrinsics are for."""
    with _open_image(Path(path), "rgb", intrinsics) as image:
        return np.array(image.convert("RGB"), dtype=np.uint8)


def read_tum_depth(path: str | Path, intrinsics: Intrinsics, depth_scale: float = DEPTH_SCALE) -> np.ndarray:
    """A 16-bit depth PNG (``depth_scale`` units per metre) as float32 metres, 0 = no reading.

    The image must be the size the intrinsics are for.
    """
    path = Path(path)
    with _open_image(path, "depth", intrinsics) as image:
        if image.mode not in _DEPTH_MODES:
            raise InputError(f"expected a 16-bit greyscale PNG, got Pillow mode {image.mode!r}", field="depth",
                             path=path)
        raw = np.array(image)
    if raw.min() < 0 or raw.max() > np.iinfo(np.uint16).max:
        raise InputError("depth values must be 16-bit (0..65535)", field="depth", path=path)
    return raw.astype(np.float32) / np.float32(depth_scale)


def load_cabinet_cuboid(root: str | Path | None = None) -> tuple[np.ndarray, np.ndarray, float]:
    """The cabinet's ground-truth box in the world frame: ``(centroid (3,), extent (3,), yaw)``.

    The file (``cabinet_cuboid_gt.txt``, one row ``cx cy cz yaw hx hy hz``) holds HALF sizes; ``extent``
    is returned as FULL side lengths in metres, as ObjectMap and BenchBot use them. ``yaw`` (radians) turns
    the box about world +z. ``root`` defaults to the bundled cabinet.
    """
    path = (bundled_tum_cabinet_dir() if root is None else Path(root)) / CUBOID_FILE
    rows = read_tum_rows(path)
    try:
        if len(rows) != 1:
            raise InputError(f"expected one row (cx cy cz yaw hx hy hz), got {len(rows)}")
        line, fields = rows[0]
        values = parse_numbers(fields, 7, "cx cy cz yaw hx hy hz", line)
        if min(values[4:]) <= 0:
            raise InputError("half sizes hx hy hz must be positive", field=f"line {line}")
    except InputError as err:
        raise err.with_context(path=path) from None
    return np.array(values[:3]), 2.0 * np.array(values[4:]), values[3]


def load_yolo_boxes(root: str | Path, index: int) -> np.ndarray:
    """The YOLO detections of keyframe ``index`` as (N, 5) ``x1 y1 w h score``, in 0-BASED pixel coordinates.

    The files (``detections_2d_yolo/NNNN_yolo2_0.15.txt``) give 1-based coordinates (MATLAB style); 1 is
    subtracted from x1 and y1 so that pixel (0, 0) is the top-left pixel as in the image arrays. Width and
    height are unchanged. An empty file means no detections: shape (0, 5).
    """
    path = Path(root) / YOLO_FILE.format(index=index)
    try:
        boxes = [parse_numbers(fields, 5, "x1 y1 width height score", line) for line, fields in read_tum_rows(path)]
    except InputError as err:
        raise err.with_context(path=path) from None
    out = np.array(boxes, dtype=np.float64).reshape(-1, 5)
    out[:, :2] -= 1.0
    return out


# ---------------------------------------------------------------------------------------------- layouts


def _load_standard(root: Path, intrinsics: Intrinsics, depth_scale: float, max_difference: float) -> TumSequence:
    """The TUM download layout: rgb.txt and depth.txt paired by time, groundtruth.txt nearest in time."""
    rgb_t, rgb_paths, rgb_lines = _read_image_list(root, "rgb.txt")
    depth_t, depth_paths, depth_lines = _read_image_list(root, "depth.txt")
    i_rgb, i_depth = associate_timestamps(rgb_t, depth_t, max_difference)
    log.info("%s: %d of %d colour and %d depth images paired within %g s", root, len(i_rgb), len(rgb_t),
             len(depth_t), max_difference)
    poses = None
    gt_path = root / "groundtruth.txt"
    if gt_path.exists():
        gt = read_tum_trajectory(gt_path)
        i_gt, close = _nearest(gt.timestamps, rgb_t[i_rgb], max_difference)
        log.info("%s: %d of %d pairs have a ground-truth pose within %g s", root, int(close.sum()), len(i_rgb),
                 max_difference)
        i_rgb, i_depth, i_gt = i_rgb[close], i_depth[close], i_gt[close]
        poses = Trajectory(gt.timestamps[i_gt], gt.poses[i_gt])
    if not len(i_rgb):
        raise InputError(f"no colour/depth pairs (with ground truth, if any) within {max_difference} s",
                         path=root)
    for i, j in zip(i_rgb, i_depth):
        _require_file(rgb_paths[i], "rgb", root / "rgb.txt", rgb_lines[i])
        _require_file(depth_paths[j], "depth", root / "depth.txt", depth_lines[j])
    return TumSequence(root, intrinsics, rgb_t[i_rgb], tuple(rgb_paths[i] for i in i_rgb),
                       tuple(depth_paths[j] for j in i_depth), poses, depth_scale)


def _load_keyframes(root: Path, intrinsics: Intrinsics, depth_scale: float, max_difference: float) -> TumSequence:
    """The keyframe layout: associations.txt rows ``index timestamp rgb depth``, groundtruth.txt row per frame."""
    path = root / "associations.txt"
    stamps, rgb_paths, depth_paths = [], [], []
    for line, fields in read_tum_rows(path):
        if len(fields) != 4:
            raise InputError(f"expected 4 fields (index timestamp rgb_path depth_path), got {len(fields)}",
                             field=f"line {line}", path=path)
        if fields[0] != str(len(stamps)):
            raise InputError(f"expected frame index {len(stamps)}, got {fields[0]!r}", field=f"line {line}",
                             path=path)
        try:
            stamps.append(parse_numbers(fields[1:2], 1, "timestamp", line)[0])
        except InputError as err:
            raise err.with_context(path=path) from None
        rgb_paths.append(_require_file(root / fields[2], "rgb", path, line))
        depth_paths.append(_require_file(root / fields[3], "depth", path, line))
    if not stamps:
        raise InputError("no frames listed", path=path)
    poses = None
    gt_path = root / "groundtruth.txt"
    if gt_path.exists():
        poses = read_tum_trajectory(gt_path)
        if len(poses) != len(stamps):
            raise InputError(f"expected one row per frame of associations.txt ({len(stamps)}), got {len(poses)}",
                             path=gt_path)
        off = np.abs(poses.timestamps - np.array(stamps))
        if off.max() >= max_difference:
            bad = int(np.argmax(off))
            raise InputError(f"timestamp is {off[bad]:.4f} s from frame {bad}'s in associations.txt "
                             f"(max_time_difference {max_difference} s)", field=f"row {bad}", path=gt_path)
    return TumSequence(root, intrinsics, np.array(stamps), tuple(rgb_paths), tuple(depth_paths), poses, depth_scale,
                       (root / YOLO_FILE).parent.is_dir())


# ---------------------------------------------------------------------------------------------- helpers


def _read_image_list(root: Path, name: str) -> tuple[np.ndarray, list[Path], list[int]]:
    """A TUM ``rgb.txt``/``depth.txt`` (rows ``timestamp filename``): stamps, image paths and line numbers."""
    path = root / name
    stamps, paths, lines = [], [], []
    for line, fields in read_tum_rows(path):
        if len(fields) != 2:
            raise InputError(f"expected 2 fields (timestamp filename), got {len(fields)}", field=f"line {line}",
                             path=path)
        try:
            stamps.append(parse_numbers(fields[:1], 1, "timestamp", line)[0])
        except InputError as err:
            raise err.with_context(path=path) from None
        paths.append(root / fields[1])
        lines.append(line)
    return np.array(stamps, dtype=np.float64), paths, lines


def _nearest(sorted_stamps: np.ndarray, query: np.ndarray, max_difference: float) -> tuple[np.ndarray, np.ndarray]:
    """For each query stamp the index of the nearest of ``sorted_stamps``, and whether it is close enough."""
    if not len(sorted_stamps):
        return np.zeros(len(query), dtype=np.int64), np.zeros(len(query), dtype=bool)
    after = np.searchsorted(sorted_stamps, query)
    left = np.clip(after - 1, 0, len(sorted_stamps) - 1)
    right = np.clip(after, 0, len(sorted_stamps) - 1)
    pick = np.where(np.abs(sorted_stamps[left] - query) <= np.abs(sorted_stamps[right] - query), left, right)
    return pick, np.abs(sorted_stamps[pick] - query) < max_difference


def _require_file(path: Path, field: str, listed_in: Path, line: int) -> Path:
    """``path``, or an InputError naming it when it is not a file."""
    if not path.is_file():
        raise InputError(f"no such file (listed in {listed_in}, line {line})", field=field, path=path)
    return path


@contextmanager
def _open_image(path: Path, field: str, intrinsics: Intrinsics) -> Iterator[Image.Image]:
    """The fully decoded image at ``path``, closed afterwards; unreadable, truncated or wrongly sized => InputError."""
    try:
        image = Image.open(path)
    except FileNotFoundError:
        raise InputError("no such file", field=field, path=path) from None
    except _DECODE_ERRORS as err:
        raise InputError(f"cannot read image ({err.__class__.__name__}: {err})", field=field, path=path) from None
    with image:
        try:
            image.load()
        except _DECODE_ERRORS as err:
            raise InputError(f"cannot read image ({err.__class__.__name__}: {err})", field=field,
                             path=path) from None
        if image.size != (intrinsics.width, intrinsics.height):
            raise InputError(f"image is {image.size[0]}x{image.size[1]}, the intrinsics are for "
                             f"{intrinsics.width}x{intrinsics.height}", field=field, path=path)
        yield image
