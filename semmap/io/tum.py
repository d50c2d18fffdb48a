"""TUM RGB-D text files: trajectories (``timestamp tx ty tz qx qy qz qw``) and the row format they share.

This is the edge converter for TUM's quaternion poses: a TUM trajectory row is camera-to-world
(``T_world_camera``), translation in metres, unit quaternion in scalar-last (x y z w) order, exactly the
convention of ``semmap.types``, so a row converts to a 4x4 matrix and back without changing frames.

Readers raise ``InputError`` naming the file and the line, e.g.
``poses.txt: line 7: expected 8 numbers, got 7 (timestamp tx ty tz qx qy qz qw)``. Writers are atomic and
print every number with ``repr`` precision, so poses survive a write/read round trip to ~1e-15.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from scipy.spatial.transform import Rotation

from semmap.errors import InputError
from semmap.io.files import atomic_write_text
from semmap.types import Trajectory, check_rigid

#: The column comment written at the top of every trajectory file (TUM's own files carry the same line).
TRAJECTORY_COLUMNS = "timestamp tx ty tz qx qy qz qw"

#: How far a row's quaternion norm may be from 1 before the row is rejected as not a rotation. Rounding
#: stays well inside it: TUM's own files round to 4 decimals (fr3/cabinet: 4.6e-5 off), hand-written rows
#: such as ``0 0 0.7 0.7`` to 2 (0.01 off, at most 0.02); a norm of 1.1 or 2 is a scaled, non-rigid rotation.
QUATERNION_NORM_TOLERANCE = 0.05


def read_tum_rows(path: str | Path) -> list[tuple[int, list[str]]]:
    """The data rows of a TUM text file as ``(line number, fields)``; blank lines and ``#`` comments skipped.

    Fields are split on whitespace and commas, as TUM's ``associate.py`` does. Line numbers are 1-based so
    that errors can point at the line a user sees in an editor.
    """
    path = Path(path)
    try:
        text = path.read_text(encoding="utf-8")
    except FileNotFoundError:
        raise InputError("no such file", path=path) from None
    except (OSError, UnicodeDecodeError) as err:
        raise InputError(f"cannot read file ({err.__class__.__name__}: {err})", path=path) from None
    rows = []
    for number, line in enumerate(text.splitlines(), start=1):
        stripped = line.strip()
        if stripped and not stripped.startswith("#"):
            rows.append((number, stripped.replace(",", " ").split()))
    return rows


def parse_numbers(fields: list[str], count: int, what: str, line: int) -> list[float]:
    """``fields`` as ``count`` finite floats, or an InputError whose field is ``line N``."""
    if len(fields) != count:
        raise InputError(f"expected {count} numbers, got {len(fields)} ({what})", field=f"line {line}")
    values = []
    for value in fields:
        try:
            values.append(float(value))
        except ValueError:
            raise InputError(f"not a number: {value!r}", field=f"line {line}") from None
    if not all(math.isfinite(v) for v in values):
        raise InputError("numbers must be finite", field=f"line {line}")
    return values


def pose_from_tum(t: np.ndarray | list[float], q: np.ndarray | list[float]) -> np.ndarray:
    """The 4x4 camera-to-world matrix of TUM translation ``t`` (x y z) and quaternion ``q`` (x y z w).

    The quaternion is normalised first (TUM files round it to 4 decimals); a zero quaternion, or one whose
    norm is further from 1 than ``QUATERNION_NORM_TOLERANCE`` (far more than rounding explains: the row is
    not a rigid transform), is an error.
    """
    t = np.asarray(t, dtype=np.float64)
    q = np.asarray(q, dtype=np.float64)
    if t.shape != (3,) or q.shape != (4,):
        raise InputError(f"expected 3 translation and 4 quaternion numbers, got {t.shape} and {q.shape}",
                         field="pose")
    if not (np.all(np.isfinite(t)) and np.all(np.isfinite(q))):
        raise InputError("pose has non-finite numbers", field="pose")
    if not np.any(q):
        raise InputError("quaternion is all zeros", field="pose")
    norm = float(np.linalg.norm(q))
    if abs(norm - 1.0) > QUATERNION_NORM_TOLERANCE:
        raise InputError(f"quaternion has norm {norm:.6g}, not 1: not a rotation (a scaled one?)", field="pose")
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(q).as_matrix()  # scipy normalises; xyzw order
    pose[:3, 3] = t
    return pose


def pose_to_tum(pose: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Translation (x y z) and unit quaternion (x y z w, with ``w >= 0``) of a 4x4 camera-to-world matrix.

    ``q`` and ``-q`` are the same rotation; fixing the sign makes written files comparable line by line.
    """
    pose = np.asarray(pose, dtype=np.float64)
    check_rigid(pose)
    q = Rotation.from_matrix(pose[:3, :3]).as_quat()
    if q[3] < 0:
        q = -q
    return pose[:3, 3].copy(), q


def read_tum_trajectory(path: str | Path) -> Trajectory:
    """Read a TUM trajectory file (one ``timestamp tx ty tz qx qy qz qw`` row per pose, camera-to-world).

    Bad rows (wrong count, non-numbers, non-finite numbers, zero quaternions) and timestamps that go back in
    time raise InputError naming the file and the line. A file with no rows gives an empty Trajectory.
    """
    path = Path(path)
    timestamps, poses = [], []
    try:
        for line, fields in read_tum_rows(path):
            values = parse_numbers(fields, 8, TRAJECTORY_COLUMNS, line)
            if timestamps and values[0] < timestamps[-1]:
                raise InputError(f"timestamp {fields[0]} is before the previous row's ({timestamps[-1]!r})",
                                 field=f"line {line}")
            try:
                poses.append(pose_from_tum(values[1:4], values[4:8]))
            except InputError as err:
                raise InputError(err.message, field=f"line {line}") from None
            timestamps.append(values[0])
    except InputError as err:
        raise err.with_context(path=path) from None
    return Trajectory(np.array(timestamps, dtype=np.float64), np.reshape(np.array(poses), (-1, 4, 4)))


def write_tum_trajectory(path: str | Path, traj: Trajectory, header: str | None = None) -> Path:
    """Write ``traj`` as a TUM trajectory file (atomically); returns the path.

    ``header`` (any number of lines) is written as ``#`` comments above the column line. Numbers are
    written with ``repr`` precision, quaternions with ``qw >= 0``.
    """
    lines = [line if line.startswith("#") else f"# {line}" for line in (header or "").splitlines()]
    lines.append(f"# {TRAJECTORY_COLUMNS}")
    for stamp, pose in zip(traj.timestamps, traj.poses):
        t, q = pose_to_tum(pose)
        lines.append(" ".join(repr(float(v)) for v in (stamp, *t, *q)))
    return atomic_write_text(path, "\n".join(lines) + "\n")
