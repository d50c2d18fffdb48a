"""semmap's Hydra launcher plugin (``hydra/launcher=processes``); see ``processes_launcher``."""
