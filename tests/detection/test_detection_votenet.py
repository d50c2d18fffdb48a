"""The votenet detector: sampling and grouping, the network's outputs, decoding with NMS, the bundled weights."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from semmap.detection import DetectorConfig
from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES
from semmap.detection.votenet import (HEAD_OUTPUTS, MAX_HEIGHT, MIN_HEIGHT, N_FEATURES, N_POINTS, N_PROPOSALS, SEEDS,
                                      VoteNet, VoteNetDetector, VoteNetModel, ball_query, bundled_weights_path, decode,
                                      farthest_point_sample, object_points, prepare)

STEP = 0.02

#: The notes of the bundled models, outside the package.
_NOTES = Path(__file__).resolve().parents[2] / "reports" / "training" / "notes"


@pytest.fixture(autouse=True, scope="module")
def one_thread():
    """Inference runs on one thread, as the pipeline's jobs do: on the shared 2-core machine, torch's default
    threads contend with the other jobs and make each forward pass many times slower."""
    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


class CloudMap:
    """A stand-in for ``WorldMap`` holding a fixed coloured cloud (all a map-only detector reads)."""

    def __init__(self, points: np.ndarray, colors: np.ndarray):
        self._points, self._colors = points, colors

    def budgeted_points(self, seed: int = 0) -> tuple[np.ndarray, np.ndarray]:
        return self._points, self._colors


def box_surface(lo, hi) -> np.ndarray:
    """Points every ``STEP`` on the top and four sides of the axis-aligned box ``lo``..``hi``."""
    lo, hi = np.asarray(lo, float), np.asarray(hi, float)
    gx, gy, gz = (np.arange(lo[i], hi[i] + 1e-9, STEP) for i in range(3))
    faces = [np.stack(np.meshgrid(gx, gy, [hi[2]], indexing="ij"), -1).reshape(-1, 3)]
    faces += [np.stack(np.meshgrid([x], gy, gz, indexing="ij"), -1).reshape(-1, 3) for x in (lo[0], hi[0])]
    faces += [np.stack(np.meshgrid(gx, [y], gz, indexing="ij"), -1).reshape(-1, 3) for y in (lo[1], hi[1])]
    return np.vstack(faces)


def room_with_boxes() -> tuple[np.ndarray, np.ndarray]:
    """A 4 x 4 m grey floor with two 2.4 m walls and three coloured boxes (table-, cabinet- and cup-sized)."""
    xs = np.arange(-2.0, 2.0, STEP)
    zs = np.arange(0.0, 2.4, STEP)
    floor = np.stack(np.meshgrid(xs, xs, [0.0], indexing="ij"), -1).reshape(-1, 3)
    walls = np.vstack([np.stack(np.meshgrid([-2.0], xs, zs, indexing="ij"), -1).reshape(-1, 3),
                       np.stack(np.meshgrid(xs, [2.0], zs, indexing="ij"), -1).reshape(-1, 3)])
    boxes = [((-0.5, -0.4, 0.0), (0.7, 0.4, 0.75), (0.6, 0.4, 0.2)),
             ((1.2, 1.3, 0.0), (1.8, 1.9, 1.0), (0.9, 0.9, 0.9)),
             ((0.0, -0.05, 0.75), (0.08, 0.03, 0.85), (0.9, 0.1, 0.1))]
    parts, colors = [floor, walls], [np.full((len(floor), 3), 0.5), np.full((len(walls), 3), 0.7)]
    for lo, hi, rgb in boxes:
        surface = box_surface(lo, hi)
        parts.append(surface)
        colors.append(np.tile(rgb, (len(surface), 1)))
    return np.vstack(parts), np.vstack(colors)


def test_farthest_point_sampling_picks_the_corners_of_a_cube_first():
    """Eight cube corners among points inside it: from corner 0 the next pick is the opposite corner, and the
    first eight picks are the eight corners, each once."""
    corners = np.array([[x, y, z] for x in (0, 1) for y in (0, 1) for z in (0, 1)], float)
    inside = np.random.default_rng(0).uniform(0.2, 0.8, (500, 3))
    points = np.vstack([corners, inside])
    picked = farthest_point_sample(points, 8)
    assert picked[0] == 0 and picked[1] == 7
    assert sorted(picked.tolist()) == list(range(8))
    more = farthest_point_sample(points, 100)
    assert len(set(more.tolist())) == 100


def test_farthest_point_samples_are_no_closer_to_each_other_than_any_point_is_to_them():
    """FPS's spread: the 16 picks from a dense unit square are pairwise at least as far apart as the farthest
    square point is from its nearest pick, and that covering radius is near a 4 x 4 grid's (0.24)."""
    g = np.linspace(0, 1, 101)
    square = np.stack(np.meshgrid(g, g, [0.0], indexing="ij"), -1).reshape(-1, 3)
    picked = square[farthest_point_sample(square, 16)]
    pairwise = np.linalg.norm(picked[:, None] - picked[None], axis=-1) + np.eye(16) * 9
    covering = np.linalg.norm(square[:, None] - picked[None], axis=-1).min(1).max()
    assert pairwise.min() >= covering - 1e-9
    assert covering < 0.3


def test_ball_query_returns_the_nearest_neighbours_within_the_radius_only():
    """Against brute force over a 6 m cloud (many tiles): every index lies within the radius; a ball with at
    most k points returns exactly them, padded with the nearest (the centre itself); a fuller ball returns its
    k nearest points."""
    rng = np.random.default_rng(1)
    points = rng.uniform([-3, -3, 0], [3, 3, 2], (4000, 3)).astype(np.float32)
    centres_idx = rng.choice(len(points), 300, replace=False)
    radius, k, eps = 0.3, 8, 1e-4
    idx = ball_query(points[centres_idx], points, radius, k)
    assert idx.shape == (300, k) and idx.dtype == np.int64
    d = np.linalg.norm(points[centres_idx][:, None] - points[None], axis=-1)
    assert np.all(np.take_along_axis(d, idx, axis=1) <= radius + eps)
    sparse = full = 0
    for row, c, dist in zip(idx, centres_idx, d):
        got = set(row.tolist())
        if np.sum(dist <= radius + eps) <= k:
            sparse += 1
            assert set(np.flatnonzero(dist < radius - eps).tolist()) <= got
            assert np.sum(row == c) == k - len(got) + 1
        else:
            full += 1
            assert len(got) == k
            assert dist[row].max() <= np.sort(dist)[k - 1] + eps
    assert sparse > 10 and full > 10


def test_object_points_drop_the_floor_and_walls_and_keep_the_boxes():
    points, colors = room_with_boxes()
    kept, kept_colors, floor = object_points(points, colors)
    assert floor == pytest.approx(0.0, abs=0.01)
    assert len(kept) == len(kept_colors) and kept[:, 2].min() > 0.02
    assert kept[:, 0].min() > -1.9 and kept[:, 1].max() < 1.95      # the walls at x = -2 and y = 2 are gone
    on_boxes = np.sum(np.any(colors != [0.5, 0.5, 0.5], axis=1) & np.any(colors != [0.7, 0.7, 0.7], axis=1))
    assert len(kept) >= 0.8 * on_boxes


def test_prepare_draws_points_in_the_height_range_relative_to_the_floor_and_the_median():
    points, colors = room_with_boxes()
    xyz, feats, origin = prepare(points, colors, 0.0, np.random.default_rng(0))
    assert xyz.shape == (N_POINTS, 3) and feats.shape == (N_FEATURES, N_POINTS)
    assert origin[2] == 0.0
    in_range = (points[:, 2] >= MIN_HEIGHT) & (points[:, 2] <= MAX_HEIGHT)
    np.testing.assert_allclose(origin[:2], np.median(points[in_range, :2], axis=0), atol=1e-4)
    assert xyz[:, 2].min() >= MIN_HEIGHT - 1e-6 and xyz[:, 2].max() <= MAX_HEIGHT + 1e-6
    np.testing.assert_allclose(feats[3], xyz[:, 2])
    assert np.all(np.abs(feats[:3]) <= 0.5)
    assert prepare(points[:50], colors[:50], 0.0, np.random.default_rng(0)) is None


def test_forward_pass_gives_seeds_votes_and_proposal_heads_of_the_right_shapes():
    torch.manual_seed(0)
    net = VoteNet().eval()
    xyz = torch.rand(1, 3000, 3) * torch.tensor([4.0, 4.0, 2.0])
    feats = torch.rand(1, N_FEATURES, 3000) - 0.5
    with torch.inference_mode():
        out = net(xyz, feats)
    assert out["seed_xyz"].shape == out["vote_xyz"].shape == (1, SEEDS, 3)
    assert out["cluster_xyz"].shape == out["centre"].shape == out["log_extent"].shape == (1, N_PROPOSALS, 3)
    assert out["objectness"].shape == (1, N_PROPOSALS)
    assert out["class_logits"].shape == (1, N_PROPOSALS, len(OBJECT_CLASSES))
    assert HEAD_OUTPUTS == 1 + 3 + 3 + len(OBJECT_CLASSES)
    assert all(torch.isfinite(v).all() for v in out.values())


def test_decoding_keeps_the_best_box_of_each_overlapping_cluster_in_world_coordinates():
    """Three near-duplicates at one place and two at another give two boxes, each its cluster's best; a box
    under the threshold is dropped; the map origin is added back."""
    centre = torch.tensor([[0.0, 0.0, 0.4], [0.03, 0.0, 0.4], [0.0, 0.02, 0.42],
                           [2.0, 1.0, 0.1], [2.01, 1.0, 0.1], [-1.0, -1.0, 0.5]])
    extent = torch.tensor([[0.6, 0.6, 0.8]] * 3 + [[0.2, 0.2, 0.2]] * 2 + [[0.3, 0.3, 0.3]])
    score = torch.tensor([0.7, 0.9, 0.8, 0.6, 0.95, 0.2])
    logits = torch.zeros(6, len(OBJECT_CLASSES))
    logits[:, 4] = 3.0
    out = {"centre": centre[None], "log_extent": torch.log(extent)[None],
           "objectness": torch.logit(score)[None], "class_logits": logits[None]}
    origin = np.array([10.0, 20.0, 0.5])
    det = decode(out, origin, threshold=0.5)
    assert len(det) == 2
    np.testing.assert_allclose(det.score, [0.95, 0.9], rtol=1e-6)
    np.testing.assert_allclose(det.centroids, centre[[4, 1]].numpy() + origin, atol=1e-6)
    np.testing.assert_allclose(det.extents, extent[[4, 1]].numpy(), atol=1e-6)
    assert det.class_logits.argmax(1).tolist() == [4, 4]


@pytest.fixture(scope="module")
def model() -> VoteNetModel:
    return VoteNetModel.load()


@pytest.fixture(scope="module")
def boxes_map() -> CloudMap:
    return CloudMap(*room_with_boxes())


def detector_with(model: VoteNetModel, **config) -> VoteNetDetector:
    """A ``VoteNetDetector`` of ``config`` sharing the already loaded bundled model."""
    detector = VoteNetDetector.__new__(VoteNetDetector)
    detector.config, detector.model = DetectorConfig(**config), model
    return detector


def test_bundled_weights_are_small_load_with_weights_only_and_come_with_their_note_and_log():
    path = bundled_weights_path()
    assert path.exists() and path.stat().st_size < 20_000_000
    model = VoteNetModel.from_state(torch.load(path, map_location="cpu", weights_only=True))
    assert 0 < model.threshold < 1 and model.calibration.temperature > 0
    assert (path.parent / "card.json").exists() and (_NOTES / "votenet.md").exists()   # the log stays in git history


@pytest.mark.parametrize("labels", ["calibrated", "scores"])
def test_detect_on_a_cloud_of_boxes_gives_distributions_over_the_class_list_the_rest_background(
        model, boxes_map, labels):
    omap = detector_with(model, labels=labels).detect(boxes_map)
    assert len(omap) > 0 and omap.class_list == CLASS_LIST
    assert omap.label_probs.shape == (len(omap), len(CLASS_LIST))
    assert np.all(omap.label_probs >= 0) and np.all(omap.label_probs.sum(1) <= 1 + 1e-9)
    assert np.all(omap.label_probs[:, CLASS_LIST.index("background")] == 0)
    assert np.all(omap.extents > 0) and np.all(np.isfinite(omap.centroids))


def test_the_same_map_and_seed_give_the_same_detections(model, boxes_map):
    a, b = (detector_with(model, labels="scores").detect(boxes_map) for _ in range(2))
    np.testing.assert_array_equal(a.centroids, b.centroids)
    np.testing.assert_array_equal(a.label_probs, b.label_probs)


def test_class_restriction_and_one_hot_labels_apply_to_votenet_detections(model, boxes_map):
    allowed = [CLASS_LIST.index("table"), CLASS_LIST.index("chair")]
    restricted = detector_with(model, labels="scores", classes=["table", "chair"]).detect(boxes_map)
    assert np.all(np.delete(restricted.label_probs, allowed, axis=1) == 0)
    one_hot = detector_with(model, labels="one_hot", one_hot_confidence=0.9).detect(boxes_map)
    assert len(one_hot) > 0 and np.all(np.sort(one_hot.label_probs, 1)[:, -1] == 0.9)


def test_weights_path_in_the_config_overrides_the_bundled_weights(model, boxes_map, tmp_path):
    """A copy of the bundled model whose threshold no objectness reaches reports nothing."""
    strict = VoteNetModel(model.net, model.calibration, 1.01, model.provenance)
    strict.save(tmp_path / "strict.pt")
    assert len(VoteNetDetector(DetectorConfig(weights=str(tmp_path / "strict.pt"))).detect(boxes_map)) == 0


def test_an_empty_map_gives_an_empty_object_map(model):
    omap = detector_with(model).detect(CloudMap(np.zeros((0, 3)), np.zeros((0, 3))))
    assert len(omap) == 0 and omap.class_list == CLASS_LIST


def test_make_detector_builds_votenet_from_its_config_name():
    from semmap.detection import make_detector
    from semmap.detection.votenet import VoteNetDetector

    assert isinstance(make_detector(DetectorConfig(name="votenet")), VoteNetDetector)
