"""Fit a detector's label calibration on held-out random rooms, and measure what it changes in OMQ.

    python experiments/calibrate_detector.py                       # lift2d, default seeds, writes the weights
    python experiments/calibrate_detector.py --fit-seeds 5000 5001 --eval-seeds 6000 --frames 60 --dry-run
    python experiments/calibrate_detector.py --mask-provider learned   # lift2d_learned_calibration

Random rooms only (layout seeds 5000+ to fit, 6000+ to evaluate; training uses 1000+, twins are never used).
The rooms, the labelling of the candidates and the fit are ``semmap.training.calibration``'s: each room
rendered along the active path with the default Kinect noise, the detector on the ground-truth poses with its
configured masks (``--mask-provider``: the degraded renderer's by default), every candidate labelled as
OMQ's assignment sees it. The evaluation rooms are then scored with one-hot labels (the report's 0.9 and
1.0), raw scores and calibrated probabilities. Writes the model ``<detector>_calibration`` (another mask
provider's: ``<detector>_<provider>_calibration``) to ``--out`` (default: the bundled
``semmap/data/models/<name>/<name>.json``, with its ``card.json``) and a ``.md`` note with the table to
``--run-dir`` (``outputs/training/``), unless --dry-run.
"""

from __future__ import annotations

import argparse
import dataclasses
import logging
import sys
import time
from pathlib import Path

from semmap.config import compose_config
from semmap.detection.calibration import calibration_name
from semmap.detection.models import models_root, write_card
from semmap.pipeline import PipelineConfig
from semmap.tables import markdown
from semmap.training import calibration
from semmap.training.cards import RUN_DIR, Run, code_commit, write_note
from semmap.training.options import command_line

log = logging.getLogger("calibrate_detector")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--detector", default="lift2d", help="detector config (conf/detector/NAME.yaml)")
    parser.add_argument("--fit-seeds", type=int, nargs="+", default=list(range(5000, 5024)),
                        help="rooms to fit on (24 rooms give about 230 candidate objects for 4 parameters)")
    parser.add_argument("--eval-seeds", type=int, nargs="+", default=list(range(6000, 6008)))
    parser.add_argument("--mask-provider", default="",
                        help="lift2d's detector.mask_provider whose masks are calibrated (default: the config's, the "
                             "degraded renderer's); a provider other than the default gets its own model, "
                             "<detector>_<provider>_calibration")
    parser.add_argument("--frames", type=int, default=120, help="frames per room")
    parser.add_argument("--out", type=Path, default=None,
                        help="the calibration file (default: the bundled <detector>_calibration model)")
    parser.add_argument("--run-dir", type=Path, default=RUN_DIR, help="where the note goes")
    parser.add_argument("--dry-run", action="store_true", help="print, write nothing")
    args = parser.parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    run = Run(command_line("calibrate_detector.py", argv), code_commit(), args.run_dir)
    overrides = [f"detector={args.detector}"] + ([f"detector.mask_provider={args.mask_provider}"]
                                                 if args.mask_provider else [])
    cfg = compose_config("config", overrides, PipelineConfig)
    cfg = dataclasses.replace(cfg, detector=dataclasses.replace(cfg.detector, labels="scores"))
    name = calibration_name(args.detector, cfg.detector.mask_provider)
    out = args.out or models_root() / name / f"{name}.json"
    start = time.perf_counter()
    fit_rows = calibration.collect(cfg, args.fit_seeds, args.frames, "fit rooms")
    fitted, nll_raw, nll_fit, targets = calibration.fit_rooms(fit_rows, cfg.detector)
    eval_rows = calibration.collect(cfg, args.eval_seeds, args.frames, "eval rooms")
    table = calibration.label_modes(eval_rows, cfg.detector, fitted)
    sys.stdout.write(markdown(table) + "\n")
    elapsed = time.perf_counter() - start
    if args.dry_run:
        return 0
    out.parent.mkdir(parents=True, exist_ok=True)
    fitted.save(out, command=run.command, fit_seeds=args.fit_seeds, eval_seeds=args.eval_seeds, frames=args.frames,
                objects=int(len(targets)), background=int((targets < 0).sum()), nll_raw=nll_raw, nll_fitted=nll_fit,
                seconds=round(elapsed, 1))
    write_card(out, name, **calibration.card_fields(run, cfg, args.fit_seeds, args.eval_seeds, args.frames, table))
    write_note(run, name, calibration.render_note(run, args.detector, cfg.detector.mask_provider, args.fit_seeds,
                                                  args.eval_seeds, args.frames, targets, nll_raw, nll_fit, fitted,
                                                  table, elapsed / 60))
    log.info("wrote %s", out)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
