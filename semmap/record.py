"""Rerun logging of a pipeline run: thin ``log_*`` functions that write one fixed entity tree.

Open the file with ``rerun DIR/recording.rrd`` (the viewer ships with ``rerun-sdk``). Nothing here spawns a
viewer or opens a socket: ``open_recording`` returns a non-global ``RecordingStream`` whose only sink is the
file, written under a temporary name until ``close_recording`` flushes it and renames it into place (a run
killed mid-way leaves no truncated recording).

Entity tree (poses are ``T_world_camera``; the world is z up, metres)::

    world                          ViewCoordinates RIGHT_HAND_Z_UP, AnnotationContext (class id -> name, colour)
    world/camera                   Transform3D, camera-to-world, on the ``frame`` timeline
    world/camera/image             Pinhole (camera_xyz RDF), scaled to the logged image size
    world/camera/image/rgb         EncodedImage (JPEG) or Image
    world/camera/image/depth       DepthImage, metres (meter=1)
    world/trajectory/estimated     LineStrips3D, static, orange
    world/trajectory/ground_truth  LineStrips3D, static, green
    world/map                      Points3D, static, at most ``max_map_points``
    world/objects/predicted        Boxes3D, static, one per ObjectMap row, in row order
    world/objects/ground_truth     Boxes3D, static, one per GroundTruthMap row, in row order

A scene change detection run (``semmap.scd``) logs each scene's map and trajectories under
``world/scene_1/`` and ``world/scene_2/`` (``map``, ``trajectory/...``), and the changes as
``world/changes/predicted`` and ``world/changes/ground_truth``, coloured by state (``STATE_COLORS``: added
green, removed red), labelled and sized by SCD status as the objects are by OMQ status; the candidates judged
unchanged are ``world/changes/unchanged``, grey.

Images and the camera are logged every ``frame_stride``-th frame (``frame.index % frame_stride == 0``), on
the sequence timeline ``frame`` set to ``frame.index``; everything else is static.

Boxes take their colour from the class (``class_ids`` index ``CLASS_LIST``; one annotation context on
``world`` names and colours them all). The OMQ status is shown twice: in the label (``"chair 0.83 TP"``,
``"table FN"``) and as the wireframe's line radius, so errors stand out from across the room: TP 1 cm,
FP and FN 3 cm, ignored (a proposal inside a group) 0.5 cm; boxes without a status (no per-object table)
are drawn at 1 cm.
"""

from __future__ import annotations

import colorsys
import io
import logging
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pandas as pd
import rerun as rr
import rerun.blueprint as rrb
from PIL import Image as PILImage

from semmap.detection.base import CLASS_LIST
from semmap.io.benchbot import ClassVocabulary
from semmap.io.files import partial_path
from semmap.types import Frame, GroundTruthMap, Intrinsics, ObjectMap, Trajectory

log = logging.getLogger(__name__)

#: The sequence timeline images and the camera are logged on (its value is ``Frame.index``).
FRAME_TIMELINE = "frame"

#: Wireframe line radius (metres) per OMQ status; ``None``: the box has no status.
STATUS_RADII: dict[str | None, float] = {"TP": 0.01, "FP": 0.03, "FN": 0.03, "ignored": 0.005, None: 0.01}

_TRAJECTORY_COLORS = {"estimated": (255, 140, 0), "ground_truth": (40, 200, 80)}
_TRAJECTORY_RADIUS = 0.01
#: Scene change detection: boxes coloured by the change's (most probable) state.
STATE_COLORS = {"added": (40, 200, 80), "removed": (230, 50, 50), "unchanged": (150, 150, 150)}
_BACKGROUND_COLOR = (128, 128, 128)


@dataclass(frozen=True)
class RecordConfig:
    """Whether a run writes a Rerun recording, and how much of it: images dominate the file size."""

    #: Write ``recording.rrd`` at all; when off, ``open_recording`` returns a disabled stream and every
    #: ``log_*`` returns at once.
    enabled: bool = True
    #: Log images and the camera every n-th frame (the trajectory always has all poses).
    frame_stride: int = 5
    #: RGB and depth are downscaled by this factor (0 < scale <= 1) before logging; the pinhole follows.
    image_scale: float = 0.5
    #: RGB is JPEG-compressed at this quality (1-100); 0 logs raw pixels.
    jpeg_quality: int = 80
    #: Log depth images.
    depth: bool = True
    #: At most this many map points are logged (a seeded random subset if the map has more).
    max_map_points: int = 200_000

    def __post_init__(self) -> None:
        if self.frame_stride < 1:
            raise ValueError(f"record.frame_stride must be at least 1, got {self.frame_stride}")
        if not 0 < self.image_scale <= 1:
            raise ValueError(f"record.image_scale must be in (0, 1], got {self.image_scale}")
        if not 0 <= self.jpeg_quality <= 100:
            raise ValueError(f"record.jpeg_quality must be in 0..100, got {self.jpeg_quality}")
        if self.max_map_points < 0:
            raise ValueError(f"record.max_map_points must not be negative, got {self.max_map_points}")


def open_recording(path: str | Path, config: RecordConfig, application_id: str = "semmap",
                   recording_name: str | None = None) -> rr.RecordingStream:
    """A non-global recording that streams to ``path``, with the world conventions and blueprint logged.

    The annotation context and view coordinates go on ``world`` (static), so every entity below shares
    one class-id -> name/colour table; the blueprint is the file's default (``default_blueprint``).
    With ``config.enabled`` off the stream is disabled and no file is written.
    """
    if not config.enabled:
        return rr.RecordingStream(application_id, default_enabled=False)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    rec = rr.RecordingStream(application_id)
    rec.save(partial_path(path), default_blueprint=default_blueprint())
    if recording_name:
        rec.send_recording_name(recording_name)
    rec.log("world", rr.ViewCoordinates.RIGHT_HAND_Z_UP, _annotation_context(), static=True)
    log.info("recording to %s (open it with: rerun %s)", path, path)
    return rec


def close_recording(rec: rr.RecordingStream, path: str | Path) -> Path:
    """Flush ``rec`` (opened by ``open_recording(path, ...)``) and move the complete file to ``path``."""
    rec.disconnect()
    os.replace(partial_path(path), path)
    return Path(path)


def log_frame(rec: rr.RecordingStream, frame: Frame, pose: np.ndarray, config: RecordConfig) -> None:
    """Log the camera at ``pose`` and the frame's (downscaled) images, if the frame is on the stride."""
    if not rec.is_enabled() or frame.index % config.frame_stride:
        return
    rec.set_time(FRAME_TIMELINE, sequence=frame.index)
    pose = np.asarray(pose, dtype=np.float64)
    rec.log("world/camera", rr.Transform3D(translation=pose[:3, 3], mat3x3=pose[:3, :3]))
    k = frame.intrinsics
    width, height = _scaled_size(k, config.image_scale)
    rec.log("world/camera/image", _pinhole(k, width, height))
    rec.log("world/camera/image/rgb", _rgb_image(frame.rgb, width, height, config.jpeg_quality))
    if config.depth:
        rec.log("world/camera/image/depth", rr.DepthImage(_nearest_resize(frame.depth, width, height), meter=1.0))


def log_trajectories(rec: rr.RecordingStream, estimated: Trajectory, ground_truth: Trajectory | None,
                     entity: str = "world/trajectory") -> None:
    """Log the estimated and (if given) ground-truth camera paths as static line strips under ``entity``."""
    if not rec.is_enabled():
        return
    for name, trajectory in (("estimated", estimated), ("ground_truth", ground_truth)):
        if trajectory is None or not len(trajectory):
            continue
        rec.log(f"{entity}/{name}",
                rr.LineStrips3D([trajectory.positions], colors=[_TRAJECTORY_COLORS[name]],
                                radii=[_TRAJECTORY_RADIUS], labels=[name.replace("_", " ")]),
                static=True)


def log_map(rec: rr.RecordingStream, points: np.ndarray, colors: np.ndarray, config: RecordConfig,
            seed: int = 0, entity: str = "world/map") -> None:
    """Log the fused map's points (a seeded subset of ``max_map_points`` if larger) as ``entity``; float colours
    are 0..1."""
    if not rec.is_enabled():
        return
    points, colors = np.asarray(points), np.asarray(colors)
    if len(points) > config.max_map_points:
        keep = np.sort(np.random.default_rng(seed).choice(len(points), config.max_map_points, replace=False))
        log.debug("logging %d of %d map points", len(keep), len(points))
        points, colors = points[keep], colors[keep]
    if np.issubdtype(colors.dtype, np.floating):
        colors = np.round(np.clip(colors, 0.0, 1.0) * 255).astype(np.uint8)
    rec.log(entity, rr.Points3D(points, colors=colors), static=True)


def log_objects(rec: rr.RecordingStream, predicted: ObjectMap, ground_truth: GroundTruthMap | None,
                per_object: pd.DataFrame | None) -> None:
    """Log the predicted and ground-truth boxes, coloured by class, labelled and sized by OMQ status.

    ``per_object`` is ``Scores.per_object`` of ``predicted`` scored against ``ground_truth`` (its proposal
    and GT indices are row numbers of the two maps). Class names are resolved against ``CLASS_LIST``
    through the GT's synonyms; a name that resolves to none keeps its raw text with the background id.
    """
    if not rec.is_enabled():
        return
    vocab = ClassVocabulary(CLASS_LIST, dict(ground_truth.synonyms) if ground_truth is not None else {})
    pred_status, gt_status = _statuses(per_object, len(predicted), len(ground_truth or ()))

    names, class_ids, confidence = _predicted_classes(predicted, vocab)
    yaw = predicted.yaws / 2
    quaternions = np.stack([np.zeros_like(yaw), np.zeros_like(yaw), np.sin(yaw), np.cos(yaw)], axis=1)
    rec.log("world/objects/predicted", rr.Boxes3D(
        centers=predicted.centroids, half_sizes=predicted.extents / 2, quaternions=quaternions,
        class_ids=class_ids, radii=[STATUS_RADII[s] for s in pred_status],
        labels=[_label(n, c, s) for n, c, s in zip(names, confidence, pred_status)],
    ), static=True)

    if ground_truth is None:
        return
    gt_ids = [vocab.lookup(c) for c in ground_truth.classes]
    rec.log("world/objects/ground_truth", rr.Boxes3D(
        centers=ground_truth.centroids, half_sizes=ground_truth.extents / 2,
        class_ids=[vocab.background if i is None else i for i in gt_ids],
        radii=[STATUS_RADII[s] for s in gt_status],
        labels=[_label(raw if i is None else CLASS_LIST[i], None, s)
                for raw, i, s in zip(ground_truth.classes, gt_ids, gt_status)],
    ), static=True)


def log_changes(rec: rr.RecordingStream, changes: ObjectMap, truth, per_object: pd.DataFrame | None,
                candidates: pd.DataFrame | None = None) -> None:
    """Log a scene change detection map (``changes``, with states) and the true changes (``truth``, a
    ``semmap.evaluation.scd.SceneChanges``, or None), coloured by state and labelled and sized by SCD status;
    the candidates judged unchanged (``candidates`` rows not reported, ``semmap.changes.ChangeMap``) in grey."""
    if not rec.is_enabled():
        return
    if candidates is not None and (~candidates["reported"]).any():
        kept = candidates[~candidates["reported"]]
        rec.log("world/changes/unchanged", rr.Boxes3D(
            centers=kept[["cx", "cy", "cz"]].to_numpy(), half_sizes=kept[["ex", "ey", "ez"]].to_numpy() / 2,
            colors=[STATE_COLORS["unchanged"]] * len(kept), radii=[STATUS_RADII[None]] * len(kept),
            labels=[f"unchanged {c} (p {s} {p:.2f})" for c, s, p in zip(kept["class"], kept["candidate_state"],
                                                                      kept["change_prob"])]), static=True)
    vocab = ClassVocabulary(CLASS_LIST, {})
    pred_status, gt_status = _statuses(per_object, len(changes), len(truth) if truth is not None else 0)
    names, _, confidence = _predicted_classes(changes, vocab)
    states = [changes.state_list[i] for i in changes.state_probs.argmax(1)] if len(changes) else []
    rec.log("world/changes/predicted", rr.Boxes3D(
        centers=changes.centroids, half_sizes=changes.extents / 2, colors=[STATE_COLORS[s] for s in states],
        radii=[STATUS_RADII[s] for s in pred_status],
        labels=[_label(f"{state} {name}", c, s) for state, name, c, s in zip(states, names, confidence, pred_status)],
    ), static=True)
    if truth is None:
        return
    rec.log("world/changes/ground_truth", rr.Boxes3D(
        centers=truth.centroids, half_sizes=truth.extents / 2, colors=[STATE_COLORS[s] for s in truth.state_names],
        radii=[STATUS_RADII[s] for s in gt_status],
        labels=[_label(f"{state} {name}", None, s) for state, name, s in zip(truth.state_names, truth.classes,
                                                                            gt_status)],
    ), static=True)


def read_recording(path: str | Path) -> dict[str, list[dict]]:
    """A recording's stored data: per entity path (without the leading ``/``), its chunks as column dicts.

    Columns are named ``Archetype:field`` (``Boxes3D:half_sizes``) plus one per timeline (``frame``); this is
    what notebooks and tests use to check what a run logged without opening the viewer.
    """
    from collections import defaultdict

    from rerun.chunk import RrdReader

    chunks: dict[str, list[dict]] = defaultdict(list)
    for chunk in RrdReader(str(path)).stream():
        chunks[chunk.entity_path.lstrip("/")].append(chunk.to_record_batch().to_pydict())
    return dict(chunks)


def default_blueprint() -> rrb.Blueprint:
    """The layout a recording opens with: the 3D world beside the RGB and depth images, on ``frame``."""
    return rrb.Blueprint(
        rrb.Horizontal(
            rrb.Spatial3DView(origin="world", name="world"),
            rrb.Vertical(
                rrb.Spatial2DView(origin="world/camera/image/rgb", name="rgb"),
                rrb.Spatial2DView(origin="world/camera/image/depth", name="depth"),
            ),
            column_shares=[3, 1],
        ),
        rrb.TimePanel(timeline=FRAME_TIMELINE),
        collapse_panels=True,
    )


def _annotation_context() -> rr.AnnotationContext:
    """Class id ``i`` is ``CLASS_LIST[i]``: well-separated hues for the objects, grey for background."""
    descriptions = []
    for i, name in enumerate(CLASS_LIST):
        if name == "background":
            color = _BACKGROUND_COLOR
        else:  # golden-ratio hue steps keep neighbours in the list apart; two brightness levels double the range
            r, g, b = colorsys.hsv_to_rgb((i * 0.618034) % 1.0, 0.75, 0.95 if i % 2 else 0.75)
            color = (round(r * 255), round(g * 255), round(b * 255))
        descriptions.append(rr.AnnotationInfo(id=i, label=name, color=color))
    return rr.AnnotationContext(descriptions)


def _statuses(per_object: pd.DataFrame | None, n_pred: int, n_gt: int) -> tuple[list[str | None], list[str | None]]:
    """OMQ status of every predicted and GT row (None where the table has none)."""
    pred: list[str | None] = [None] * n_pred
    gt: list[str | None] = [None] * n_gt
    if per_object is None or per_object.empty:
        return pred, gt
    for row in per_object.itertuples(index=False):
        if row.kind == "gt":
            gt[int(row.gt_index)] = row.status
            if row.status == "TP":
                pred[int(row.proposal)] = "TP"
        else:
            pred[int(row.proposal)] = row.status
    return pred, gt


def _predicted_classes(predicted: ObjectMap, vocab: ClassVocabulary) -> tuple[list[str], list[int], np.ndarray]:
    """Name, class id and probability of each proposal's most likely non-background class."""
    ids = [vocab.lookup(c) for c in predicted.class_list]
    candidates = np.array([i != vocab.background for i in ids])
    if not len(predicted) or not candidates.any():
        return ["background"] * len(predicted), [vocab.background] * len(predicted), np.zeros(len(predicted))
    probs = np.where(candidates, predicted.label_probs, -np.inf)
    best = probs.argmax(axis=1)
    names = [predicted.class_list[j] if ids[j] is None else CLASS_LIST[ids[j]] for j in best]
    class_ids = [vocab.background if ids[j] is None else ids[j] for j in best]
    return names, class_ids, predicted.label_probs[np.arange(len(best)), best]


def _label(name: str, confidence: float | None, status: str | None) -> str:
    """``"chair 0.83 TP"``: the parts that are known, space-separated."""
    parts = [name] + ([f"{confidence:.2f}"] if confidence is not None else []) + ([status] if status else [])
    return " ".join(parts)


def _scaled_size(k: Intrinsics, scale: float) -> tuple[int, int]:
    """Logged image size: the frame's size times ``scale``, at least one pixel."""
    return max(1, round(k.width * scale)), max(1, round(k.height * scale))


def _pinhole(k: Intrinsics, width: int, height: int) -> rr.Pinhole:
    """The pinhole of an image resized to ``width`` x ``height``.

    semmap puts pixel centres at integers (``u - cx``), Rerun at ``i + 0.5``; so the principal point moves
    by half a pixel before scaling.
    """
    sx, sy = width / k.width, height / k.height
    return rr.Pinhole(focal_length=[k.fx * sx, k.fy * sy], principal_point=[(k.cx + 0.5) * sx, (k.cy + 0.5) * sy],
                      resolution=[width, height], camera_xyz=rr.ViewCoordinates.RDF)


def _rgb_image(rgb: np.ndarray, width: int, height: int, jpeg_quality: int) -> rr.EncodedImage | rr.Image:
    """RGB resized by area averaging, then JPEG-encoded unless ``jpeg_quality`` is 0."""
    image = PILImage.fromarray(rgb)
    if image.size != (width, height):
        image = image.resize((width, height), PILImage.Resampling.BOX)
    if not jpeg_quality:
        return rr.Image(np.asarray(image))
    buffer = io.BytesIO()
    image.save(buffer, format="JPEG", quality=jpeg_quality)
    return rr.EncodedImage(contents=buffer.getvalue(), media_type="image/jpeg")


def _nearest_resize(depth: np.ndarray, width: int, height: int) -> np.ndarray:
    """Depth resized by nearest neighbour, so invalid (0) pixels never blend into valid ones."""
    h, w = depth.shape
    rows = np.minimum(((np.arange(height) + 0.5) * h / height).astype(int), h - 1)
    cols = np.minimum(((np.arange(width) + 0.5) * w / width).astype(int), w - 1)
    return depth[np.ix_(rows, cols)]
