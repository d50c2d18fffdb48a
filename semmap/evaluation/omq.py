"""Object Map Quality (OMQ), the RVSU challenge metric, reproduced from the official BenchBot code.

The official implementation (benchbot-addons/eval_omq) is the reference: every step below follows it,
including its quirks (``docs``: the project's ``shared/specs/omq.md``):

- the evaluation class list is the GT class list in alphabetical order with background moved last;
- result class names are looked up lower-cased, directly or through the GT's synonyms; unknown names and
  any missing probability mass go to background, totals above 1 are renormalised;
- spatial quality is the axis-aligned 3D IoU (yaw ignored), label quality the probability of the GT class,
  pairwise quality their geometric mean; all three are stored as float32 costs ``1 - q``;
- proposals are assigned to GT objects one-to-one by the Hungarian method on ``1 - pairwise``;
- an unmatched proposal mostly inside a same-class ``isgroup`` GT is ignored, any other unmatched proposal
  is a false positive costing its largest non-background probability;
- several results files are combined by the plain mean of their scores.

Both RVSU tasks are scored by the one implementation (``_score``): semantic SLAM (``score_map``) against a
scene's objects, scene change detection (``score_changes``) against the changes between two scenes
(``semmap.evaluation.scd``). For SCD the pairwise quality is the geometric mean of three factors, label, IoU
and the proposal's probability of the change's state (``added`` or ``removed``), and a false positive costs
``sqrt(largest non-background probability x max(p_added, p_removed))``, except on the official early return
for an empty map (no changes or no proposals), where it costs its label probability alone, as there.
``evaluate`` picks the task by the results format, as the official ``evaluate`` does.

Where the official code crashes, semmap decides instead (each case is tested):

- a synonym that points at another synonym (``diningtable -> dining table -> table``) is followed to the
  end of the chain (the official code raises KeyError);
- a ground truth without ``synonyms`` is read as having no synonyms (official: KeyError), see
  ``semmap.io.benchbot.parse_ground_truth``;
- ``label_probs`` of the wrong length, negative extents or probabilities, and a GT object whose class is
  not in the class list are rejected with an ``InputError`` naming the file and the field;
- an SCD file with fewer than two environments (official: IndexError) or ``state_probs`` of another length
  than its ``state_list`` (official: a crash or a misread column) is rejected the same way.

Everything is vectorised over GT x proposal pairs; the only Python loop runs over the assigned pairs.
"""

from __future__ import annotations

import math

import logging
from pathlib import Path

import numpy as np
import pandas as pd
from scipy.optimize import linear_sum_assignment

from semmap.boxes import box_overlaps
from semmap.errors import InputError
from semmap.evaluation.scd import ADDED, REMOVED, SceneChanges, sanitise_state_probs, scene_changes
from semmap.io.benchbot import STATE_LIST, ClassVocabulary, ResultsFile, load_ground_truths
from semmap.types import GroundTruthMap, ObjectMap, Scores

log = logging.getLogger(__name__)

#: The share of a proposal's volume that must lie inside an ``isgroup`` GT box for the proposal to be ignored.
GROUP_INSIDE_FRACTION = 0.5


def sanitise_label_probs(object_map: ObjectMap, vocab: ClassVocabulary) -> np.ndarray:
    """Re-express each proposal's distribution over the evaluation classes, as the official code does.

    Names that resolve to no class add to background; duplicate names and synonyms add up; a row summing
    to more than 1 is normalised, a row summing to less gets the rest as background.
    """
    k = len(vocab.classes)
    targets = [vocab.lookup(c) for c in object_map.class_list]
    remap = np.zeros((len(object_map.class_list), k))
    remap[np.arange(len(targets)), [vocab.background if t is None else t for t in targets]] = 1.0
    probs = object_map.label_probs @ remap
    total = probs.sum(axis=1, keepdims=True)
    over = total[:, 0] > 1
    probs[over] /= total[over]
    probs[~over, vocab.background] += 1.0 - total[~over, 0]
    return probs


def _as_float32_quality(q: np.ndarray) -> np.ndarray:
    """A quality as the official code holds it: stored as the float32 cost 1 - q, read back as 1 - cost."""
    return np.float32(1.0) - (1.0 - q).astype(np.float32)


def gt_class_ids(gt: GroundTruthMap, vocab: ClassVocabulary) -> np.ndarray:
    """Evaluation class index of every GT object; an unknown class is an InputError naming the object."""
    ids = []
    for i, cls in enumerate(gt.classes):
        j = vocab.lookup(cls)
        if j is None:
            raise InputError(f"class {cls!r} is not in the class list or synonyms",
                             field=f"ground_truth.objects[{i}].class", path=gt.path)
        ids.append(j)
    return np.array(ids, dtype=int)


def score_map(gt: GroundTruthMap, proposals: ObjectMap, vocab: ClassVocabulary | None = None) -> Scores:
    """OMQ of one proposal map against one ground truth (semantic SLAM), with per-object and per-class tables."""
    vocab = vocab or ClassVocabulary.from_ground_truths([gt])
    return _score(gt, gt_class_ids(gt, vocab), proposals, vocab, gt.environment.key)


def score_changes(before: GroundTruthMap, after: GroundTruthMap, proposals: ObjectMap,
                  vocab: ClassVocabulary | None = None) -> Scores:
    """OMQ of a scene change detection map: ``proposals`` (with states) against the changes from scene 1
    (``before``) to scene 2 (``after``), with per-object and per-class tables.

    The class list merges both scenes' lists (only ``before``'s synonyms are used), as the official code does;
    a GT object of either scene whose class is in neither list is an InputError naming its file and index.
    """
    vocab = vocab or ClassVocabulary.from_ground_truths([before, after])
    changes = scene_changes(before, after)
    gt_cls = np.concatenate([gt_class_ids(before, vocab)[changes.removed], gt_class_ids(after, vocab)[changes.added]])
    return _score(changes, gt_cls.astype(int), proposals, vocab, changes.environment, changes.states,
                  sanitise_state_probs(proposals))


def _score(gt: GroundTruthMap | SceneChanges, gt_cls: np.ndarray, proposals: ObjectMap, vocab: ClassVocabulary,
           environment: str, gt_states: np.ndarray | None = None, state_probs: np.ndarray | None = None) -> Scores:
    """The per-map OMQ of both tasks: ``gt`` is a scene's objects (semantic SLAM) or the changes between two
    scenes (SCD, with each change's state in ``gt_states`` and the proposals' sanitised ``state_probs``)."""
    k, n_g, n_p = len(vocab.classes), len(gt), len(proposals)
    probs = sanitise_label_probs(proposals, vocab)
    confidence = probs[:, : k - 1].max(axis=1) if n_p else np.zeros(0)
    pred_cls = probs[:, : k - 1].argmax(axis=1) if n_p else np.zeros(0, dtype=int)

    inter, iou = box_overlaps(gt.centroids, gt.extents, proposals.centroids, proposals.extents)
    label = probs[:, gt_cls].T.astype(np.float32).astype(np.float64)  # (G, P): the official code holds it as float32
    if gt_states is None:
        state = None
        pairwise = np.sqrt(label * iou)
        fp_weight = confidence
    else:
        state = state_probs[:, gt_states].T.astype(np.float32).astype(np.float64)  # (G, P), float32 as the label
        pairwise = np.cbrt(label * iou * state)
        change = state_probs[:, [ADDED, REMOVED]].max(axis=1) if n_p else np.zeros(0)
        fp_weight = np.sqrt(confidence * change)
    q_f = _as_float32_quality(pairwise)
    iou_f = _as_float32_quality(iou)
    label_f = _as_float32_quality(label)
    state_f = None if state is None else _as_float32_quality(state)

    if n_g == 0 or n_p == 0:
        # The official early return, taken before any task-specific cost: every proposal is an FP costing its
        # largest non-background probability, also in SCD, and the group rule is not applied.
        rows = cols = np.zeros(0, dtype=int)
        tp_mask = np.zeros(0, dtype=bool)
        fp_list = list(range(n_p))
        ignored: list[int] = []
        fn_gt = list(range(n_g))
        fp_weight = confidence
    else:
        n = max(n_g, n_p)
        cost = np.ones((n, n), dtype=np.float32)
        cost[:n_g, :n_p] = 1.0 - pairwise
        rows, cols = linear_sum_assignment(cost)
        q_full = np.float32(1.0) - cost
        tp_mask = q_full[rows, cols] > 0
        fn_gt, fp_list, ignored = [], [], []
        col_has_quality = q_full.sum(axis=0) > 0
        best_gt = q_full.argmax(axis=0)
        p_vol = np.prod(proposals.extents, axis=1)
        for r, c, tp in zip(rows, cols, tp_mask):
            if tp:
                continue
            if r < n_g:
                fn_gt.append(int(r))
            if c < n_p:
                b = best_gt[c]
                if (col_has_quality[c] and b < n_g and gt.isgroup[b] and pred_cls[c] == gt_cls[b]
                        and p_vol[c] > 0 and inter[b, c] / p_vol[c] >= GROUP_INSIDE_FRACTION):
                    ignored.append(int(c))
                    continue
                fp_list.append(int(c))
        real = rows < n_g
        rows, cols, tp_mask = rows[real], cols[real], tp_mask[real]

    tp_rows, tp_cols = rows[tp_mask], cols[tp_mask]
    tp = int(tp_mask.sum())
    # float32 sums over every assigned GT row (non-TP entries zeroed), in row order: the official
    # summation order, which decides the last float32 bits on large maps.
    real_cols = np.minimum(cols, max(n_p - 1, 0))
    sum_q, sum_s, sum_l = (float(np.sum(np.where(tp_mask, table[rows, real_cols], np.float32(0)), dtype=np.float32))
                           for table in (q_f, iou_f, label_f))
    fn, fp = len(fn_gt), len(fp_list)
    # Exactly rounded, so the cost does not depend on the proposals' order (the official float64 sum in
    # assignment order differs from it by an ulp at most).
    fp_cost = math.fsum(fp_weight[fp_list].tolist()) if fp else 0.0
    denom = tp + fn + fp_cost
    matched = {int(r): int(c) for r, c in zip(tp_rows, tp_cols)}

    per_object = _per_object_table(gt, gt_cls, vocab, environment, matched, q_f, iou_f, label_f, fp_list, ignored,
                                   pred_cls, fp_weight, iou, gt_states, state_f, state_probs)
    return Scores(
        omq=sum_q / denom if denom > 0 else 0.0,
        avg_pairwise=sum_q / tp if tp else 0.0,
        avg_label=sum_l / tp if tp else 0.0,
        avg_spatial=sum_s / tp if tp else 0.0,
        avg_fp_quality=(fp - fp_cost) / fp if fp else 1.0,
        tp=tp, fp=fp, fn=fn, fp_cost=fp_cost,
        environment=environment,
        per_object=per_object,
        per_class=per_class_table(per_object),
    )


def _per_object_table(gt, gt_cls, vocab, environment, matched, q_f, iou_f, label_f, fp_list, ignored, pred_cls,
                      fp_weight, iou, gt_states=None, state_f=None, state_probs=None) -> pd.DataFrame:
    """One row per GT object (TP or FN) and per unmatched proposal (FP or ignored group member).

    For SCD (``gt_states`` given) the GT rows are the changes, with ``gt_state`` (``added`` or ``removed``)
    and ``state`` (the probability the matched proposal gave that state, float32 as the official code holds
    it), and every row with a proposal names its most likely state (``pred_state``).
    """
    g_idx = np.arange(len(gt))
    m = np.array([matched.get(int(g), -1) for g in g_idx], dtype=int)
    has = m >= 0
    pick = lambda table: np.where(has, table[g_idx, np.maximum(m, 0)] if table.size else 0.0, np.nan)  # noqa: E731
    gt_rows = pd.DataFrame({
        "environment": environment,
        "kind": "gt",
        "gt_index": g_idx,
        "gt_id": list(gt.ids),
        "gt_class": [vocab.classes[c] for c in gt_cls],
        "isgroup": gt.isgroup,
        "proposal": pd.array(np.where(has, m, -1), dtype="Int64").astype("Int64"),
        "pred_class": [vocab.classes[pred_cls[j]] if j >= 0 else None for j in m],
        "iou": pick(iou_f),
        "label": pick(label_f),
        "pairwise": pick(q_f),
        "fp_cost": 0.0,
        "status": np.where(has, "TP", "FN"),
    })
    gt_rows.loc[~has, "proposal"] = pd.NA
    unmatched = list(fp_list) + list(ignored)
    best = [int(iou[:, c].argmax()) if len(gt) else -1 for c in unmatched]
    near = [b >= 0 and iou[b, c] > 0 for b, c in zip(best, unmatched)]
    prop_rows = pd.DataFrame({
        "environment": environment,
        "kind": "proposal",
        "gt_index": pd.array([b if ok else pd.NA for b, ok in zip(best, near)], dtype="Int64"),
        "gt_id": [gt.ids[b] if ok else None for b, ok in zip(best, near)],
        "gt_class": [vocab.classes[gt_cls[b]] if ok else None for b, ok in zip(best, near)],
        "isgroup": [bool(gt.isgroup[b]) if ok else False for b, ok in zip(best, near)],
        "proposal": pd.array(unmatched, dtype="Int64"),
        "pred_class": [vocab.classes[pred_cls[c]] for c in unmatched],
        "iou": [float(iou[b, c]) if b >= 0 else 0.0 for b, c in zip(best, unmatched)],
        "label": np.nan,
        "pairwise": np.nan,
        "fp_cost": [float(fp_weight[c]) for c in fp_list] + [0.0] * len(ignored),
        "status": ["FP"] * len(fp_list) + ["ignored"] * len(ignored),
    })
    if gt_states is not None:
        pred_state = state_probs.argmax(axis=1) if len(state_probs) else np.zeros(0, dtype=int)
        gt_rows.insert(gt_rows.columns.get_loc("isgroup") + 1, "gt_state", [STATE_LIST[s] for s in gt_states])
        gt_rows.insert(gt_rows.columns.get_loc("pred_class") + 1, "pred_state",
                       [STATE_LIST[pred_state[j]] if j >= 0 else None for j in m])
        gt_rows.insert(gt_rows.columns.get_loc("label") + 1, "state", pick(state_f))
        prop_rows.insert(prop_rows.columns.get_loc("isgroup") + 1, "gt_state",
                         [STATE_LIST[gt_states[b]] if ok else None for b, ok in zip(best, near)])
        prop_rows.insert(prop_rows.columns.get_loc("pred_class") + 1, "pred_state",
                         [STATE_LIST[pred_state[c]] for c in unmatched])
        prop_rows.insert(prop_rows.columns.get_loc("label") + 1, "state", np.nan)
    frames = [f for f in (gt_rows, prop_rows) if len(f)]
    if not frames:
        return gt_rows
    return pd.concat(frames, ignore_index=True)


def per_class_table(per_object: pd.DataFrame) -> pd.DataFrame:
    """Per-class counts and qualities; the class OMQs decompose the map OMQ.

    A GT row counts for its GT class, an FP for its predicted (top non-background) class. ``omq`` is the
    class's ``sum pairwise / (TP + FN + FP cost)``: the numerators and denominators add up to the map's.
    For a proposal row, ``iou`` is its best overlap with any GT object (not a quality of a match). A scene
    change detection table (one with a ``state`` column) also gets ``avg_state``, the TPs' mean probability
    of their change's state.
    """
    states = "state" in per_object.columns
    cols = ["environment", "class", "n_gt", "tp", "fn", "fp", "fp_cost", "sum_pairwise", "omq", "avg_pairwise",
            "avg_spatial", "avg_label"] + (["avg_state"] if states else [])
    if per_object.empty:
        return pd.DataFrame(columns=cols)
    status = per_object["status"]
    tp = status == "TP"
    df = pd.DataFrame({
        "environment": per_object["environment"],
        "class": np.where(per_object["kind"] == "gt", per_object["gt_class"], per_object["pred_class"]),
        "n_gt": per_object["kind"] == "gt", "tp": tp, "fn": status == "FN", "fp": status == "FP",
        "fp_cost": per_object["fp_cost"], "sum_pairwise": per_object["pairwise"].where(tp, 0.0),
        "sum_spatial": per_object["iou"].where(tp, 0.0), "sum_label": per_object["label"].where(tp, 0.0),
    })
    if states:
        df["sum_state"] = per_object["state"].where(tp, 0.0)
    out = df.groupby(["environment", "class"], sort=True).sum().reset_index()
    counts = ["n_gt", "tp", "fn", "fp"]
    out[counts] = out[counts].astype(int)
    denom = out["tp"] + out["fn"] + out["fp_cost"]
    n_tp = out["tp"].where(out["tp"] > 0)
    out["omq"] = (out["sum_pairwise"] / denom.where(denom > 0)).fillna(0.0)
    out["avg_pairwise"] = out["sum_pairwise"] / n_tp
    out["avg_spatial"] = out.pop("sum_spatial") / n_tp
    out["avg_label"] = out.pop("sum_label") / n_tp
    if states:
        out["avg_state"] = out.pop("sum_state") / n_tp
    return out[cols]


def loss_breakdown(per_object: pd.DataFrame) -> pd.DataFrame:
    """Where each environment's OMQ is lost: finding objects, placing their boxes, or naming them.

    OMQ factors exactly as ``found * avg_pairwise``, where ``found = TP / (TP + FN + FP cost)`` is the OMQ
    every match would give at quality 1 (the ceiling that recall and false positives leave) and
    ``avg_pairwise`` the matches' mean quality (the geometric mean of IoU and label). Three what-ifs keep the
    assignment as it is and make one thing perfect: ``omq_true_labels`` (every match's label probability 1),
    ``omq_true_boxes`` (every match's IoU 1) and ``omq_no_fp`` (false positives free). They attribute the loss;
    they are not what a better detector would score, since its assignment could change.

    A scene change detection table (one with a ``state`` column: the pairwise quality is the cube root of
    IoU x label x state) also gets ``avg_state`` and ``omq_true_states`` (every match's state probability 1).
    """
    factors = ["iou", "label"] + (["state"] if "state" in per_object.columns else [])
    root = np.sqrt if len(factors) == 2 else np.cbrt
    cols = ["environment", "n_gt", "tp", "fn", "fp", "fp_cost", "recall", "found", "avg_spatial", "avg_label"]
    cols += ["avg_state"] if "state" in factors else []
    cols += ["avg_pairwise", "omq", "omq_true_labels", "omq_true_boxes"]
    cols += ["omq_true_states"] if "state" in factors else []
    cols += ["omq_no_fp"]
    if per_object.empty:
        return pd.DataFrame(columns=cols)
    tp = per_object["status"] == "TP"
    matched = {f: per_object[f].where(tp, 0.0) for f in factors}

    def what_if(perfect: str) -> pd.Series:
        """Each match's pairwise quality with the factor ``perfect`` set to 1."""
        product = None
        for f in factors:
            if f != perfect:
                product = matched[f] if product is None else product * matched[f]
        return root(product)

    df = pd.DataFrame({
        "environment": per_object["environment"], "n_gt": per_object["kind"] == "gt", "tp": tp,
        "fn": per_object["status"] == "FN", "fp": per_object["status"] == "FP", "fp_cost": per_object["fp_cost"],
        "q": per_object["pairwise"].where(tp, 0.0), **matched,
        "q_true_labels": what_if("label"), "q_true_boxes": what_if("iou"),
        **({"q_true_states": what_if("state")} if "state" in factors else {}),
    })
    out = df.groupby("environment", sort=True).sum().reset_index()
    out[["n_gt", "tp", "fn", "fp"]] = out[["n_gt", "tp", "fn", "fp"]].astype(int)
    denom = (out["tp"] + out["fn"] + out["fp_cost"]).where(lambda d: d > 0)
    n_tp = out["tp"].where(out["tp"] > 0)
    out["recall"] = (out["tp"] / out["n_gt"].where(out["n_gt"] > 0)).fillna(0.0)
    out["found"] = (out["tp"] / denom).fillna(0.0)
    out["avg_spatial"] = (out["iou"] / n_tp).fillna(0.0)
    out["avg_label"] = (out["label"] / n_tp).fillna(0.0)
    out["avg_pairwise"] = (out["q"] / n_tp).fillna(0.0)
    out["omq"] = (out["q"] / denom).fillna(0.0)
    out["omq_true_labels"] = (out["q_true_labels"] / denom).fillna(0.0)
    out["omq_true_boxes"] = (out["q_true_boxes"] / denom).fillna(0.0)
    if "state" in factors:
        out["avg_state"] = (out["state"] / n_tp).fillna(0.0)
        out["omq_true_states"] = (out["q_true_states"] / denom).fillna(0.0)
    no_fp = (out["tp"] + out["fn"]).where(lambda d: d > 0)
    out["omq_no_fp"] = (out["q"] / no_fp).fillna(0.0)
    return out[cols]


def evaluate(results: ResultsFile, ground_truths: list[GroundTruthMap]) -> Scores:
    """The official ``evaluate`` for one results file, by its results format.

    ``ground_truths`` holds one GT per entry of the file's ``environment_details``; all of them contribute
    to the class list. Semantic SLAM (``object_map``) scores the map against the first GT; scene change
    detection (``object_map_with_states``) against the changes from the first GT to the second.
    """
    if not ground_truths:
        raise InputError("no ground truth given for this results file", path=results.path)
    vocab = ClassVocabulary.from_ground_truths(ground_truths)
    if results.is_scene_change:
        if len(ground_truths) < 2:
            raise InputError(f"scene change detection needs the ground truths of both scenes, got "
                             f"{len(ground_truths)}", field="environment_details", path=results.path)
        try:
            return score_changes(ground_truths[0], ground_truths[1], results.object_map, vocab)
        except InputError as err:
            raise err.with_context(path=results.path) from None
    return score_map(ground_truths[0], results.object_map, vocab)


def combine(scores: list[Scores]) -> Scores:
    """Several environments' scores as the official ``combine`` does: the plain mean of each number.

    The counts (TP, FP, FN, FP cost) are summed for information; the tables are concatenated.
    """
    if not scores:
        raise ValueError("combine() needs at least one score")
    if len(scores) == 1:
        return scores[0]
    mean = {key: float(np.mean([getattr(s, key) for s in scores]))
            for key in ("omq", "avg_pairwise", "avg_label", "avg_spatial", "avg_fp_quality")}
    return Scores(
        **mean,
        tp=sum(s.tp for s in scores), fp=sum(s.fp for s in scores), fn=sum(s.fn for s in scores),
        fp_cost=float(sum(s.fp_cost for s in scores)),
        environment="mean",
        per_object=pd.concat([s.per_object for s in scores], ignore_index=True),
        per_class=pd.concat([s.per_class for s in scores], ignore_index=True),
    )


def evaluate_files(results: list[ResultsFile], ground_truth: str | Path | None = None) -> tuple[list[Scores], Scores]:
    """Score results files as ``benchbot_eval --method omq`` does: each against its environments' GTs.

    ``ground_truth`` is a GT file or a folder of them (None: the bundled develop ground truths); each
    environment ``name:variant`` of a file's ``environment_details`` picks one GT (a scene change detection
    file names two: scene 1, then scene 2). The files must share one results format, as the official
    validator requires them to share one task. Returns each file's scores and their combination.
    """
    formats = {}
    for res in results:
        formats.setdefault(res.results_format, res)
    if len(formats) > 1:
        (fmt_a, first), (fmt_b, other) = list(formats.items())[:2]
        raise InputError(f"is {fmt_b!r} but {first.path or 'the first file'} is {fmt_a!r}: score semantic SLAM "
                         "and scene change detection results separately", field="task_details.results_format",
                         path=other.path)
    gts = load_ground_truths(ground_truth)
    per_file = []
    for res in results:
        matched = []
        for i, env in enumerate(res.environments):
            if env.key not in gts:
                known = ", ".join(sorted(gts))
                need = "scene change detection needs the ground truths of both scenes: " if res.is_scene_change else ""
                raise InputError(f"{need}no ground truth for environment {env.key!r} (known: {known})",
                                 field=f"environment_details[{i}].name", path=res.path)
            matched.append(gts[env.key])
        per_file.append(evaluate(res, matched))
    return per_file, combine(per_file)
