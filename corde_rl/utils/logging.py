"""Loggers through ``torchrl.record.loggers``: CSV by default, W&B (offline works without an account)."""
import os
from pathlib import Path

from torchrl.record.loggers import get_logger

BACKENDS = ("csv", "wandb", "tensorboard")


def make_logger(backend: str, run_dir: str | Path, experiment: str, project: str = "corde_rl",
                wandb_mode: str | None = None, config: dict | None = None):
    if backend not in BACKENDS:
        raise ValueError(f"logger.backend must be one of {BACKENDS}, got '{backend}'")
    run_dir = Path(run_dir)
    if backend == "wandb":
        if wandb_mode:
            os.environ.setdefault("WANDB_MODE", wandb_mode)
        return get_logger("wandb", logger_name=str(run_dir), experiment_name=experiment,
                          project=project, config=config or {})
    return get_logger(backend, logger_name=str(run_dir / "logs"), experiment_name=experiment)


def log_metrics(logger, metrics: dict, step: int) -> None:
    for key, value in metrics.items():
        if isinstance(value, (int, float)):
            logger.log_scalar(key, float(value), step=step)
