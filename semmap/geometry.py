"""Point-cloud geometry shared by the stages: back-projection, transforms, voxel down-sampling, voxel keys.

Back-projection is the student report's equations 1-3 in semmap's optical convention: pixel (u, v) with
z-depth d becomes the camera point ``((u - cx) d / fx, (v - cy) d / fy, d)``, then ``T_world_camera`` maps it
to the world. Invalid depth (0, NaN, inf, negative, beyond ``max_depth``) is dropped: the report's code
turned such pixels into points at the camera centre.
"""

from __future__ import annotations

import numpy as np
import open3d as o3d

from semmap.types import Frame

#: Bits per axis of a packed voxel key; cells must lie within +-2^20 voxels of the origin (+-21 km at 2 cm).
KEY_BITS = 21
_KEY_OFFSET = 1 << (KEY_BITS - 1)
_KEY_MASK = (1 << KEY_BITS) - 1


def back_project(frame: Frame, pose: np.ndarray | None = None, max_depth: float = np.inf,
                 stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """World points (N, 3) and their colours (N, 3, float in [0, 1]) of a frame's valid pixels.

    ``pose`` defaults to the frame's ground-truth pose; ``stride`` keeps every stride-th row and column.
    """
    pose = _pose_of(frame, pose)
    depth = frame.depth[::stride, ::stride]
    rows, cols = np.divmod(np.flatnonzero(_depth_valid(depth, max_depth)), depth.shape[1])
    full = rows * (stride * frame.depth.shape[1]) + cols * stride   # indices in the full-resolution image
    points = _to_world(frame, pose, stride, rows, cols, frame.depth.reshape(-1)[full].astype(np.float64))
    return points, frame.rgb.reshape(-1, 3)[full].astype(np.float64) / 255.0


#: A pixel block becomes a point (``block_means``) only if its valid depths spread (standard deviation) by at
#: most this fraction of their mean: a block across a depth edge would average foreground and background into a
#: point on neither surface. The sensor's own noise spreads a block far less (a few millimetres per metre).
BLOCK_MAX_SPREAD = 0.025
#: ... and only if at least this share of its pixels has valid depth.
BLOCK_MIN_VALID = 0.5


def block_means(frame: Frame, pose: np.ndarray | None = None, max_depth: float = np.inf, block: int = 2,
                colors: bool = True) -> tuple[np.ndarray, np.ndarray | None]:
    """World points (N, 3) and colours (N, 3, in [0, 1]; None without ``colors``) of a frame's ``block`` x
    ``block`` pixel blocks: each point the mean of its block's valid ``back_project`` points, each colour the mean
    of its block's pixels.

    A block whose depths disagree (``BLOCK_MAX_SPREAD``) or that is mostly invalid (``BLOCK_MIN_VALID``) gives no
    point; rows and columns past the last whole block are left out. ``pose`` defaults to the ground truth. Why:
    a strided pixel keeps its own depth noise, which scatters a surface over voxels in front of and behind it; a
    block's mean has its pixels' noise averaged before any voxel grid sees it, from as many points as the same
    stride. The means are exact for planes: a block's points average to a point on their plane.
    """
    pose = _pose_of(frame, pose)
    height, width = (size - size % block for size in frame.depth.shape)
    valid = _depth_valid(frame.depth, max_depth)
    z = np.where(valid, frame.depth, np.float32(0.0)).astype(np.float32, copy=False)
    columns = _block_columns(z, block, width)
    sums = [_block_sums(valid.astype(np.float32), block, width, height), _block_rows(columns, block, height),
            _block_sums(z * z, block, width, height),
            _block_sums(z * np.arange(z.shape[1], dtype=np.float32), block, width, height),
            _block_rows(columns * np.arange(z.shape[0], dtype=np.float32)[:, None], block, height)]
    count = sums[0]
    keep = count >= BLOCK_MIN_VALID * block * block
    count, z_sum, zz_sum, uz_sum, vz_sum = (part[keep].astype(np.float64) for part in sums)
    mean_z = z_sum / count
    agree = zz_sum / count - mean_z ** 2 <= (BLOCK_MAX_SPREAD * mean_z) ** 2
    k, count, mean_z = frame.intrinsics, count[agree], mean_z[agree]
    camera = np.column_stack([(uz_sum[agree] / count - k.cx * mean_z) / k.fx,
                              (vz_sum[agree] / count - k.cy * mean_z) / k.fy, mean_z])
    points = camera @ pose[:3, :3].T + pose[:3, 3]
    if not colors:
        return points, None
    rgb = np.column_stack([_block_sums(frame.rgb[..., channel].astype(np.float32), block, width, height)[keep][agree]
                           for channel in range(3)])
    return points, rgb / (255.0 * block * block)


def _block_columns(image: np.ndarray, block: int, width: int) -> np.ndarray:
    """Sums of each run of ``block`` columns up to ``width`` (strided adds: far faster than a sum over a short
    axis)."""
    out = image[:, 0:width:block].copy()
    for offset in range(1, block):
        out += image[:, offset:width:block]
    return out


def _block_rows(image: np.ndarray, block: int, height: int) -> np.ndarray:
    out = image[0:height:block].copy()
    for offset in range(1, block):
        out += image[offset:height:block]
    return out


def _block_sums(image: np.ndarray, block: int, width: int, height: int) -> np.ndarray:
    """Sums over each ``block`` x ``block`` block of ``image``'s first ``height`` rows and ``width`` columns."""
    return _block_rows(_block_columns(image, block, width), block, height)


def lift_mask(frame: Frame, pose: np.ndarray, mask: np.ndarray, max_depth: float,
              stride: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of ``mask`` (over the strided image) with valid depth, as flat indices into the strided image
    in row order, and their world points (N, 3), as ``back_project`` computes them.

    Only the mask's pixels are tested and lifted, and no colours are read: detectors lift a few segments'
    pixels per frame, thousands of times per map.
    """
    pixels = np.flatnonzero(mask)
    rows, cols = np.divmod(pixels, mask.shape[1])
    z = frame.depth.reshape(-1)[rows * (stride * frame.depth.shape[1]) + cols * stride]
    keep = _depth_valid(z, max_depth)
    points = _to_world(frame, _pose_of(frame, pose), stride, rows[keep], cols[keep], z[keep].astype(np.float64))
    return pixels[keep], points


def _pose_of(frame: Frame, pose: np.ndarray | None) -> np.ndarray:
    pose = frame.pose_gt if pose is None else pose
    if pose is None:
        raise ValueError(f"frame {frame.index} has no pose to back-project with")
    return pose


def _to_world(frame: Frame, pose: np.ndarray, stride: int, rows: np.ndarray, cols: np.ndarray,
              z: np.ndarray) -> np.ndarray:
    """World points of strided pixels (``rows``, ``cols``) at z-depths ``z``."""
    k = frame.intrinsics
    # camera point = (x_ray, y_ray, 1) * z per pixel; world = R camera + t, written out per axis: a third of the
    # passes over the points that a stacked (N, 3) array and a matrix product take, at 300,000 points a frame
    x_ray = ((np.arange(-(-frame.depth.shape[1] // stride)) * stride - k.cx) / k.fx)[cols]
    y_ray = ((np.arange(-(-frame.depth.shape[0] // stride)) * stride - k.cy) / k.fy)[rows]
    points = np.empty((len(z), 3))
    for axis in range(3):
        r = pose[axis, :3]
        points[:, axis] = (r[0] * x_ray + r[1] * y_ray + r[2]) * z + pose[axis, 3]
    return points


def vectors(array: np.ndarray) -> o3d.utility.Vector3dVector:
    """An N x 3 array as Open3D's ``Vector3dVector``, made contiguous float64 first: Open3D copies such an array in
    one pass, and anything else (float32 colours, a column slice) element by element, tens of times slower."""
    return o3d.utility.Vector3dVector(np.ascontiguousarray(array, dtype=np.float64))


def point_cloud(points: np.ndarray, colors: np.ndarray | None = None,
                normals: np.ndarray | None = None) -> o3d.geometry.PointCloud:
    """Open3D's legacy cloud of ``points`` (N x 3) with the ``colors`` and ``normals`` given (``vectors``)."""
    pcd = o3d.geometry.PointCloud(vectors(points))
    if colors is not None:
        pcd.colors = vectors(colors)
    if normals is not None:
        pcd.normals = vectors(normals)
    return pcd


def _depth_valid(depth: np.ndarray, max_depth: float) -> np.ndarray:
    valid = (depth > 0) & (depth <= max_depth)   # NaN fails both tests
    if not np.isfinite(max_depth):
        valid &= np.isfinite(depth)
    return valid


def voxel_downsample(points: np.ndarray, colors: np.ndarray, voxel: float) -> tuple[np.ndarray, np.ndarray]:
    """One averaged point (and colour) per occupied voxel of side ``voxel`` metres (Open3D)."""
    down = point_cloud(points, colors).voxel_down_sample(voxel)
    return np.asarray(down.points), np.asarray(down.colors)


def pack_cells(cells: np.ndarray) -> np.ndarray:
    """One non-negative int64 key per integer voxel cell (N, 3), ``KEY_BITS`` bits per axis; ValueError out of range."""
    if len(cells) and (cells.min() < -_KEY_OFFSET or cells.max() >= _KEY_OFFSET):
        raise ValueError(f"voxel cells beyond +-2^{KEY_BITS - 1} of the origin cannot be keyed; "
                         "are the poses in metres?")
    cells = cells.astype(np.int64)
    cells += _KEY_OFFSET
    keys = cells[:, 0] << (2 * KEY_BITS)
    keys |= cells[:, 1] << KEY_BITS
    keys |= cells[:, 2]
    return keys


def unpack_cells(keys: np.ndarray) -> np.ndarray:
    """Integer voxel cells (N, 3) of packed keys (the inverse of ``pack_cells``)."""
    keys = np.asarray(keys, np.int64)
    cells = np.stack([(keys >> (2 * KEY_BITS)) & _KEY_MASK, (keys >> KEY_BITS) & _KEY_MASK, keys & _KEY_MASK], axis=1)
    return cells - _KEY_OFFSET
