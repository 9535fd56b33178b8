"""One training run, from config to run folder."""

from wayex.training.config import TrainConfig
from wayex.training.run import RunResult, load_run, restart_run, resume_run, steps_to_success, train
from wayex.training.settings import resolve_config, resolve_settings

__all__ = ["RunResult", "TrainConfig", "load_run", "resolve_config", "resolve_settings", "restart_run", "resume_run",
           "steps_to_success", "train"]
