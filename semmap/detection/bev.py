"""``bev``: a learned bird's-eye-view detector, height slices and colour into a small 2D CNN (CenterPoint-style).

Map-only, like ``geometric``: ``detect(world)`` reads ``WorldMap.budgeted_points()`` (averaged 2 cm voxels, at
most ``mapping.point_budget`` of them, world frame, z up) and runs five steps:

1. **Grid** (``make_grid``): the floor height is the ``FLOOR_PERCENTILE``-th percentile of the points' z (the
   floor is the lowest large surface); the xy extent is the 0.1..99.9th percentile of the points, widened by
   ``MARGIN`` and rounded up to a multiple of ``2 ** LEVELS`` cells of ``CELL`` metres (``MAX_CELLS`` at most
   per side, around the median; a larger map is cropped).
2. **Rasterise** (``rasterise``): per cell, ``CHANNELS``: the log point count in each height slice above the
   floor (``HEIGHT_EDGES``: a floor band, then 10 cm slices up to 2.4 m), the lowest and highest point above
   the floor band, the mean colour of those points and of the topmost ones (within ``TOP_DEPTH`` of the
   highest), and occupancy. Counts are logged so that the map's density (point budget, voxel size) matters
   little; training thins the points at random for the same reason.
3. **Network** (``BevNet``): a U-Net-lite (conv-BN-ReLU blocks at 1, 1/2, 1/4, 1/8 and 1/16 of the grid,
   additive skips back up to 1/2) with two heads at 1/2 resolution (``OUT_STRIDE`` cells, 10 cm): a heatmap per
   object class (sigmoid; trained towards a Gaussian around each object's centre, CenterNet's focal loss) and
   a box regression (``REGRESSION``: the centre's offset inside its output cell, the box's bottom and top
   above the floor, log extents in x and y). Boxes are axis-aligned, as the ground truths of the twins and the
   random rooms are (OMQ ignores yaw).
4. **Flips** (``BevModel.flips``, stored with the weights; off in the bundled ones): the network also sees the
   grid mirrored in x, in y and in both, and its four outputs, mirrored back, are averaged (test-time
   augmentation). It raised OMQ on the validation rooms but barely on the twins, and it took bev past the
   2 s budget on the largest drifted maps (reports/training.md, "Other choices"), so the bundled weights run
   one pass. The calibration is fitted on what ``predict`` gives, so it is refitted whenever this changes
   (``train_detector.py --recalibrate [--no-flips]``).
5. **Decoding** (``decode``): peaks of the class-agnostic heatmap (the maximum over classes) that are the
   maximum of their 3x3 neighbourhood and score at least the stored threshold, at most ``TOP_K``, then
   class-agnostic 3D non-maximum suppression at IoU ``NMS_IOU``. An object's class scores come from all 30
   heatmaps at its peak: raw scores ``s * h_k / sum(h)`` (``s`` the peak score, so they sum to ``s``; the rest
   is background), or, with ``labels=calibrated`` (the default), the calibration fitted on validation rooms
   and stored with the weights: ``p(object) = sigmoid(a logit(s) + b)`` times ``softmax(logit(h) / T)``.
   Either goes to ``finalise``, which applies ``temperature``, the class restriction and the label mode.

The weights (the bundled model ``bev``, ``semmap/data/models/bev/``: a ``torch.save`` of the state dict in
float16 with the grid constants, architecture, calibration and threshold, loaded with ``weights_only=True``;
its ``card.json`` says how it was made) come from ``experiments/train_detector.py`` on random rooms only
(reports/training.md).
Inference is pure PyTorch on the CPU.
"""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from semmap.boxes import box_overlaps
from semmap.detection.base import OBJECT_CLASSES, DetectorSettings, PointMapDetector, finalise
from semmap.detection.models import loaded_net, save_weights
from semmap.types import ObjectMap

log = logging.getLogger(__name__)

# --- grid -------------------------------------------------------------------------------------------------
#: Cell side of the input grid, metres; the heads work at ``OUT_STRIDE`` cells.
CELL = 0.05
OUT_STRIDE = 2
#: Downsampling levels of the network: the grid's sides are multiples of ``2 ** LEVELS`` cells.
LEVELS = 4
#: The floor is this percentile of the points' z.
FLOOR_PERCENTILE = 1.0
#: The grid spans the 0.1..99.9th percentile of the points' xy, widened by this, metres.
MARGIN = 0.3
#: Most cells per grid side (40 m); a larger map is cropped around its median.
MAX_CELLS = 800
#: Height slices above the floor, metres: a floor band (-0.10..0.03), 0.03..0.10, then 10 cm slices to 2.4 m.
SLICE = 0.10
HEIGHT_EDGES: tuple[float, ...] = (-0.10, 0.03, *np.round(np.arange(0.10, 2.401, SLICE), 2).tolist())
#: Points within this of a cell's highest point are its top (their colour is a channel), metres.
TOP_DEPTH = 0.05
#: Counts are ``log1p(count) / log1p(COUNT_NORM)``.
COUNT_NORM = 16.0
N_SLICES = len(HEIGHT_EDGES) - 1
CHANNELS: tuple[str, ...] = (*(f"count_{lo:.2f}_{hi:.2f}" for lo, hi in zip(HEIGHT_EDGES[:-1], HEIGHT_EDGES[1:])),
                             "z_min", "z_max", "r_mean", "g_mean", "b_mean", "r_top", "g_top", "b_top", "occupied")
# --- boxes ------------------------------------------------------------------------------------------------
#: Regression channels at each output cell: centre offset in the cell (cells), bottom and top above the floor
#: (units of ``Z_UNIT``), log extent in x and y (metres).
REGRESSION: tuple[str, ...] = ("dx", "dy", "z_lo", "z_hi", "log_ex", "log_ey")
Z_UNIT = 0.1
#: A class-agnostic peak is kept when it is the maximum of its 3x3 neighbourhood; at most ``TOP_K`` peaks.
TOP_K = 100
#: A detection overlapping a higher-scoring one by more than this 3D IoU is dropped.
NMS_IOU = 0.4
#: Smallest and largest box side reported, metres.
MIN_SIDE, MAX_SIDE = 0.02, 6.0
#: Gaussian heatmap targets: sigma (output cells) is this share of the box's shorter xy side, at least
#: ``MIN_SIGMA``.
SIGMA_SHARE = 0.15
MIN_SIGMA = 0.6
#: Maps with fewer points than this give no objects.
MIN_MAP_POINTS = 100

def bundled_weights_path() -> Path:
    """Where the bundled weights live (``semmap/data/models/bev/``)."""
    return BevDetector.bundled_weights_path()


@dataclass(frozen=True)
class Grid:
    """The BEV grid of a map: cell (0, 0)'s corner ``origin`` (x, y), the floor height and (nx, ny) cells."""

    origin: np.ndarray
    floor_z: float
    shape: tuple[int, int]

    @property
    def out_shape(self) -> tuple[int, int]:
        return self.shape[0] // OUT_STRIDE, self.shape[1] // OUT_STRIDE

    @property
    def out_cell(self) -> float:
        return CELL * OUT_STRIDE


def floor_height(points: np.ndarray) -> float:
    """The floor's z: the ``FLOOR_PERCENTILE``-th percentile of the points' z."""
    return float(np.percentile(points[:, 2], FLOOR_PERCENTILE))


def make_grid(points: np.ndarray) -> Grid:
    """The grid over the bulk of the points' xy extent, at the points' floor (module docstring, step 1)."""
    lo, hi = np.percentile(points[:, :2], [0.1, 99.9], axis=0)
    lo, hi = lo - MARGIN, hi + MARGIN
    block = 2 ** LEVELS
    n = np.ceil((hi - lo) / CELL / block).astype(int) * block
    if np.any(n > MAX_CELLS):
        median = np.median(points[:, :2], axis=0)
        log.warning("bev: map spans %.1f x %.1f m; cropped to %.1f m around its median", *(hi - lo),
                    MAX_CELLS * CELL)
        lo = np.where(n > MAX_CELLS, median - MAX_CELLS * CELL / 2, lo)
        n = np.minimum(n, MAX_CELLS)
    return Grid(np.asarray(lo, float), floor_height(points), (int(n[0]), int(n[1])))


def rasterise(points: np.ndarray, colors: np.ndarray, grid: Grid) -> np.ndarray:
    """The (len(CHANNELS), nx, ny) float32 input of the network (module docstring, step 2)."""
    nx, ny = grid.shape
    n_cells = nx * ny
    points = np.asarray(points, float)
    ij = np.floor((points[:, :2] - grid.origin) / CELL).astype(np.int64)
    h = points[:, 2] - grid.floor_z
    inside = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny) \
        & (h >= HEIGHT_EDGES[0]) & (h < HEIGHT_EDGES[-1])
    ij, h, colors = ij[inside], h[inside], np.asarray(colors, float)[inside]
    cell = ij[:, 0] * ny + ij[:, 1]
    band = np.where(h < HEIGHT_EDGES[1], 0, np.where(h < HEIGHT_EDGES[2], 1,
                                                     2 + ((h - HEIGHT_EDGES[2]) / SLICE).astype(np.int64)))
    band = np.minimum(band, N_SLICES - 1)
    out = np.zeros((len(CHANNELS), n_cells), np.float32)
    counts = np.bincount(cell * N_SLICES + band, minlength=n_cells * N_SLICES).reshape(n_cells, N_SLICES)
    out[:N_SLICES] = (np.log1p(counts) / np.log1p(COUNT_NORM)).T
    above = h >= HEIGHT_EDGES[1]
    c_up, h_up, col_up = cell[above], h[above], colors[above]
    n_up = np.bincount(c_up, minlength=n_cells)
    has = n_up > 0
    z_min = np.full(n_cells, np.inf)
    z_max = np.full(n_cells, -np.inf)
    np.minimum.at(z_min, c_up, h_up)
    np.maximum.at(z_max, c_up, h_up)
    top = h_up >= z_max[c_up] - TOP_DEPTH
    n_top = np.bincount(c_up[top], minlength=n_cells)
    k = N_SLICES
    out[k] = np.where(has, z_min, 0.0) / HEIGHT_EDGES[-1]
    out[k + 1] = np.where(has, z_max, 0.0) / HEIGHT_EDGES[-1]
    for c in range(3):
        out[k + 2 + c] = np.bincount(c_up, col_up[:, c], n_cells) / np.maximum(n_up, 1)
        out[k + 5 + c] = np.bincount(c_up[top], col_up[top, c], n_cells) / np.maximum(n_top, 1)
    out[k + 8] = np.bincount(cell, minlength=n_cells) > 0
    return out.reshape(len(CHANNELS), nx, ny)


# --- targets and decoding ---------------------------------------------------------------------------------
def encode_targets(grid: Grid, centroids: np.ndarray, extents: np.ndarray,
                   class_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Training targets of boxes on ``grid``'s output cells: heatmaps (30, X, Y), regression (6, X, Y) and its
    mask (X, Y).

    Each box draws a Gaussian (sigma from its shorter side) on its class's heatmap, exactly 1 at the cell of
    its centre; its regression is written there and, where no centre lies, in the 8 cells around it (with the
    offset measured from that cell), so a peak one cell off still decodes the right box. Smaller boxes are
    written last: they win a cell two centres share.
    """
    nx, ny = grid.out_shape
    heat = np.zeros((len(OBJECT_CLASSES), nx, ny), np.float32)
    reg = np.zeros((len(REGRESSION), nx, ny), np.float32)
    mask = np.zeros((nx, ny), np.float32)
    gx, gy = np.arange(nx)[:, None], np.arange(ny)[None, :]
    order = np.argsort(-np.prod(np.asarray(extents)[:, :2], axis=1), kind="stable")
    centres = []
    for i in order:
        u = (np.asarray(centroids[i][:2]) - grid.origin) / grid.out_cell
        cx, cy = np.floor(u).astype(int)
        if not (0 <= cx < nx and 0 <= cy < ny):
            continue
        e = np.maximum(np.asarray(extents[i], float), MIN_SIDE)
        sigma = max(MIN_SIGMA, SIGMA_SHARE * min(e[0], e[1]) / grid.out_cell)
        r = int(np.ceil(3 * sigma))
        xs, ys = slice(max(cx - r, 0), min(cx + r + 1, nx)), slice(max(cy - r, 0), min(cy + r + 1, ny))
        g = np.exp(-((gx[xs] - (u[0] - 0.5)) ** 2 + (gy[:, ys] - (u[1] - 0.5)) ** 2) / (2 * sigma ** 2))
        k = int(class_ids[i])
        heat[k, xs, ys] = np.maximum(heat[k, xs, ys], g)
        heat[k, cx, cy] = 1.0
        z_lo = (centroids[i][2] - e[2] / 2 - grid.floor_z) / Z_UNIT
        z_hi = (centroids[i][2] + e[2] / 2 - grid.floor_z) / Z_UNIT
        centres.append((cx, cy, u, z_lo, z_hi, np.log(e[0]), np.log(e[1])))
    for neighbours in (True, False):
        for cx, cy, u, *rest in centres:
            cells = [(cx + a, cy + b) for a in (-1, 0, 1) for b in (-1, 0, 1) if a or b] if neighbours else [(cx, cy)]
            for x, y in cells:
                if 0 <= x < nx and 0 <= y < ny and (not neighbours or mask[x, y] == 0):
                    reg[:, x, y] = (u[0] - x, u[1] - y, *rest)
                    mask[x, y] = 0.5 if neighbours else 1.0
    return heat, reg, mask


@dataclass(frozen=True)
class Detections:
    """Decoded boxes with their peak score ``s`` and the heatmap logits of every class at their peak."""

    centroids: np.ndarray
    extents: np.ndarray
    score: np.ndarray
    class_logits: np.ndarray

    def __len__(self) -> int:
        return len(self.score)


def nms_3d(centroids: np.ndarray, extents: np.ndarray, score: np.ndarray, iou: float = NMS_IOU) -> np.ndarray:
    """Indices (by falling score) of the boxes kept by greedy 3D non-maximum suppression at ``iou``."""
    order = np.argsort(-score, kind="stable")
    if len(order) < 2:
        return order
    _, overlap = box_overlaps(centroids[order], extents[order], centroids[order], extents[order])
    keep: list[int] = []
    for a in range(len(order)):
        if not keep or overlap[a, keep].max() <= iou:
            keep.append(a)
    return order[np.array(keep, int)]


def decode(heat_logits: np.ndarray, reg: np.ndarray, grid: Grid, threshold: float, top_k: int = TOP_K,
           nms_iou: float = NMS_IOU) -> Detections:
    """Boxes from the network's outputs for one map (module docstring, step 5)."""
    heat = torch.sigmoid(torch.as_tensor(heat_logits, dtype=torch.float32))
    agnostic = heat.max(0).values
    peaks = agnostic == nn.functional.max_pool2d(agnostic[None, None], 3, 1, 1)[0, 0]
    score = torch.where(peaks & (agnostic >= threshold), agnostic, torch.zeros(()))
    flat = score.flatten()
    k = int(min(top_k, int((flat > 0).sum())))
    top = torch.topk(flat, k).indices.numpy() if k else np.zeros(0, int)
    x, y = np.divmod(top, grid.out_shape[1])
    r = np.asarray(reg, float)[:, x, y]
    xy = grid.origin + (np.stack([x + r[0], y + r[1]], 1)) * grid.out_cell
    z_lo, z_hi = np.minimum(r[2], r[3]), np.maximum(r[2], r[3])
    z_hi = np.maximum(z_hi, z_lo + MIN_SIDE / Z_UNIT)
    centroids = np.column_stack([xy, grid.floor_z + (z_lo + z_hi) / 2 * Z_UNIT])
    extents = np.clip(np.column_stack([np.exp(r[4]), np.exp(r[5]), (z_hi - z_lo) * Z_UNIT]), MIN_SIDE, MAX_SIDE)
    logits = np.asarray(heat_logits, float)[:, x, y].T.reshape(-1, len(OBJECT_CLASSES))
    s = flat.numpy()[top].astype(float)
    keep = nms_3d(centroids, extents, s, nms_iou)
    return Detections(centroids[keep], extents[keep], s[keep], logits[keep])


def raw_scores(det: Detections) -> np.ndarray:
    """(N, 30) class scores summing to the peak score: ``s * h_k / sum(h)``."""
    h = 1.0 / (1.0 + np.exp(-det.class_logits))
    return det.score[:, None] * h / np.maximum(h.sum(1, keepdims=True), 1e-12)


@dataclass(frozen=True)
class BevCalibration:
    """``p(object) = sigmoid(a logit(s) + b)``, class shares ``softmax(logit(h) / temperature)``."""

    a: float = 1.0
    b: float = 0.0
    temperature: float = 1.0

    def apply(self, det: Detections) -> np.ndarray:
        """(N, 30) calibrated probabilities; each row sums to p(object), the rest is background."""
        s = np.clip(det.score, 1e-6, 1 - 1e-6)
        p_object = 1.0 / (1.0 + np.exp(-(self.a * np.log(s / (1 - s)) + self.b)))
        z = det.class_logits / self.temperature
        z = np.exp(z - z.max(1, keepdims=True)) if len(z) else z
        return z / np.maximum(z.sum(1, keepdims=True), 1e-12) * p_object[:, None]


# --- network ----------------------------------------------------------------------------------------------
#: Channel widths at 1, 1/2, 1/4, 1/8 and 1/16 of the grid.
WIDTHS = (32, 48, 64, 96, 128)


def _block(c_in: int, c_out: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(c_in, c_out, 3, stride, 1, bias=False), nn.BatchNorm2d(c_out), nn.ReLU(inplace=True))


class BevNet(nn.Module):
    """U-Net-lite: (B, len(CHANNELS), X, Y) -> heatmap logits (B, 30, X/2, Y/2), regression (B, 6, X/2, Y/2)."""

    def __init__(self, widths: tuple[int, ...] = WIDTHS):
        super().__init__()
        w = tuple(int(v) for v in widths)
        self.widths = w
        self.stem = _block(len(CHANNELS), w[0])
        self.down = nn.ModuleList([nn.Sequential(_block(w[0], w[1], 2), _block(w[1], w[1])),
                                   nn.Sequential(_block(w[1], w[2], 2), _block(w[2], w[2]), _block(w[2], w[2])),
                                   nn.Sequential(_block(w[2], w[3], 2), _block(w[3], w[3]), _block(w[3], w[3])),
                                   nn.Sequential(_block(w[3], w[4], 2), _block(w[4], w[4]))])
        # Skips back up to 1/2: the deeper map reduced to the shallower width (1x1), upsampled, added, mixed.
        self.lateral = nn.ModuleList([nn.Conv2d(w[i + 1], w[i], 1, bias=False) for i in (3, 2, 1)])
        self.mix = nn.ModuleList([_block(w[i], w[i]) for i in (3, 2, 1)])
        self.heat = nn.Sequential(_block(w[1], w[1]), nn.Conv2d(w[1], len(OBJECT_CLASSES), 1))
        self.reg = nn.Sequential(_block(w[1], w[1]), nn.Conv2d(w[1], len(REGRESSION), 1))
        nn.init.constant_(self.heat[-1].bias, -2.19)  # prior 0.1, as CenterNet

    def forward(self, x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        feats = [self.stem(x)]
        for down in self.down:
            feats.append(down(feats[-1]))
        y = feats[-1]
        for lateral, mix, skip in zip(self.lateral, self.mix, (feats[3], feats[2], feats[1])):
            y = mix(skip + nn.functional.interpolate(lateral(y), size=skip.shape[-2:], mode="nearest"))
        return self.heat(y), self.reg(y)


#: Grid axes mirrored by each of the four flips (dims of a (B, C, X, Y) tensor).
FLIPS: tuple[tuple[int, ...], ...] = ((), (2,), (3,), (2, 3))


def unflip(heat: torch.Tensor, reg: torch.Tensor, dims: tuple[int, ...]) -> tuple[torch.Tensor, torch.Tensor]:
    """The outputs of a grid mirrored along ``dims`` mapped back onto the unmirrored grid.

    Mirroring output cell ``x`` to ``n - 1 - x`` turns a centre offset ``dx`` inside the cell into ``1 - dx``;
    heights and extents do not change.
    """
    if not dims:
        return heat, reg
    heat, reg = torch.flip(heat, dims), torch.flip(reg, dims).clone()
    for dim in dims:
        channel = REGRESSION.index("dx" if dim == 2 else "dy")
        reg[:, channel] = 1.0 - reg[:, channel]
    return heat, reg


@dataclass
class BevModel:
    """The network with what was stored beside it: calibration, peak threshold and whether ``predict``
    averages over the grid's flips (the calibration was fitted on that)."""

    net: BevNet
    calibration: BevCalibration
    threshold: float
    provenance: dict
    flips: bool = False

    def state(self) -> dict:
        """What ``save`` writes: float16 weights, the constants they were trained with, calibration, threshold."""
        weights = {k: (v.half() if v.is_floating_point() else v) for k, v in self.net.state_dict().items()}
        return {"weights": weights, "widths": list(self.net.widths), "channels": list(CHANNELS),
                "classes": list(OBJECT_CLASSES), "regression": list(REGRESSION), "cell": CELL,
                "out_stride": OUT_STRIDE, "calibration": vars(self.calibration).copy(),
                "threshold": float(self.threshold), "flips": bool(self.flips), "provenance": dict(self.provenance)}

    def save(self, path: str | Path) -> None:
        save_weights(self.state(), path)

    @classmethod
    def from_state(cls, state: dict) -> "BevModel":
        expected = {"channels": list(CHANNELS), "classes": list(OBJECT_CLASSES), "regression": list(REGRESSION),
                    "cell": CELL, "out_stride": OUT_STRIDE}
        net = loaded_net(BevNet(tuple(state["widths"])), state, expected, "bev", "experiments/train_detector.py")
        return cls(net, BevCalibration(**state["calibration"]), float(state["threshold"]),
                   dict(state.get("provenance", {})), bool(state.get("flips", False)))

    @classmethod
    def load(cls, path: str | Path = "") -> "BevModel":
        """The model at ``path``; empty: the bundled weights."""
        return cls.from_state(torch.load(Path(path) if path else bundled_weights_path(), map_location="cpu",
                                         weights_only=True))

    def predict(self, points: np.ndarray, colors: np.ndarray) -> tuple[Detections, Grid]:
        """Decoded detections (peak score at least ``threshold``) of a map's points and colours."""
        grid = make_grid(points)
        x = torch.from_numpy(rasterise(points, colors, grid))[None]
        with torch.inference_mode():
            outputs = [unflip(*self.net(torch.flip(x, dims) if dims else x), dims)
                       for dims in (FLIPS if self.flips else FLIPS[:1])]
        heat, reg = (torch.stack(parts).mean(0) for parts in zip(*outputs))
        return decode(heat[0].numpy(), reg[0].numpy(), grid, self.threshold), grid


def detect_objects(model: BevModel, config: DetectorSettings, points: np.ndarray, colors: np.ndarray,
                   prior: dict | None = None) -> ObjectMap:
    """The object map of a map's points and colours: ``predict``, class scores by label mode, ``finalise``
    (``prior``: the class prior the weights were fitted under, from their card)."""
    if len(points) < MIN_MAP_POINTS:
        return finalise(config, np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, len(OBJECT_CLASSES))), prior=prior)
    det, _ = model.predict(points, colors)
    scores = model.calibration.apply(det) if config.labels == "calibrated" else raw_scores(det)
    return finalise(config, det.centroids, det.extents, scores, prior=prior)


class BevDetector(PointMapDetector):
    """Height slices and colour on a BEV grid, a U-Net-lite, CenterPoint-style heatmaps and box regression."""

    bundled_model = "bev"
    ensemble_member = True

    def __init__(self, config: DetectorSettings):
        super().__init__(config)
        self.model = BevModel.load(config.weights)

    def detect_points(self, points: np.ndarray, colors: np.ndarray) -> ObjectMap:
        return detect_objects(self.model, self.config, points, colors, self.fitted_prior)
