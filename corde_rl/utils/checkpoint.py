"""Checkpoints: weights, the hyper-parameters that rebuild the module, and the run config."""
from pathlib import Path

import torch

from corde_rl.concepts.autocgp import AutoCGPEncoder
from corde_rl.concepts.himacon import HiMaConEncoder
from corde_rl.concepts.reference import OracleConcepts, UniformConcepts
from corde_rl.policies.corde import build_corde_policy
from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.policies.vdd import VDDPolicy

KINDS = {"diffusion_policy": DiffusionPolicy, "autocgp": AutoCGPEncoder, "himacon": HiMaConEncoder,
         "oracle": OracleConcepts, "none": UniformConcepts, "corde": build_corde_policy,
         "vdd": VDDPolicy}


def kind_of(module) -> str:
    for kind, cls in KINDS.items():
        if isinstance(cls, type) and type(module) is cls:
            return kind
    raise ValueError(f"no checkpoint kind for {type(module).__name__}; known: {sorted(KINDS)}")


def save_checkpoint(path: str | Path, module, kind: str, config: dict | None = None, extra: dict | None = None) -> None:
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_suffix(path.suffix + ".tmp")
    try:
        torch.save({"kind": kind, "hparams": module.hparams, "state_dict": module.state_dict(),
                    "config": config or {}, "extra": extra or {}}, tmp)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    tmp.replace(path)  # an older checkpoint at `path` survives any failure above


def load_checkpoint(path: str | Path, map_location="cpu"):
    """Returns (module, payload)."""
    path = Path(path)
    if not path.exists():
        raise FileNotFoundError(f"no checkpoint at {path}")
    payload = torch.load(path, map_location=map_location, weights_only=False)
    kind = payload.get("kind")
    if kind not in KINDS:
        raise ValueError(f"checkpoint {path} has kind '{kind}', expected one of {sorted(KINDS)}")
    module = KINDS[kind](**payload["hparams"])
    module.load_state_dict(payload["state_dict"])
    return module.to(map_location), payload


def copy_checkpoint(src: str | Path, dst: str | Path, extra: dict) -> None:
    """``src`` written to ``dst`` with ``extra`` merged into its extra (e.g. this run's sampling settings)."""
    payload = torch.load(src, map_location="cpu", weights_only=False)
    payload["extra"] = payload.get("extra", {}) | extra
    dst = Path(dst)
    tmp = dst.with_suffix(dst.suffix + ".tmp")
    torch.save(payload, tmp)
    tmp.replace(dst)
