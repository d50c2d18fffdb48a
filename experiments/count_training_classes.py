"""Count the objects per class in the random training layouts, for ``detector.class_prior``.

    python experiments/count_training_classes.py

Writes ``semmap/data/weights/training_class_counts.json``: the classes of the layouts of
``semmap.detection.priors.TRAINING_SEEDS`` (the seeds the bundled ``geometric`` and ``bev`` weights were trained
on) at the current ``LAYOUT_VERSION``. Only the layouts are drawn, nothing is rendered (a few seconds). Rerun it
whenever the layouts or the training seeds change; a test fails while the file is stale.
"""

from __future__ import annotations

import argparse
import json
import logging

from semmap.detection.priors import TRAINING_SEEDS, training_counts_path
from semmap.io.files import atomic_write_text
from semmap.sources.synthetic.random_scene import LAYOUT_VERSION, class_counts

log = logging.getLogger("count_training_classes")


def main(argv: list[str] | None = None) -> int:
    argparse.ArgumentParser(description=__doc__.splitlines()[0]).parse_args(argv)
    logging.basicConfig(level=logging.INFO, format="%(asctime)s %(levelname)s %(name)s: %(message)s")
    counts = class_counts(TRAINING_SEEDS)
    doc = {"layout_version": LAYOUT_VERSION, "seeds": [TRAINING_SEEDS.start, TRAINING_SEEDS.stop - 1],
           "counts": counts}
    path = training_counts_path()
    atomic_write_text(path, json.dumps(doc, indent=1) + "\n")
    log.info("wrote %s: %d objects in %d layouts", path, sum(counts.values()), len(TRAINING_SEEDS))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
