"""The typed values between stages reject what would silently corrupt later stages."""

from __future__ import annotations

import numpy as np
import pytest

from semmap.errors import InputError
from semmap.types import Frame, Intrinsics, ObjectMap, Trajectory, check_rigid

K = Intrinsics(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480)


def frame(**kw):
    args = dict(index=0, timestamp=0.0, rgb=np.zeros((480, 640, 3), np.uint8), depth=np.ones((480, 640), np.float32),
                intrinsics=K)
    return Frame(**(args | kw))


@pytest.mark.parametrize("field, value", [("fx", 0.0), ("fy", -1.0), ("fx", float("nan")), ("width", 0)])
def test_intrinsics_reject_non_positive_focal_length_and_size(field, value):
    args = dict(fx=525.0, fy=525.0, cx=319.5, cy=239.5, width=640, height=480) | {field: value}
    with pytest.raises(InputError) as err:
        Intrinsics(**args)
    assert err.value.field == field


def test_intrinsics_matrix_is_the_pinhole_k():
    assert K.matrix @ np.array([0.0, 0.0, 1.0]) == pytest.approx([319.5, 239.5, 1.0])


@pytest.mark.parametrize("kw, field", [
    ({"depth": np.ones((240, 320), np.float32)}, "depth"),
    ({"depth": np.full((480, 640), np.nan, np.float32)}, "depth"),
    ({"depth": -np.ones((480, 640), np.float32)}, "depth"),
    ({"depth": np.ones((480, 640), np.float64)}, "depth"),
    ({"rgb": np.zeros((480, 640), np.uint8)}, "rgb"),
    ({"pose_gt": np.diag([2.0, 1, 1, 1])}, "pose_gt"),
    ({"instance_ids": np.zeros((10, 10), np.int32)}, "instance_ids"),
])
def test_frame_rejects_images_that_do_not_fit_its_intrinsics(kw, field):
    with pytest.raises(InputError) as err:
        frame(**kw)
    assert err.value.field == field


def test_check_rigid_accepts_rotations_and_rejects_reflections_and_shears():
    c, s = np.cos(0.3), np.sin(0.3)
    rot = np.array([[c, -s, 0, 1], [s, c, 0, 2], [0, 0, 1, 3], [0, 0, 0, 1]])
    check_rigid(rot)
    with pytest.raises(InputError):
        check_rigid(np.diag([1.0, 1, -1, 1]))
    with pytest.raises(InputError, match=r"poses\[1\]"):
        check_rigid(np.stack([rot, rot + np.eye(4) * 0.1]), "poses")


def test_trajectory_needs_one_rigid_pose_per_timestamp():
    traj = Trajectory(np.arange(3.0), np.tile(np.eye(4), (3, 1, 1)))
    assert traj.positions.shape == (3, 3)
    with pytest.raises(InputError, match="poses"):
        Trajectory(np.arange(4.0), np.tile(np.eye(4), (3, 1, 1)))
    with pytest.raises(InputError, match="timestamps"):
        Trajectory(np.array([1.0, 0.0]), np.tile(np.eye(4), (2, 1, 1)))


def test_object_map_rows_must_agree_and_boxes_be_valid():
    ok = ObjectMap(("chair", "background"), [[0, 0, 0]], [[1, 1, 1]], [[1.0, 0.0]])
    assert len(ok) == 1 and ok.yaws.tolist() == [0.0]
    assert len(ObjectMap.empty(("chair",))) == 0
    with pytest.raises(InputError, match="label_probs"):
        ObjectMap(("chair", "background"), [[0, 0, 0]], [[1, 1, 1]], [[1.0]])
    with pytest.raises(InputError, match=r"objects\[0\].extent"):
        ObjectMap(("chair",), [[0, 0, 0]], [[1, -1, 1]], [[1.0]])
