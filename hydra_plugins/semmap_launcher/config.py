"""The ``hydra/launcher=processes`` option (registered when Hydra scans its plugins)."""

from dataclasses import dataclass

from hydra.core.config_store import ConfigStore


@dataclass
class ProcessesLauncherConf:
    """Run each sweep job in its own fresh process, ``n_jobs`` at a time."""

    _target_: str = "hydra_plugins.semmap_launcher.processes_launcher.ProcessesLauncher"
    #: Jobs running at once (-1: one per CPU core).
    n_jobs: int = 2
    #: How each job's process starts: ``spawn`` (a fresh interpreter, the safe default with OpenMP and
    #: threads), ``forkserver`` or ``fork``.
    start_method: str = "spawn"


ConfigStore.instance().store(group="hydra/launcher", name="processes", node=ProcessesLauncherConf,
                             provider="semmap")
