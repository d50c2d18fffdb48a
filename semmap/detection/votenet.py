"""``votenet``: VoteNet (Qi et al., 2019) as the student report used it, in pure PyTorch on the CPU.

Map-only, like ``geometric`` and ``bev``: ``detect(world)`` reads ``WorldMap.budgeted_points()`` (averaged
2 cm voxels, at most ``mapping.point_budget`` of them, world frame, z up) and runs four steps:

1. **Input** (``object_points``, ``prepare``): the room's structure goes first, as ``geometric`` removes it
   (``geometric.find_structure``: RANSAC planes judged floor, ceiling or wall; it also gives the floor
   height). On a random room that leaves a small share of the map's points, a far larger part of which lie
   on objects than of all the points; drawn from the whole map, a cup got a handful of the network's points
   and no seed. Points less than ``MIN_HEIGHT`` or more than ``MAX_HEIGHT`` above the floor are left out as
   well (for maps whose structure was not found), and ``N_POINTS`` of the rest are drawn at random (with
   replacement when there are fewer). Coordinates are relative to the map: xy minus the points' median, z
   minus the floor. Each point carries its colour (minus 0.5) and its height above the floor as features.
2. **Backbone** (``VoteNet.backbone``): four PointNet++ set-abstraction layers (``SA_LAYERS``: farthest point
   sampling of the centres, ball query of up to ``k`` neighbours within the radius, a shared MLP on each
   neighbour's offset (divided by the radius) and features, max-pooled), then two feature-propagation layers
   (inverse-distance interpolation from the three nearest coarser points, concatenated with the finer layer's
   features, a shared MLP) back to the second layer's ``SEEDS`` points: the seeds.
3. **Voting and proposals**: each seed votes for its object's centre (an xyz offset and a feature residual,
   ``VoteNet.vote``); ``N_PROPOSALS`` votes are picked by farthest point sampling (VoteNet's ``vote_fps``;
   training picks them at random, VoteNet's ``random``, which puts several proposals on each object and gave
   the heads several times more positives per room) and a set abstraction over the votes within
   ``PROPOSAL_RADIUS`` aggregates each cluster; the heads give per proposal an objectness
   logit, a centre residual from the cluster's vote centre, the log extent per axis (axis-aligned, no heading:
   the twins' and random rooms' ground truths are axis-aligned and OMQ ignores yaw; relative to
   ``LOG_EXTENT_PRIOR``) and 30 class logits.
4. **Decoding** (``decode``): proposals with objectness at least the stored threshold, class-agnostic 3D
   non-maximum suppression (``bev.nms_3d``) at IoU ``NMS_IOU``, shifted back to the world frame. Class scores:
   raw ``s * softmax(logits)`` (``s`` the objectness, the rest background) or, with ``labels=calibrated`` (the
   default), the calibration stored with the weights (``bev.BevCalibration``: ``p(object) = sigmoid(a logit(s)
   + b)`` times ``softmax(logits / T)``; chosen on validation rooms, the identity when the raw scores scored
   better there than the fitted one). Either goes to ``finalise``.

Sampling and neighbour search (``farthest_point_sample``, ``ball_query``) compute indices only, so they run
on numpy arrays outside autograd: a farthest-point step costs less in numpy than as torch operations on
the CPU, and the ball query looks only at the points in the xy tile around each group of centres instead
of all of them. Everything with weights is torch. VoteNet's CUDA kernels are
not needed.

The weights (the bundled model ``votenet``, ``semmap/data/models/votenet/``: a ``torch.save`` of the float16
state dict with the constants it was trained with, the calibration and the threshold, loaded with
``weights_only=True``; its ``card.json`` says how it was made) come from ``experiments/train_votenet.py`` on
random rooms only (reports/training.md).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch
from torch import nn

from semmap.detection.base import OBJECT_CLASSES, DetectorSettings, PointMapDetector, finalise
from semmap.detection.models import loaded_net, save_weights
from semmap.detection.bev import BevCalibration, Detections, nms_3d
from semmap.detection.geometric import find_structure
from semmap.types import ObjectMap


# --- input ------------------------------------------------------------------------------------------------
#: Points drawn from the map per detection.
N_POINTS = 20_000
#: Heights above the floor a point must lie between to be drawn, metres.
MIN_HEIGHT, MAX_HEIGHT = 0.02, 2.2
#: Per-point features: colour minus 0.5 and height above the floor.
N_FEATURES = 4
#: Maps with fewer points than this in the height range give no objects.
MIN_MAP_POINTS = 100

# --- network ----------------------------------------------------------------------------------------------
#: Set-abstraction layers: (centres, radius in metres, neighbours, MLP widths). The radii are smaller than
#: VoteNet's ScanNet ones (0.2..1.2 m): a third of the RVSU classes are table-top objects of about 10 cm.
SA_LAYERS: tuple[tuple[int, float, int, tuple[int, ...]], ...] = (
    (2048, 0.15, 32, (64, 64, 128)),
    (1024, 0.3, 32, (128, 128, 256)),
    (512, 0.6, 16, (128, 128, 256)),
    (256, 1.0, 16, (128, 128, 256)),
)
#: Seeds: the second layer's points after feature propagation; their feature width.
SEEDS = SA_LAYERS[1][0]
SEED_WIDTH = 256
#: Vote clusters (proposals), the radius and neighbour count of their set abstraction.
N_PROPOSALS = 256
PROPOSAL_RADIUS = 0.3
PROPOSAL_SAMPLES = 16
PROPOSAL_WIDTH = 128
#: Head outputs per proposal: objectness, centre residual (3), log extent (3), class logits (30).
HEAD_OUTPUTS = 1 + 3 + 3 + len(OBJECT_CLASSES)
#: Log extents are predicted relative to this (a 30 cm box).
LOG_EXTENT_PRIOR = float(np.log(0.3))
#: xy tiles of the ball query are this many radii wide, at least ``MIN_TILE`` metres.
TILE_RADII = 4.0
MIN_TILE = 0.6

# --- decoding ---------------------------------------------------------------------------------------------
#: A proposal overlapping a higher-scoring one by more than this 3D IoU is dropped (VoteNet's 0.25).
NMS_IOU = 0.25
#: Smallest and largest box side reported, metres.
MIN_SIDE, MAX_SIDE = 0.01, 6.0

def bundled_weights_path() -> Path:
    """Where the bundled weights live (``semmap/data/models/votenet/``)."""
    return VoteNetDetector.bundled_weights_path()


# --- sampling and grouping (indices only, numpy) -----------------------------------------------------------
def farthest_point_sample(xyz: np.ndarray, k: int) -> np.ndarray:
    """Indices of ``k`` points picked by farthest point sampling, starting from point 0.

    Each pick is the point farthest from all picked so far; with fewer than ``k`` distinct points, picks
    repeat once every distinct point is taken.
    """
    xs = np.ascontiguousarray(np.asarray(xyz, np.float32).T)
    n = xs.shape[1]
    dist = np.full(n, np.inf, np.float32)
    buf, tmp = np.empty(n, np.float32), np.empty(n, np.float32)
    picked = np.empty(k, np.int64)
    far = 0
    for i in range(k):
        picked[i] = far
        np.subtract(xs[0], xs[0, far], out=buf)
        np.multiply(buf, buf, out=buf)
        for axis in (1, 2):
            np.subtract(xs[axis], xs[axis, far], out=tmp)
            np.multiply(tmp, tmp, out=tmp)
            buf += tmp
        np.minimum(dist, buf, out=dist)
        far = int(dist.argmax())
    return picked


def ball_query(centres: np.ndarray, points: np.ndarray, radius: float, k: int) -> np.ndarray:
    """(M, k) indices into ``points`` of up to ``k`` nearest points within ``radius`` of each centre.

    A centre with fewer than ``k`` points in its ball repeats its nearest one (VoteNet pads with its first).
    The centres must lie on the points (every caller picks them from the points), so each ball holds at least
    its centre. The search runs per xy tile of ``TILE_RADII`` radii: only the points within the tile widened by
    the radius (found in the points sorted by x, then filtered by y) are compared with the tile's centres.
    """
    centres, points = np.asarray(centres, np.float32), np.asarray(points, np.float32)
    tile = max(TILE_RADII * radius, MIN_TILE)
    cell = np.floor(centres[:, :2] / tile).astype(np.int64)
    keys, inverse = np.unique(cell, axis=0, return_inverse=True)
    inverse = inverse.reshape(-1)
    order = np.argsort(inverse, kind="stable")
    bounds = np.searchsorted(inverse[order], np.arange(len(keys) + 1))
    by_x = np.argsort(points[:, 0], kind="stable")
    xs, ys = points[by_x, 0], points[by_x, 1]
    sq = (points ** 2).sum(1)
    out = np.empty((len(centres), k), np.int64)
    r2 = np.float32(radius * radius)
    for t, key in enumerate(keys):
        members = order[bounds[t]:bounds[t + 1]]
        lo, hi = key * tile - radius, (key + 1) * tile + radius
        a, b = np.searchsorted(xs, [lo[0], hi[0]])
        cand = by_x[a:b][(ys[a:b] >= lo[1]) & (ys[a:b] <= hi[1])]
        c = centres[members]
        d = (c ** 2).sum(1)[:, None] + sq[cand][None] - 2.0 * (c @ points[cand].T)
        d[d > r2] = np.inf
        if len(cand) > k:
            sel = np.argpartition(d, k - 1, axis=1)[:, :k]
        else:
            sel = np.broadcast_to(np.arange(len(cand)), (len(members), len(cand)))
        ds = np.take_along_axis(d, sel, axis=1)
        nearest = np.take_along_axis(sel, ds.argmin(1)[:, None], axis=1)
        sel = np.where(np.isinf(ds), nearest, sel)
        if sel.shape[1] < k:
            sel = np.concatenate([sel, np.repeat(nearest, k - sel.shape[1], axis=1)], axis=1)
        out[members] = cand[sel]
    return out


def _gather(values: torch.Tensor, idx: torch.Tensor) -> torch.Tensor:
    """``values`` (B, C, N) at ``idx`` (B, *S) -> (B, C, *S)."""
    b, c, _ = values.shape
    flat = idx.reshape(b, 1, -1).expand(b, c, -1)
    return values.gather(2, flat).reshape(b, c, *idx.shape[1:])


def _batched(fn, *arrays: torch.Tensor, **kwargs) -> torch.Tensor:
    """``fn`` applied to each batch element's detached numpy arrays, stacked as a long tensor."""
    return torch.from_numpy(np.stack([fn(*(a[i].detach().numpy() for a in arrays), **kwargs)
                                      for i in range(arrays[0].shape[0])]))


# --- network ----------------------------------------------------------------------------------------------
def _shared_mlp(c_in: int, widths: tuple[int, ...], dims: int = 2) -> nn.Sequential:
    conv, norm = (nn.Conv2d, nn.BatchNorm2d) if dims == 2 else (nn.Conv1d, nn.BatchNorm1d)
    layers: list[nn.Module] = []
    for w in widths:
        layers += [conv(c_in, w, 1, bias=False), norm(w), nn.ReLU(inplace=True)]
        c_in = w
    return nn.Sequential(*layers)


class SetAbstraction(nn.Module):
    """PointNet++ set abstraction: FPS centres, ball-query groups, shared MLP on offsets and features, max-pool."""

    def __init__(self, n_centres: int, radius: float, n_samples: int, c_in: int, widths: tuple[int, ...]):
        super().__init__()
        self.n_centres, self.radius, self.n_samples = n_centres, radius, n_samples
        self.mlp = _shared_mlp(c_in + 3, widths)

    def forward(self, xyz: torch.Tensor, feats: torch.Tensor,
                centre_idx: torch.Tensor | None = None) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """(B, N, 3), (B, C, N) -> centres (B, M, 3), their features (B, C', M) and indices into the input (B, M).

        The centres are the input points at ``centre_idx`` (B, M) if given, else picked by farthest point sampling.
        """
        if centre_idx is None:
            centre_idx = _batched(farthest_point_sample, xyz, k=self.n_centres)
        centres = _gather(xyz.transpose(1, 2), centre_idx).transpose(1, 2)
        group_idx = _batched(ball_query, centres, xyz, radius=self.radius, k=self.n_samples)
        offsets = (_gather(xyz.transpose(1, 2), group_idx) - centres.transpose(1, 2)[..., None]) / self.radius
        grouped = torch.cat([offsets, _gather(feats, group_idx)], 1)
        return centres, self.mlp(grouped).max(-1).values, centre_idx


class FeaturePropagation(nn.Module):
    """PointNet++ feature propagation: coarse features interpolated onto finer points, joined with theirs."""

    def __init__(self, c_coarse: int, c_fine: int, widths: tuple[int, ...]):
        super().__init__()
        self.mlp = _shared_mlp(c_coarse + c_fine, widths, dims=1)

    def forward(self, fine_xyz: torch.Tensor, coarse_xyz: torch.Tensor, fine: torch.Tensor,
                coarse: torch.Tensor) -> torch.Tensor:
        """Inverse-distance weights of the three nearest coarse points -> (B, widths[-1], N_fine)."""
        d, idx = torch.topk(torch.cdist(fine_xyz, coarse_xyz), 3, dim=-1, largest=False)
        w = 1.0 / (d + 1e-8)
        w = w / w.sum(-1, keepdim=True)
        interpolated = (_gather(coarse, idx) * w[:, None]).sum(-1)
        return self.mlp(torch.cat([interpolated, fine], 1))


class VoteNet(nn.Module):
    """Points (B, N, 3) and features (B, N_FEATURES, N) -> seeds, votes and per-proposal head outputs."""

    def __init__(self):
        super().__init__()
        self.sa = nn.ModuleList()
        c = N_FEATURES
        for n_centres, radius, n_samples, widths in SA_LAYERS:
            self.sa.append(SetAbstraction(n_centres, radius, n_samples, c, widths))
            c = widths[-1]
        widths = [layer[3][-1] for layer in SA_LAYERS]
        self.fp = nn.ModuleList([FeaturePropagation(widths[3], widths[2], (SEED_WIDTH, SEED_WIDTH)),
                                 FeaturePropagation(SEED_WIDTH, widths[1], (SEED_WIDTH, SEED_WIDTH))])
        self.vote_net = nn.Sequential(_shared_mlp(SEED_WIDTH, (SEED_WIDTH, SEED_WIDTH), dims=1),
                                      nn.Conv1d(SEED_WIDTH, 3 + SEED_WIDTH, 1))
        self.proposal_sa = SetAbstraction(N_PROPOSALS, PROPOSAL_RADIUS, PROPOSAL_SAMPLES, SEED_WIDTH,
                                          (PROPOSAL_WIDTH,) * 3)
        self.heads = nn.Sequential(_shared_mlp(PROPOSAL_WIDTH, (PROPOSAL_WIDTH, PROPOSAL_WIDTH), dims=1),
                                   nn.Conv1d(PROPOSAL_WIDTH, HEAD_OUTPUTS, 1))

    def backbone(self, xyz: torch.Tensor, feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Seed points (B, SEEDS, 3) and features (B, SEED_WIDTH, SEEDS)."""
        levels = [(xyz, feats)]
        for sa in self.sa:
            centres, f, _ = sa(*levels[-1])
            levels.append((centres, f))
        (x2, f2), (x3, f3), (x4, f4) = levels[2:]
        f3 = self.fp[0](x3, x4, f3, f4)
        return x2, self.fp[1](x2, x3, f2, f3)

    def vote(self, seed_xyz: torch.Tensor, seed_feats: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """Vote points (seed + offset) and features (seed + residual, unit length per vote)."""
        out = self.vote_net(seed_feats)
        vote_xyz = seed_xyz + out[:, :3].transpose(1, 2)
        vote_feats = seed_feats + out[:, 3:]
        return vote_xyz, vote_feats / vote_feats.norm(dim=1, keepdim=True).clamp(min=1e-6)

    def forward(self, xyz: torch.Tensor, feats: torch.Tensor,
                random_proposals: bool = False) -> dict[str, torch.Tensor]:
        """``seed_xyz``, ``vote_xyz`` (B, SEEDS, 3); per proposal (B, N_PROPOSALS, ...): ``cluster_xyz`` (the
        vote it was sampled at), ``objectness`` logit, ``centre``, ``log_extent`` and ``class_logits`` (30).

        ``random_proposals``: the proposals' votes are drawn at random (torch's generator), not by FPS (training).
        """
        seed_xyz, seed_feats = self.backbone(xyz, feats)
        vote_xyz, vote_feats = self.vote(seed_xyz, seed_feats)
        picks = torch.stack([torch.randperm(vote_xyz.shape[1])[:N_PROPOSALS] for _ in range(len(vote_xyz))]) \
            if random_proposals else None
        cluster_xyz, cluster_feats, _ = self.proposal_sa(vote_xyz, vote_feats, picks)
        out = self.heads(cluster_feats).transpose(1, 2)
        return {"seed_xyz": seed_xyz, "vote_xyz": vote_xyz, "cluster_xyz": cluster_xyz,
                "objectness": out[..., 0], "centre": cluster_xyz + out[..., 1:4],
                "log_extent": out[..., 4:7] + LOG_EXTENT_PRIOR, "class_logits": out[..., 7:]}


# --- input and decoding -----------------------------------------------------------------------------------
def object_points(points: np.ndarray, colors: np.ndarray, seed: int = 0) -> tuple[np.ndarray, np.ndarray, float]:
    """A map's points and colours that are not floor, ceiling or wall (``geometric.find_structure``), and the
    floor height."""
    points = np.asarray(points, float)
    structure = find_structure(points, seed)
    return points[structure.keep], np.asarray(colors)[structure.keep], structure.floor_z


def prepare(points: np.ndarray, colors: np.ndarray, floor: float,
            rng: np.random.Generator) -> tuple[np.ndarray, np.ndarray, np.ndarray] | None:
    """The network's input from a map's object points (module docstring, step 1): xyz (N_POINTS, 3) and
    features (N_FEATURES, N_POINTS), float32, and the world position of their origin; None when too few
    points are left."""
    points = np.asarray(points, np.float32)
    h = points[:, 2] - floor
    usable = np.flatnonzero((h >= MIN_HEIGHT) & (h <= MAX_HEIGHT))
    if len(usable) < MIN_MAP_POINTS:
        return None
    pick = usable[rng.choice(len(usable), N_POINTS, replace=len(usable) < N_POINTS)]
    origin = np.r_[np.median(points[usable, :2], axis=0), floor].astype(np.float32)
    xyz = points[pick] - origin
    feats = np.vstack([np.asarray(colors, np.float32)[pick].T - 0.5, xyz[:, 2][None]])
    return xyz, np.ascontiguousarray(feats), origin


def decode(out: dict[str, torch.Tensor], origin: np.ndarray, threshold: float,
           nms_iou: float = NMS_IOU) -> Detections:
    """Boxes of one map (batch element 0) with objectness at least ``threshold``, after NMS, in world frame."""
    score = torch.sigmoid(out["objectness"][0]).detach().numpy().astype(float)
    keep = np.flatnonzero(score >= threshold)
    centroids = out["centre"][0].detach().numpy().astype(float)[keep] + origin
    extents = np.clip(np.exp(out["log_extent"][0].detach().numpy().astype(float)[keep]), MIN_SIDE, MAX_SIDE)
    logits = out["class_logits"][0].detach().numpy().astype(float)[keep]
    kept = nms_3d(centroids, extents, score[keep], nms_iou)
    return Detections(centroids[kept], extents[kept], score[keep][kept], logits[kept])


def raw_scores(det: Detections) -> np.ndarray:
    """(N, 30) class scores summing to the objectness: ``s * softmax(logits)`` (the identity calibration)."""
    return BevCalibration().apply(det)


@dataclass
class VoteNetModel:
    """The network with what was stored beside it: calibration and objectness threshold."""

    net: VoteNet
    calibration: BevCalibration
    threshold: float
    provenance: dict

    def state(self) -> dict:
        """What ``save`` writes: float16 weights, the constants they were trained with, calibration, threshold."""
        weights = {k: (v.half() if v.is_floating_point() else v) for k, v in self.net.state_dict().items()}
        return {"weights": weights, **_constants(), "calibration": vars(self.calibration).copy(),
                "threshold": float(self.threshold), "provenance": dict(self.provenance)}

    def save(self, path: str | Path) -> None:
        save_weights(self.state(), path)

    @classmethod
    def from_state(cls, state: dict) -> "VoteNetModel":
        net = loaded_net(VoteNet(), state, _constants(), "votenet", "experiments/train_votenet.py")
        return cls(net, BevCalibration(**state["calibration"]), float(state["threshold"]),
                   dict(state.get("provenance", {})))

    @classmethod
    def load(cls, path: str | Path = "") -> "VoteNetModel":
        """The model at ``path``; empty: the bundled weights."""
        return cls.from_state(torch.load(Path(path) if path else bundled_weights_path(), map_location="cpu",
                                         weights_only=True))

    def predict(self, points: np.ndarray, colors: np.ndarray, seed: int = 0) -> Detections:
        """Decoded detections (objectness at least ``threshold``) of a map's points and colours."""
        prepared = prepare(*object_points(points, colors, seed), np.random.default_rng(seed))
        if prepared is None:
            return Detections(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros(0), np.zeros((0, len(OBJECT_CLASSES))))
        xyz, feats, origin = prepared
        with torch.inference_mode():
            out = self.net(torch.from_numpy(xyz)[None], torch.from_numpy(feats)[None])
        return decode(out, origin, self.threshold)


def _constants() -> dict:
    """The module constants a set of weights depends on, stored with them and checked on loading."""
    return {"classes": list(OBJECT_CLASSES), "input": "object_points", "n_points": N_POINTS,
            "height_range": [MIN_HEIGHT, MAX_HEIGHT],
            "sa_layers": [[n, r, k, list(w)] for n, r, k, w in SA_LAYERS], "seed_width": SEED_WIDTH,
            "proposals": [N_PROPOSALS, PROPOSAL_RADIUS, PROPOSAL_SAMPLES, PROPOSAL_WIDTH]}


def detect_objects(model: VoteNetModel, config: DetectorSettings, points: np.ndarray, colors: np.ndarray,
                   prior: dict | None = None) -> ObjectMap:
    """The object map of a map's points and colours: ``predict``, class scores by label mode, ``finalise``
    (``prior``: the class prior the weights were fitted under, from their card)."""
    det = model.predict(points, colors, config.seed)
    scores = model.calibration.apply(det) if config.labels == "calibrated" else raw_scores(det)
    return finalise(config, det.centroids, det.extents, scores, prior=prior)


class VoteNetDetector(PointMapDetector):
    """PointNet++ backbone, Hough voting and vote-cluster proposals on points drawn from the map."""

    bundled_model = "votenet"
    ensemble_member = True

    def __init__(self, config: DetectorSettings):
        super().__init__(config)
        self.model = VoteNetModel.load(config.weights)

    def detect_points(self, points: np.ndarray, colors: np.ndarray) -> ObjectMap:
        return detect_objects(self.model, self.config, points, colors, self.fitted_prior)
