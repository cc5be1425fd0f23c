"""What every metrics.json records of the code and processes that made it, and its atomic write.

Read when this module is first imported (a recipe imports it at its start): the git commit of the checkout and the
text of the project's source files (``source_hash.warm``). A run whose checkout changes under it (a commit in the
middle of a two-hour training) so records, and keys what it builds by, the code it loaded, and says the checkout
moved (``git_at_write``)."""
from __future__ import annotations

import json
import os
import subprocess
from pathlib import Path

import torch

from corde_rl.utils import distributed
from corde_rl.utils.cache import config_hash
from corde_rl.utils.source_hash import code_identity, warm

# the evaluation's own code (the artefacts' code is in their identities)
EVAL_SOURCES = ("corde_rl.evaluation.seeds", "corde_rl.evaluation.rollouts", "corde_rl.evaluation.rollout_routing",
                "corde_rl.policies.actor", "corde_rl.envs.transforms")


def git_commit(root: Path | None = None) -> dict | None:
    """{"commit", "dirty": uncommitted changes under corde_rl/, envs/, recipes/} of a git checkout, else None."""
    root = Path(root or Path(__file__).resolve().parents[2])
    try:
        commit = subprocess.run(["git", "rev-parse", "HEAD"], cwd=root, capture_output=True, text=True, timeout=10)
        if commit.returncode != 0:
            return None
        status = subprocess.run(["git", "status", "--porcelain", "--", "corde_rl", "envs", "recipes"], cwd=root,
                                capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    return {"commit": commit.stdout.strip(), "dirty": bool(status.stdout.strip())}


_GIT_AT_START = git_commit()  # when a recipe imports this module: its start
warm()


def git_at_start() -> dict | None:
    """``git_commit()`` as it was when this module was first imported."""
    return _GIT_AT_START


def run_record(builder=None, task=None) -> dict:
    """{"world_size", "threads", "code": {"source": one hash of the evaluation's and every artefact's code,
    "versions", "git"}, "artefacts": {kind: {fingerprint, source, stale}}, "stale_artefacts": [...]}."""
    task = task if task is not None else getattr(builder, "task", None)
    ident = code_identity(EVAL_SOURCES + ((type(task).__module__,) if task is not None else ()))
    artefacts = builder.artefact_report() if builder is not None else {}
    source = config_hash(ident["source"], {k: v["source"] for k, v in sorted(artefacts.items())})
    return {"world_size": distributed.current().world_size, "threads": torch.get_num_threads(),
            "code": {"source": source, "evaluation_source": ident["source"], "versions": ident["versions"],
                     "git": git_at_start()} | moved_checkout(),
            "artefacts": artefacts, "stale_artefacts": sorted(k for k, v in artefacts.items() if v["stale"])}


def moved_checkout() -> dict:
    """{"git_at_write": the commit now} where the checkout's commit or cleanliness changed since the start, else {}."""
    now = git_commit()
    if now == _GIT_AT_START:
        return {}
    print(f"NOTE: the checkout moved during this run ({_GIT_AT_START} at its start, {now} now): the record names "
          "the code it loaded at its start")
    return {"git_at_write": now}


def write_json(path: str | Path, data) -> Path:
    """JSON written through a temporary file: a reader never sees half of it."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.name}.tmp-{os.getpid()}")
    tmp.write_text(json.dumps(data, indent=2, default=str))
    os.replace(tmp, path)
    return path


def write_metrics(run_dir: str | Path, metrics: dict, builder=None, task=None) -> dict:
    """``run_dir/metrics.json`` = ``metrics`` + ``run_record`` (atomic); returns what was written."""
    out = metrics | run_record(builder, task)
    write_json(Path(run_dir) / "metrics.json", out)
    if out["stale_artefacts"]:
        print(f"NOTE: built from other code than this checkout's (reuse_stale): {out['stale_artefacts']}")
    return out

