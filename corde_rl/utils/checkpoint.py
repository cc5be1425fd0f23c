"""Checkpoints: weights, the hyper-parameters that rebuild the module, and the run config."""
from pathlib import Path

import torch

from corde_rl.utils.registry import builder, kinds


def atomic_save(payload: dict, path: str | Path) -> None:
    """``torch.save`` through a temporary file: an older file at ``path`` survives any failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        torch.save(payload, tmp)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(path)


def save_checkpoint(path: str | Path, module, *, kind: str, config: dict | None = None,
                    extra: dict | None = None) -> None:
    if kind not in kinds():
        raise ValueError(f"unknown checkpoint kind '{kind}'; known: {sorted(kinds())}")
    atomic_save({"kind": kind, "hparams": module.hparams, "state_dict": module.state_dict(),
                 "config": config or {}, "extra": extra or {}}, path)


def load_checkpoint(path: str | Path, map_location="cpu"):
    """Returns (module, payload)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    payload = torch.load(path, map_location=map_location, weights_only=False)
    kind = payload.get("kind")
    if kind not in kinds():
        raise ValueError(f"checkpoint {path} has kind '{kind}', expected one of {sorted(kinds())}")
    module = builder(kind)(**payload["hparams"])
    module.load_state_dict(payload["state_dict"])
    return module.to(map_location), payload


def copy_checkpoint(src: str | Path, dst: str | Path, extra: dict) -> None:
    """``src`` written to ``dst`` with ``extra`` merged into its extra (e.g. this run's sampling settings)."""
    payload = torch.load(src, map_location="cpu", weights_only=False)
    payload["extra"] = payload.get("extra", {}) | extra
    atomic_save(payload, dst)
