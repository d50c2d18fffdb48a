"""The bev detector: rasteriser, target encoding and decoding, NMS, label modes and the bundled weights."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import torch

from semmap.boxes import box_overlaps
from semmap.detection import make_detector
from semmap.detection import DetectorConfig
from semmap.detection.base import CLASS_LIST, OBJECT_CLASSES
from semmap.detection.bev import (CELL, CHANNELS, FLIPS, N_SLICES, BevDetector, BevModel, Grid,
                                  bundled_weights_path, decode, encode_targets, floor_height, make_grid, nms_3d,
                                  rasterise, unflip)
from semmap.evaluation.omq import score_map
from semmap.mapping import MappingConfig, WorldMap
from semmap.sources import open_source
from semmap.sources.spec import SceneSpec
from semmap.sources.synthetic.random_scene import random_ground_truth
from semmap.sources.synthetic.render import SensorConfig
from semmap.types import GroundTruthMap

STEP = 0.02

#: The notes of the bundled models, outside the package.
_NOTES = Path(__file__).resolve().parents[2] / "reports" / "training" / "notes"


def floor_and_box(box_lo=(0.52, 0.31, 0.0), box_hi=(1.13, 0.74, 0.6)):
    """A 3 x 3 m grey floor at z = 0.1 and the red top and sides of a box on it, at 2 cm spacing."""
    xs = np.arange(-1.0, 2.0, STEP)
    floor = np.stack(np.meshgrid(xs, xs, [0.1], indexing="ij"), -1).reshape(-1, 3)
    lo, hi = np.asarray(box_lo) + [0, 0, 0.1], np.asarray(box_hi) + [0, 0, 0.1]
    gx, gy, gz = (np.arange(lo[i], hi[i] + 1e-9, STEP) for i in range(3))
    faces = [np.stack(np.meshgrid(gx, gy, [hi[2]], indexing="ij"), -1).reshape(-1, 3)]
    for x in (lo[0], hi[0]):
        faces.append(np.stack(np.meshgrid([x], gy, gz, indexing="ij"), -1).reshape(-1, 3))
    for y in (lo[1], hi[1]):
        faces.append(np.stack(np.meshgrid(gx, [y], gz, indexing="ij"), -1).reshape(-1, 3))
    box = np.vstack(faces)
    inside = np.all((floor[:, :2] > lo[:2]) & (floor[:, :2] < hi[:2]), axis=1)
    points = np.vstack([floor[~inside], box])
    colors = np.vstack([np.full((int((~inside).sum()), 3), 0.5), np.tile([0.8, 0.1, 0.1], (len(box), 1))])
    return points, colors, lo, hi


def test_floor_is_a_low_percentile_and_the_grid_covers_the_points_in_whole_blocks():
    points, _, _, _ = floor_and_box()
    assert floor_height(points) == pytest.approx(0.1)
    grid = make_grid(points)
    assert grid.shape[0] % 16 == 0 and grid.shape[1] % 16 == 0
    assert np.all(grid.origin < points[:, :2].min(0))
    assert np.all(grid.origin + np.array(grid.shape) * CELL > points[:, :2].max(0))


def test_rasteriser_puts_a_box_in_its_cells_slices_and_colour_channels():
    points, colors, lo, hi = floor_and_box()
    grid = make_grid(points)
    x = rasterise(points, colors, grid)
    assert x.shape == (len(CHANNELS), *grid.shape) and x.dtype == np.float32
    ch = {name: i for i, name in enumerate(CHANNELS)}
    # A cell well inside the box's footprint: only its top face (0.6 m above the floor) is there.
    ix, iy = np.floor(((lo[:2] + hi[:2]) / 2 - grid.origin) / CELL).astype(int)
    assert x[ch["count_0.60_0.70"], ix, iy] > 0
    assert np.all(np.delete(x[:N_SLICES, ix, iy], ch["count_0.60_0.70"]) == 0)
    assert x[ch["z_max"], ix, iy] == pytest.approx(0.6 / 2.4, abs=1e-6)
    np.testing.assert_allclose(x[[ch["r_top"], ch["g_top"], ch["b_top"]], ix, iy], [0.8, 0.1, 0.1], atol=1e-6)
    # A cell on the box's side wall has points in every slice up to its top.
    sx = int(np.floor((lo[0] - grid.origin[0]) / CELL))
    assert np.all(x[ch["count_0.03_0.10"]:ch["count_0.60_0.70"] + 1, sx, iy] > 0)
    # A floor cell away from the box: floor band only, floor colour not counted as above-floor colour.
    fx, fy = np.floor((np.array([-0.5, -0.5]) - grid.origin) / CELL).astype(int)
    assert x[0, fx, fy] > 0 and np.all(x[1:N_SLICES, fx, fy] == 0)
    assert x[ch["z_max"], fx, fy] == 0 and x[ch["r_mean"], fx, fy] == 0 and x[ch["occupied"], fx, fy] == 1


def test_encoded_boxes_decode_back_to_themselves():
    """Targets written as the network's output decode to the same boxes, classes and order of confidence."""
    grid = Grid(np.array([-1.0, -2.0]), 0.05, (64, 96))
    centroids = np.array([[0.33, 0.71, 0.5], [1.02, -0.4, 0.8]])
    extents = np.array([[0.5, 0.4, 0.9], [0.08, 0.07, 0.1]])
    heat, reg, mask = encode_targets(grid, centroids, extents, np.array([3, 17]))
    assert heat.shape == (30, 32, 48) and reg.shape == (6, 32, 48) and np.sum(mask == 1) == 2
    assert heat[3].max() == 1 and heat[17].max() == 1 and np.all(heat[np.r_[0:3, 4:17, 18:30]] == 0)
    p = np.clip(heat, 1e-4, 1 - 1e-4)
    det = decode(np.log(p / (1 - p)), reg, grid, threshold=0.5)
    assert len(det) == 2
    order = np.argsort(det.centroids[:, 0])
    np.testing.assert_allclose(det.centroids[order], centroids, atol=1e-6)
    np.testing.assert_allclose(det.extents[order], extents, atol=1e-6)
    assert det.class_logits[order].argmax(1).tolist() == [3, 17]


@pytest.mark.parametrize("dims", FLIPS[1:])
def test_targets_of_mirrored_boxes_unflip_onto_the_targets_of_the_boxes(dims):
    """What ``predict`` does to a mirrored grid's outputs: the heatmaps and box regressions of boxes mirrored
    about the grid's centre, mapped back by ``unflip``, are those of the boxes themselves."""
    grid = Grid(np.array([-1.0, -2.0]), 0.05, (64, 96))
    centroids = np.array([[0.33, 0.71, 0.5], [1.02, -0.43, 0.8], [-0.52, 1.93, 0.3]])  # off the cell edges
    extents = np.array([[0.5, 0.4, 0.9], [0.08, 0.07, 0.1], [0.3, 0.9, 0.6]])
    centre = grid.origin + np.array(grid.shape) * CELL / 2
    mirrored = centroids.copy()
    for dim in dims:
        axis = dim - 2
        mirrored[:, axis] = 2 * centre[axis] - mirrored[:, axis]
    classes = np.array([3, 17, 8])
    heat, reg, mask = (torch.from_numpy(a)[None] for a in encode_targets(grid, centroids, extents, classes))
    m_heat, m_reg, m_mask = (torch.from_numpy(a)[None] for a in encode_targets(grid, mirrored, extents, classes))
    back_heat, back_reg = unflip(m_heat, m_reg, dims)
    np.testing.assert_allclose(back_heat.numpy(), heat.numpy(), atol=1e-6)
    np.testing.assert_array_equal(torch.flip(m_mask, [d - 1 for d in dims]).numpy(), mask.numpy())
    centres = (mask == 1)[:, None].expand_as(reg)
    np.testing.assert_allclose(back_reg[centres].numpy(), reg[centres].numpy(), atol=1e-6)


@pytest.mark.slow
def test_flips_are_stored_with_the_weights_and_change_what_predict_returns(tmp_path):
    points, colors, lo, hi = floor_and_box()
    model = BevModel.load()
    model.threshold = 0.01
    for flips in (False, True):
        model.flips = flips
        model.save(tmp_path / f"flips_{flips}.pt")
        assert BevModel.load(tmp_path / f"flips_{flips}.pt").flips is flips
    plain = BevModel.load(tmp_path / "flips_False.pt").predict(points, colors)[0]
    flipped = BevModel.load(tmp_path / "flips_True.pt").predict(points, colors)[0]
    assert len(plain) and len(flipped)
    assert not np.allclose(plain.score[0], flipped.score[0])


def test_a_single_heatmap_peak_gives_one_box_at_its_cell_with_the_regressed_extent():
    grid = Grid(np.array([0.0, 0.0]), 0.0, (32, 32))
    logits = np.full((30, 16, 16), -8.0)
    logits[5, 4, 9] = 2.0                        # sigmoid 0.88 at output cell (4, 9), class 5
    logits[5, 3:6, 8:11] = np.maximum(logits[5, 3:6, 8:11], 0.0)
    reg = np.zeros((6, 16, 16))
    reg[:, 4, 9] = [0.25, 0.5, 2.0, 8.0, np.log(0.3), np.log(0.2)]
    det = decode(logits, reg, grid, threshold=0.3)
    assert len(det) == 1
    np.testing.assert_allclose(det.centroids[0], [(4.25) * 0.1, 9.5 * 0.1, 0.5], atol=1e-9)
    np.testing.assert_allclose(det.extents[0], [0.3, 0.2, 0.6], atol=1e-9)
    assert det.score[0] == pytest.approx(1 / (1 + np.exp(-2.0)))
    assert len(decode(logits, reg, grid, threshold=0.95)) == 0


def test_nms_drops_a_near_duplicate_but_keeps_an_object_stacked_on_another():
    centroids = np.array([[0.0, 0.0, 0.4], [0.05, 0.0, 0.4], [0.0, 0.0, 0.85]])
    extents = np.array([[0.6, 0.6, 0.8], [0.6, 0.6, 0.8], [0.1, 0.1, 0.1]])
    keep = nms_3d(centroids, extents, np.array([0.9, 0.8, 0.5]))
    assert keep.tolist() == [0, 2]


def test_make_detector_builds_bev_from_its_config_name():
    assert isinstance(make_detector(DetectorConfig(name="bev")), BevDetector)


@pytest.fixture(scope="module")
def detector() -> BevDetector:
    return BevDetector(DetectorConfig(name="bev"))


def rendered_room(seed: int) -> WorldMap:
    """Random room ``seed`` rendered small (160 x 120, every 5th frame of the active path, Kinect-like noise)
    and fused with ground-truth poses: a sparser map than the pipeline's, in a few seconds."""
    sensor = SensorConfig(width=160, height=120, fx=131.25, fy=131.25, cx=79.5, cy=59.5)
    source = open_source(SceneSpec(name=f"random_{seed}", kind="random", layout_seed=seed), sensor=sensor, seed=seed)
    world = WorldMap(MappingConfig(stride=1))
    for i in range(0, source.n_frames, 5):
        frame = source.frame(i)
        world.integrate(frame, frame.pose_gt)
    return world


@pytest.fixture(scope="module")
def held_out_room() -> tuple[WorldMap, GroundTruthMap]:
    """Held-out random room 5003 (bev and geometric train on layout seeds 1000-1299) and its ground truth."""
    return rendered_room(5003), random_ground_truth(5003)


def test_bundled_weights_are_small_and_load_with_their_calibration_and_threshold():
    path = bundled_weights_path()
    assert path.exists() and path.stat().st_size < 20_000_000
    model = BevModel.load()
    assert 0 < model.threshold < 1 and model.calibration.temperature > 0
    assert (path.parent / "card.json").exists() and (_NOTES / "bev.md").exists()   # the log stays in git history


def test_label_probs_are_distributions_over_the_class_list_with_the_rest_background(held_out_room):
    world, _ = held_out_room
    for labels in ("calibrated", "scores"):
        omap = BevDetector(DetectorConfig(name="bev", labels=labels)).detect(world)
        assert len(omap) > 0 and omap.class_list == CLASS_LIST
        assert np.all(omap.label_probs >= 0) and np.all(omap.label_probs.sum(1) <= 1 + 1e-9)
        assert np.all(omap.label_probs[:, CLASS_LIST.index("background")] == 0)
    one_hot = BevDetector(DetectorConfig(name="bev", labels="one_hot", one_hot_confidence=0.9)).detect(world)
    ranked = np.sort(one_hot.label_probs, 1)
    assert len(one_hot) == len(omap) and np.all(ranked[:, -1] == 0.9) and np.all(ranked[:, -2] == 0)


def test_class_restriction_leaves_only_the_allowed_classes(held_out_room):
    omap = BevDetector(DetectorConfig(name="bev", classes=["table", "chair"])).detect(held_out_room[0])
    allowed = [CLASS_LIST.index("table"), CLASS_LIST.index("chair")]
    assert len(omap) > 0 and np.all(np.delete(omap.label_probs, allowed, axis=1) == 0)


def test_weights_path_in_the_config_overrides_the_bundled_weights(held_out_room, tmp_path):
    """A copy of the bundled model whose peak threshold no score reaches reports nothing."""
    model = BevModel.load()
    model.threshold = 1.0
    model.save(tmp_path / "strict.pt")
    strict = BevDetector(DetectorConfig(name="bev", weights=str(tmp_path / "strict.pt")))
    assert len(strict.detect(held_out_room[0])) == 0


def test_an_empty_world_map_gives_an_empty_object_map(detector):
    omap = detector.detect(WorldMap(MappingConfig()))
    assert len(omap) == 0 and omap.class_list == CLASS_LIST


def test_the_bundled_detector_boxes_most_seen_objects_of_a_held_out_random_room(detector, held_out_room):
    """At 3D IoU > 0.25 most GT objects with map points in their box are found, most of them with the right top
    class, and OMQ is far above that of no map."""
    world, gt = held_out_room
    omap = detector.detect(world)
    points = world.points()[0]
    seen = np.array([np.all((points >= c - e / 2) & (points <= c + e / 2), axis=1).sum() >= 10
                     for c, e in zip(gt.centroids, gt.extents)])
    _, iou = box_overlaps(gt.centroids, gt.extents, omap.centroids, omap.extents)
    found = (iou.max(1) > 0.25) & seen
    assert found.sum() >= seen.sum() / 2, (found.sum(), seen.sum())
    top = np.array(OBJECT_CLASSES)[omap.label_probs[iou.argmax(1), :len(OBJECT_CLASSES)].argmax(1)]
    assert np.mean(top[found] == np.array(gt.classes)[found]) >= 0.5
    assert score_map(gt, omap).omq > 0.2
