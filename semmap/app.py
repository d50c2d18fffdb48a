"""The Hydra application behind ``semmap run``: compose ``conf/config.yaml``, run the pipeline in the run dir.

Hydra owns the command line here (overrides, ``-m`` sweeps, ``--cfg job``), writes the composed config to the
run directory's ``.hydra/``, and names the run directory (``hydra.run.dir`` / ``hydra.sweep.dir``).
"""

from __future__ import annotations

import logging
import sys

import hydra
from hydra.core.hydra_config import HydraConfig
from hydra.types import RunMode
from omegaconf import DictConfig

from semmap.config import config_dir, to_schema
from semmap.errors import InputError
from semmap.pipeline import PipelineConfig, run

log = logging.getLogger("semmap")


@hydra.main(config_path=str(config_dir()), config_name="config", version_base="1.3")
def _main(cfg: DictConfig) -> dict | None:
    out_dir = HydraConfig.get().runtime.output_dir
    try:
        return run(to_schema(cfg, PipelineConfig), out_dir)
    except InputError as err:
        log.error("%s", err)
        sys.stderr.write(f"semmap run: error: {err}\n")
        if HydraConfig.get().mode == RunMode.RUN:
            raise SystemExit(2) from None
        return None


def main(argv: list[str]) -> int:
    """Run ``semmap run ARGS`` (Hydra overrides and flags)."""
    sys.argv = ["semmap run", *argv]
    _main()
    return 0
