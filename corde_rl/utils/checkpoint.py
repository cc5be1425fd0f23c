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


FORMAT = 2  # 2: the payload names its task and format


class CheckpointError(ValueError):
    """A checkpoint that cannot be used for what it was loaded for: damaged, another kind or task, another format."""


def save_checkpoint(path: str | Path, module, *, kind: str, config: dict | None = None,
                    extra: dict | None = None, task: str | None = None) -> None:
    if kind not in kinds():
        raise ValueError(f"unknown checkpoint kind '{kind}'; known: {sorted(kinds())}")
    atomic_save({"kind": kind, "format": FORMAT, "task": task, "hparams": module.hparams,
                 "state_dict": module.state_dict(), "config": config or {}, "extra": extra or {}}, path)


def read_payload(path: str | Path, *, what: str = "checkpoint", hint: str = "", map_location="cpu") -> dict:
    """``torch.load`` of a dict, or a ``CheckpointError`` naming the file and what is wrong with it."""
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"no {what} at {path}")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=False)
    except Exception as err:  # truncated zip, garbage bytes, a pickle of missing classes
        size = path.stat().st_size
        raise CheckpointError(f"{what} {path} ({size} bytes) is damaged or not a torch file: "
                              f"{type(err).__name__}: {str(err)[:200]}" + (f"; {hint}" if hint else "")) from None
    if not isinstance(payload, dict):
        raise CheckpointError(f"{what} {path} holds a {type(payload).__name__}, not a corde_rl checkpoint")
    return payload


def load_checkpoint(path: str | Path, map_location="cpu", *, expect_kind: str | tuple[str, ...] | None = None,
                    expect_task: str | None = None, expect_config: dict | None = None):
    """Returns (module, payload). ``expect_kind`` / ``expect_task`` / ``expect_config``: the role it is loaded
    for; a checkpoint of another kind, task, config or an older format stops with a message saying which."""
    path = Path(path)
    payload = read_payload(path)
    kind = payload.get("kind")
    if kind not in kinds() or "hparams" not in payload or "state_dict" not in payload:
        raise CheckpointError(f"checkpoint {path} has kind '{kind}', expected one of {sorted(kinds())} "
                              "(a corde_rl model checkpoint: teacher.pt, corde.pt, vdd.pt, encoder.pt)")
    if payload.get("format", 1) != FORMAT:
        raise CheckpointError(f"checkpoint {path} ('{kind}') is in format {payload.get('format', 1)}, this code reads "
                              f"format {FORMAT} (which records the task it was trained on): build it again with "
                              "this code (its recipe, or retrain=[...] where it is cached)")
    if expect_config is not None and _plain(payload.get("config")) != _plain(expect_config):
        raise CheckpointError(f"checkpoint {path} ('{kind}') was built with another config than the one it is "
                              "loaded for (a cache entry overwritten by hand?): rebuild it")
    wanted = (expect_kind,) if isinstance(expect_kind, str) else expect_kind
    if wanted is not None and kind not in wanted:
        raise CheckpointError(f"checkpoint {path} is a '{kind}' checkpoint; this entry point needs "
                              f"{' or '.join(repr(k) for k in wanted)}")
    task = payload.get("task")
    if expect_task is not None and task is not None and task != expect_task:
        raise CheckpointError(f"checkpoint {path} was trained on task '{task}', not '{expect_task}' "
                              f"(set task={task}, or pass a checkpoint of task '{expect_task}')")
    try:
        module = builder(kind)(**payload["hparams"])
        module.load_state_dict(payload["state_dict"])
    except (TypeError, RuntimeError, KeyError) as err:
        raise CheckpointError(f"checkpoint {path} ('{kind}', format {payload.get('format', 1)}) does not match this "
                              f"code's '{kind}' model: {str(err)[:300]}") from None
    return module.to(map_location), payload


def _plain(tree):
    import json

    return json.loads(json.dumps(tree, sort_keys=True, default=str))


def copy_checkpoint(src: str | Path, dst: str | Path, extra: dict) -> None:
    """``src`` written to ``dst`` with ``extra`` merged into its extra (e.g. this run's sampling settings)."""
    payload = read_payload(src)
    payload["extra"] = payload.get("extra", {}) | extra
    atomic_save(payload, dst)
