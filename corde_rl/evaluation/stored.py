"""Evaluation summaries in the artefact store (kind ``evaluations``), keyed by what they measured: the policy's
artefact (its fingerprint), the task and its env settings, seeds, episodes, workers, sampling and device, and the
code that ran them (the evaluation, the policy's and the task's modules, hashed as artefacts' code is). A resumed
run, or another distillation beside the same teacher, reads the teacher's summary back instead of simulating it
again (on LIBERO half an hour a suite). Only summaries are kept: a run that draws pictures from its rollouts
evaluates live."""
from __future__ import annotations

import json
from pathlib import Path
from typing import Callable

from corde_rl.utils.cache import Artefact, cached
from corde_rl.utils.source_hash import code_identity

EVALUATION_SOURCES = ("corde_rl.evaluation.seeds",)
SUMMARY = "summary.json"


def stored_summary(evaluate: Callable[[], dict], *, cache_dir: str | Path, key: dict, code_roots: tuple[str, ...],
                   rebuild: bool = False) -> tuple[dict, Artefact]:
    """(``evaluate()``'s summary, its store entry): read back when an entry for ``key`` and this code exists
    (``rebuild``: evaluate anyway), else evaluated and stored."""
    def build(path: Path, resume: Path) -> None:
        (path / SUMMARY).write_text(json.dumps(evaluate(), indent=1, default=float))

    code = code_identity(EVALUATION_SOURCES + tuple(code_roots))
    entry = cached(cache_dir, "evaluations", config=key, build=build, code=code, rebuild=rebuild)
    return json.loads((entry.path / SUMMARY).read_text()), entry


def stored_evaluation(builder, policy, *, kind: str, sampling: dict | None = None) -> tuple[dict, dict]:
    """``builder.evaluate(policy, sampling)``'s summary for the artefact of ``kind`` the builder made ``policy``
    from (``teacher``, ``corde``, ...), through ``stored_summary``; and a record of the entry for metrics.json.
    ``retrain=[evaluations]`` (or ``all``) evaluates again."""
    if kind not in builder.fingerprints:
        raise ValueError(f"stored_evaluation: this builder made no {kind} (made: {sorted(builder.fingerprints)})")
    e, sampling = builder.config.eval, builder.eval_sampling() if sampling is None else sampling
    key = {"policy": {kind: builder.fingerprints[kind]}, "task": builder.task.name,
           "env": json.loads(json.dumps(dict(builder.config.get("env", {})), default=str)),
           "seeds": [int(s) for s in e.seeds], "n_episodes": int(e.n_episodes), "workers": int(e.workers),
           "backend": str(e.backend), "sampling": sampling, "device": builder.device.type}
    rebuild = bool({"evaluations", "all"} & builder.retrain)
    summary, entry = stored_summary(lambda: builder.evaluate(policy, sampling)[0], cache_dir=builder.cache_dir,
                                    key=key, code_roots=(type(policy).__module__, type(builder.task).__module__),
                                    rebuild=rebuild)
    return summary, {"fingerprint": entry.fingerprint, "reused": not entry.built}
