"""Loggers through ``torchrl.record.loggers``: CSV by default, W&B (offline works without an account).

CSV layout (torchrl's): ``<run_dir>/logs/<experiment>/scalars/<name>.csv``, one file per scalar, a
``/`` in the name making sub-folders. Each file starts with a header ``step,<name>`` and then holds
``step,value`` rows. The run's settings are not scalars: ``log_config`` writes them to
``<run_dir>/logs/<experiment>/config.json`` (CSV), to the run's config (W&B) or to the hparams
plugin (TensorBoard, flattened).
"""
import csv
import io
import json
import os
from collections.abc import Mapping
from pathlib import Path

from torchrl.record.loggers import get_logger
from torchrl.record.loggers.csv import CSVExperiment, CSVLogger
from torchrl.record.loggers.tensorboard import TensorboardLogger

BACKENDS = ("csv", "wandb", "tensorboard")
CONFIG_FILE = "config.json"


class HeaderCSVExperiment(CSVExperiment):
    """torchrl's CSVExperiment, but a scalar file gets the header ``step,<name>`` when it is created."""

    def add_scalar(self, name: str, value: float, global_step: int | None = None):
        filepath = os.path.join(self.log_dir, "scalars", "".join([name, ".csv"]))
        if filepath not in self.files:
            os.makedirs(Path(filepath).parent, exist_ok=True)
            fd = open(filepath, "a+")
            if fd.tell() == 0:  # a new (or empty) file; a resumed one already has its header
                fd.write(_csv_line(["step", name]))
                fd.flush()
            self.files[filepath] = fd  # torchrl's add_scalar then appends to this handle
        super().add_scalar(name, value, global_step)


class HeaderCSVLogger(CSVLogger):
    """torchrl's CSVLogger with headed scalar files and the config in ``<log_dir>/<exp_name>/config.json``."""

    def _create_experiment(self) -> HeaderCSVExperiment:
        return HeaderCSVExperiment(str(os.path.join(self.log_dir, self.exp_name)),
                                   video_format=self.video_format, video_fps=self.video_fps)

    @property
    def config_path(self) -> Path:
        return Path(self.experiment.log_dir) / CONFIG_FILE

    def log_hparams(self, cfg) -> None:
        """Writes ``cfg`` as JSON (merged into what an earlier call wrote, like W&B's config.update).

        torchrl's own version writes ``texts/hparams<i>.txt`` as ``key: str(value)`` lines, which a
        nested config cannot be read back from.
        """
        cfg = _to_container(cfg)
        path = self.config_path
        merged = json.loads(path.read_text()) if path.is_file() else {}
        merged.update(cfg)
        tmp = path.with_suffix(".json.tmp")
        tmp.write_text(json.dumps(merged, indent=2, sort_keys=True, default=str) + "\n")
        os.replace(tmp, path)


def make_logger(backend: str, run_dir: str | Path, *, experiment: str, project: str = "corde_rl",
                wandb_mode: str | None = None, config: dict | None = None):
    if backend not in BACKENDS:
        raise ValueError(f"logger.backend must be one of {BACKENDS}, got '{backend}'")
    run_dir = Path(run_dir)
    if backend == "wandb":
        if wandb_mode:
            os.environ.setdefault("WANDB_MODE", wandb_mode)
        # torchrl's get_logger only forwards ``wandb_kwargs`` to wandb.init
        logger = get_logger("wandb", logger_name=str(run_dir), experiment_name=experiment,
                            wandb_kwargs={"project": project})
    elif backend == "csv":
        logger = HeaderCSVLogger(exp_name=experiment, log_dir=str(run_dir / "logs"), video_format="mp4")
    else:
        logger = get_logger(backend, logger_name=str(run_dir / "logs"), experiment_name=experiment)
    if config is not None:
        log_config(logger, config)
    return logger


def log_config(logger, config) -> None:
    """Records the run's settings (NFE, warm start, the resolved recipe config, ...) as hyper-parameters.

    CSV: ``<log_dir>/<experiment>/config.json``; W&B: the run's config; TensorBoard: the hparams
    plugin, with nested keys flattened to ``a/b`` and non-scalar values as strings.
    """
    config = _to_container(config)
    if logger is None:
        return
    if isinstance(logger, TensorboardLogger):  # its hparams plugin takes flat scalars only
        config = {key: value if isinstance(value, (bool, int, float, str)) else str(value)
                  for key, value in _flatten(config).items()}
    logger.log_hparams(config)


def log_metrics(logger, metrics: dict, step: int) -> None:
    for key, value in metrics.items():
        if isinstance(value, (int, float)):
            logger.log_scalar(key, float(value), step=step)


def _csv_line(fields) -> str:
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerow(fields)
    return buf.getvalue()


def _to_container(cfg) -> dict:
    """A plain dict from a dict, a Mapping or an OmegaConf DictConfig (resolved)."""
    if cfg is None:
        return {}
    if isinstance(cfg, dict):
        return cfg
    try:
        from omegaconf import DictConfig, OmegaConf
        if isinstance(cfg, DictConfig):
            return OmegaConf.to_container(cfg, resolve=True)
    except ImportError:  # pragma: no cover
        pass
    if isinstance(cfg, Mapping):
        return dict(cfg)
    raise TypeError(f"config must be a mapping, got {type(cfg).__name__}")


def _flatten(cfg: Mapping, prefix: str = "") -> dict:
    out = {}
    for key, value in cfg.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping) and value:
            out.update(_flatten(value, name + "/"))
        else:
            out[name] = value
    return out
