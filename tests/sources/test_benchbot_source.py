"""BenchBot as a source: the camera axis conversion, observation <-> Frame, the active policy, the Agent wrapper."""

from __future__ import annotations

import abc
import copy
import enum
import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from semmap.errors import InputError
from semmap.io.benchbot import DEFAULT_CLASS_LIST, load_results
from semmap.sources.benchbot import (
    T_BBCAM_OPTICAL, ActivePolicy, distance_ahead, frame_from_observation, make_agent, observation_from_frame,
    pose_from_benchbot_camera, pose_to_benchbot_camera,
)
from semmap.types import Frame, Intrinsics, ObjectMap, check_rigid

FIXTURES = Path(__file__).parents[1] / "data" / "benchbot_observations"
ACTIVE = ["move_angle", "move_distance"]
TURN = ("move_angle", {"angle": 10.0})
MOVE = ("move_distance", {"distance": 0.5})


def load_observation(i: int) -> dict:
    """Recorded observation ``i``: the JSON part with every npz array put back at its slash path."""
    obs = json.loads((FIXTURES / f"observation_{i}.json").read_text())
    with np.load(FIXTURES / f"observation_{i}.npz") as arrays:
        for key in arrays.files:
            *parents, leaf = key.split("/")
            node = obs
            for name in parents:
                node = node.setdefault(name, {})
            node[leaf] = arrays[key]
    return obs


@pytest.fixture(scope="module")
def truth() -> dict[str, np.ndarray]:
    with np.load(FIXTURES / "truth.npz") as arrays:
        return {key: arrays[key] for key in arrays.files}


def world_points(frame: Frame, pose: np.ndarray) -> np.ndarray:
    """Every pixel back-projected the optical way (x right, y down, z forward) into the world, (H, W, 3)."""
    k = frame.intrinsics
    v, u = np.mgrid[0:k.height, 0:k.width].astype(np.float64)
    d = frame.depth.astype(np.float64)
    cam = np.stack([(u - k.cx) * d / k.fx, (v - k.cy) * d / k.fy, d], axis=-1)
    return cam @ pose[:3, :3].T + pose[:3, 3]


def assert_same_tree(got, want, where: str) -> None:
    """Nested dicts with the same keys, equal plain values and arrays equal (dtype and shape too) to 1e-12."""
    if isinstance(want, dict):
        assert isinstance(got, dict) and set(got) == set(want), where
        for key in want:
            assert_same_tree(got[key], want[key], f"{where}.{key}")
    elif isinstance(want, np.ndarray):
        assert isinstance(got, np.ndarray) and got.dtype == want.dtype and got.shape == want.shape, where
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-12, err_msg=where)
    else:
        assert type(got) is type(want) and got == want, where


def synthetic_frame(rng: np.random.Generator, **poses) -> Frame:
    intr = Intrinsics(fx=61.5, fy=59.25, cx=40.125, cy=29.75, width=80, height=60)
    depth = rng.uniform(0.3, 8.0, (60, 80)).astype(np.float32)
    depth[::7, ::5] = 0.0
    return Frame(index=4, timestamp=4.0, rgb=rng.integers(0, 256, (60, 80, 3), dtype=np.uint8), depth=depth,
                 intrinsics=intr, **poses)


def random_pose(rng: np.random.Generator) -> np.ndarray:
    pose = np.eye(4)
    pose[:3, :3] = Rotation.random(random_state=rng).as_matrix()
    pose[:3, 3] = rng.uniform(-5, 5, 3)
    return pose


# ---------------------------------------------------------------------------------------------- conversion


def test_benchbot_example_back_projection_equals_optical_back_projection_with_converted_pose(rng):
    fx, fy, cx, cy = 61.0, 58.5, 40.3, 29.1
    u, v, d = rng.uniform(0, 80, 50), rng.uniform(0, 60, 50), rng.uniform(0.2, 9.0, 50)
    for _ in range(20):
        t, q = rng.uniform(-5, 5, 3), Rotation.random(random_state=rng).as_quat()
        # the official example: camera point ((u-cx)d/fx, d, -(v-cy)d/fy), then the camera pose R p + t
        bb_cam = np.stack([(u - cx) * d / fx, d, -(v - cy) * d / fy], axis=1)
        bb_world = bb_cam @ Rotation.from_quat(q).as_matrix().T + t
        pose = pose_from_benchbot_camera(t, q)
        optical = np.stack([(u - cx) * d / fx, (v - cy) * d / fy, d, np.ones_like(d)], axis=1)
        np.testing.assert_allclose((optical @ pose.T)[:, :3], bb_world, rtol=0, atol=1e-9)
        t_back, q_back = pose_to_benchbot_camera(pose)
        np.testing.assert_allclose(pose_from_benchbot_camera(t_back, q_back), pose, rtol=0, atol=1e-12)
    np.testing.assert_array_equal(T_BBCAM_OPTICAL[:3, :3].T, [[1, 0, 0], [0, 0, -1], [0, 1, 0]])  # its columns


def test_frame_observation_frame_round_trip_is_exact(rng):
    frame = synthetic_frame(rng, pose_gt=random_pose(rng))
    obs = observation_from_frame(frame)
    again = frame_from_observation(obs, index=frame.index, timestamp=frame.timestamp)
    np.testing.assert_array_equal(again.rgb, frame.rgb)
    np.testing.assert_array_equal(again.depth, frame.depth)
    assert again.intrinsics == frame.intrinsics and again.index == 4 and again.timestamp == 4.0
    np.testing.assert_allclose(again.pose_gt, frame.pose_gt, rtol=0, atol=1e-12)
    assert again.pose_odom is None
    assert obs["image_rgb_info"]["matrix_projection"].shape == (3, 4) and obs["scene_number"] == 0
    assert obs["poses"]["camera"]["parent_frame"] == "map" and obs["laser"]["scans"].shape == (0, 2)


def test_recorded_fixtures_load_into_frames_whose_floor_lies_at_z_zero(truth):
    for i in range(3):
        obs = load_observation(i)
        frame = frame_from_observation(obs, index=i)
        check_rigid(frame.pose_gt)
        surface = truth[f"surface_{i}"]
        assert np.array_equal(frame.depth > 0, surface > 0)            # NaN (nothing hit) became 0
        points = world_points(frame, frame.pose_gt)
        floor, wall = points[surface == 1], points[surface == 2]
        assert len(floor) > 500 and len(wall) > 500
        np.testing.assert_allclose(floor @ truth["floor_plane"][:3] + truth["floor_plane"][3], 0, atol=1e-5)
        np.testing.assert_allclose(wall @ truth["wall_plane"][:3] + truth["wall_plane"][3], 0, atol=1e-5)
        assert wall[:, 2].min() > -1e-5 and wall[:, 2].max() < truth["wall_top"] + 1e-5
        # the image's bottom row sees the floor, its optical y axis points down in the world
        assert (surface[-1] == 1).all()
        assert frame.pose_gt[2, 1] < 0


def test_observation_from_frame_reproduces_the_recorded_layout():
    obs = load_observation(1)
    again = observation_from_frame(frame_from_observation(obs, index=0))
    assert set(again) == set(obs)
    for key in ("image_depth_info", "image_rgb_info", "poses", "scene_number"):
        assert_same_tree(again[key], obs[key], key)
    np.testing.assert_array_equal(again["image_rgb"], obs["image_rgb"])
    np.testing.assert_array_equal(again["image_depth"], np.nan_to_num(obs["image_depth"], nan=0.0))


def test_dead_reckoning_observations_fill_pose_odom():
    obs = load_observation(2)
    odom = frame_from_observation(obs, index=0, localisation="noisy")
    gt = frame_from_observation(obs, index=0)
    assert odom.pose_gt is None and gt.pose_odom is None
    np.testing.assert_array_equal(odom.pose_odom, gt.pose_gt)
    assert frame_from_observation(obs, index=0, localisation="dead_reckoning").pose_odom is not None
    back = frame_from_observation(observation_from_frame(odom, localisation="noisy"), 0, localisation="noisy")
    np.testing.assert_allclose(back.pose_odom, odom.pose_odom, atol=1e-12)
    with pytest.raises(InputError, match="pose_gt"):
        observation_from_frame(odom)


def test_invalid_depth_becomes_zero_and_the_readme_misspelling_is_accepted():
    obs = load_observation(0)
    obs["image_depth"][0, :4] = [np.nan, np.inf, -np.inf, -0.5]
    obs["image_depth_info"]["matrix_instrinsics"] = obs["image_depth_info"].pop("matrix_intrinsics")
    frame = frame_from_observation(obs, index=0)
    assert frame.depth.dtype == np.float32
    np.testing.assert_array_equal(frame.depth[0, :4], 0.0)
    assert (frame.depth[0, 4:] > 0).all()
    assert np.isnan(obs["image_depth"][0, 0])                           # the observation is left alone


@pytest.mark.parametrize("mutate, field", [
    (lambda o: o.pop("image_depth"), "observations.image_depth"),
    (lambda o: o.pop("image_rgb"), "observations.image_rgb"),
    (lambda o: o.update(image_rgb=o["image_rgb"][:, :, :2]), "observations.image_rgb"),
    (lambda o: o.update(image_depth=o["image_depth"][:-1]), "observations.image_depth"),
    (lambda o: o["image_depth_info"].pop("matrix_intrinsics"), "observations.image_depth_info.matrix_intrinsics"),
    (lambda o: o["image_depth_info"].update(matrix_intrinsics=np.eye(3)[:2]),
     "observations.image_depth_info.matrix_intrinsics"),
    (lambda o: o["image_depth_info"].update(width=80.5), "observations.image_depth_info.width"),
    (lambda o: o["image_depth_info"]["matrix_intrinsics"].__setitem__((0, 0), -1.0),
     "observations.image_depth_info.matrix_intrinsics.fx"),
    (lambda o: o.pop("poses"), "observations.poses"),
    (lambda o: o["poses"].pop("camera"), "observations.poses.camera"),
    (lambda o: o["poses"]["camera"].pop("translation_xyz"), "observations.poses.camera.translation_xyz"),
    (lambda o: o["poses"]["camera"].update(rotation_xyzw=[0, 0, 1]), "observations.poses.camera.rotation_xyzw"),
    (lambda o: o["poses"]["camera"].update(rotation_xyzw=[0, 0, 0, 0]), "observations.poses.camera.rotation_xyzw"),
    (lambda o: o["poses"]["camera"].update(translation_xyz=[0, np.nan, 0]),
     "observations.poses.camera.translation_xyz"),
])
def test_missing_or_ill_shaped_keys_raise_input_error_naming_the_field(mutate, field):
    obs = load_observation(0)
    mutate(obs)
    with pytest.raises(InputError) as info:
        frame_from_observation(obs, index=0)
    assert info.value.field == field


def test_unknown_localisation_is_an_input_error():
    with pytest.raises(InputError, match="localisation"):
        frame_from_observation(load_observation(0), index=0, localisation="gps")


# ---------------------------------------------------------------------------------------------- policy


def laser_obs(ahead: float) -> dict:
    """An observation whose laser sees ``ahead`` metres straight ahead and far elsewhere."""
    angles = np.deg2rad(np.arange(-180, 180, 5.0))
    ranges = np.where(np.abs(angles) < np.deg2rad(10), ahead, 9.0)
    return {"laser": {"scans": np.stack([ranges, angles], axis=1), "range_min": 0.1, "range_max": 10.0}}


def test_policy_turns_a_full_circle_in_36_steps_then_alternates_moves_and_turns():
    policy = ActivePolicy(max_steps=44)
    actions = [policy.next_action(laser_obs(3.0)) for _ in range(44)]
    assert policy.spin_steps == 36 and actions[:36] == [TURN] * 36
    assert actions[36:] == [MOVE, TURN] * 4
    assert policy.done
    with pytest.raises(RuntimeError, match="exhausted"):
        policy.next_action(laser_obs(3.0))


def test_policy_turns_instead_of_moving_when_closer_than_the_clearance():
    policy = ActivePolicy(clearance_m=1.2, max_steps=60)
    actions = [policy.next_action(laser_obs(1.0)) for _ in range(50)]
    assert actions == [TURN] * 50
    assert policy.next_action(laser_obs(1.3)) == MOVE
    # the recorded fixture: its laser sees the wall 2.8 m ahead; without laser the central depth window of the
    # camera, pitched down 20 degrees, sees the foot of the wall and the floor before it (about 2.2 m deep)
    obs = load_observation(0)
    assert distance_ahead(obs) == pytest.approx(2.8)
    no_laser = {k: v for k, v in obs.items() if k != "laser"}
    assert 2.0 < distance_ahead(no_laser) < 2.8
    assert ActivePolicy(clearance_m=5.0, max_steps=37).next_action(obs) == TURN
    tight = ActivePolicy(clearance_m=5.0, max_steps=40)
    assert [tight.next_action(no_laser) for _ in range(40)] == [TURN] * 40
    assert distance_ahead({"image_depth": np.zeros((6, 8), np.float32)}) == np.inf
    with pytest.raises(InputError, match="observations.image_depth"):
        distance_ahead({})


@pytest.mark.parametrize("kwargs, field", [({"turn_deg": 0}, "turn_deg"), ({"forward_m": -1}, "forward_m"),
                                           ({"clearance_m": 0}, "clearance_m"), ({"max_steps": -1}, "max_steps")])
def test_policy_rejects_bad_settings(kwargs, field):
    with pytest.raises(InputError) as info:
        ActivePolicy(**kwargs)
    assert info.value.field == field


# ---------------------------------------------------------------------------------------------- agent


@pytest.fixture
def fake_benchbot_api(monkeypatch) -> types.ModuleType:
    """A stand-in for ``benchbot_api``: the abstract Agent base (its three methods) and the ActionResult enum."""
    module = types.ModuleType("benchbot_api")

    class ActionResult(enum.Enum):
        SUCCESS = 0
        FINISHED = 1
        COLLISION = 2

    class Agent(abc.ABC):
        @abc.abstractmethod
        def is_done(self, action_result): ...

        @abc.abstractmethod
        def pick_action(self, observations, action_list): ...

        @abc.abstractmethod
        def save_result(self, filename, empty_results, results_format_fns): ...

    module.ActionResult, module.Agent = ActionResult, Agent
    monkeypatch.setitem(sys.modules, "benchbot_api", module)
    return module


def run_like_benchbot(agent, observations: list[dict], action_list, api) -> list[tuple]:
    """BenchBot.run's loop: ask is_done, then pick_action, then 'step' to the next observation."""
    taken, result, step = [], api.ActionResult.SUCCESS, 0
    while not agent.is_done(result):
        taken.append(agent.pick_action(observations[step % len(observations)], list(action_list)))
        step += 1
    return taken


def test_agent_feeds_frames_returns_allowed_actions_and_stops(fake_benchbot_api):
    frames = []
    agent = make_agent(frames.append, policy=ActivePolicy(max_steps=40))
    assert isinstance(agent, fake_benchbot_api.Agent)
    observations = [load_observation(i) for i in range(3)]
    taken = run_like_benchbot(agent, observations, ACTIVE, fake_benchbot_api)
    assert len(taken) == 40 and len(frames) == 40 and taken[:36] == [TURN] * 36 and MOVE in taken[36:]
    assert [f.index for f in frames] == list(range(40)) and all(f.pose_gt is not None for f in frames)
    assert agent.is_done(fake_benchbot_api.ActionResult.SUCCESS)
    # only turning allowed: the policy's moves are skipped
    turner = make_agent(lambda f: None, policy=ActivePolicy(max_steps=60))
    assert all(a[0] == "move_angle" for a in run_like_benchbot(turner, observations, ["move_angle"],
                                                                fake_benchbot_api))


def test_passive_agent_moves_next_until_the_trajectory_finishes(fake_benchbot_api):
    frames = []
    agent = make_agent(frames.append, localisation="noisy")
    assert not agent.is_done(fake_benchbot_api.ActionResult.SUCCESS)
    assert agent.pick_action(load_observation(1), ["move_next"]) == ("move_next", {})
    assert frames[0].pose_odom is not None and frames[0].pose_gt is None
    assert agent.is_done(fake_benchbot_api.ActionResult.FINISHED)
    assert agent.is_done(fake_benchbot_api.ActionResult.COLLISION)
    with pytest.raises(RuntimeError, match="ActivePolicy"):
        agent.pick_action(load_observation(1), ACTIVE)


def test_agent_save_result_writes_a_results_file_that_load_results_reads(fake_benchbot_api, tmp_path):
    probs = np.zeros((2, len(DEFAULT_CLASS_LIST)))
    probs[0, DEFAULT_CLASS_LIST.index("chair")] = 0.9
    probs[1, DEFAULT_CLASS_LIST.index("table")] = 1.0
    object_map = ObjectMap(DEFAULT_CLASS_LIST, [[1.0, 2.0, 0.4], [3.0, -1.0, 0.5]],
                           [[0.5, 0.5, 0.8], [1.2, 0.8, 0.75]], probs)
    agent = make_agent(lambda f: None, results_path=tmp_path / "copy" / "results.json",
                       build_object_map=lambda: object_map)
    empty = {"task_details": {"name": "semantic_slam:active:ground_truth", "results_format": "object_map"},
             "environment_details": [{"name": "miniroom", "variant": 1}],
             "results": {"objects": [], "class_list": list(DEFAULT_CLASS_LIST)}}
    agent.save_result(str(tmp_path / "benchbot_result"), copy.deepcopy(empty), {})
    for path in (tmp_path / "benchbot_result", tmp_path / "copy" / "results.json"):
        res = load_results(path)
        np.testing.assert_array_equal(res.object_map.centroids, object_map.centroids)
        np.testing.assert_array_equal(res.object_map.label_probs, object_map.label_probs)
        assert res.environments[0].key == "miniroom:1" and res.task_details["name"].startswith("semantic_slam")
    make_agent(lambda f: None).save_result(str(tmp_path / "empty.json"), copy.deepcopy(empty), {})
    assert len(load_results(tmp_path / "empty.json").object_map) == 0


def test_make_agent_without_benchbot_api_says_how_to_install_it(monkeypatch):
    monkeypatch.setitem(sys.modules, "benchbot_api", None)
    with pytest.raises(ImportError, match="pip install benchbot_api"):
        make_agent(lambda f: None)
