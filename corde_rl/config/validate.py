"""``validate_config``: a whole recipe config checked at the start of a run, group by group and across
groups. A check across groups runs only where the other group's key was given (budget=smoke, say,
adds a partial ``data`` to evaluate.yaml, whose defaults say nothing of the checkpoint's horizon)."""
from __future__ import annotations

import dataclasses
from collections.abc import Mapping

from omegaconf import DictConfig

from corde_rl.config.base import Config, ConfigError, join, plain, resolved
from corde_rl.config.schema import (ConceptsConfig, DataConfig, DiffusionConfig, DistillConfig, EvalConfig,
                                    IncrementalConfig, LoggerConfig, ModelConfig, OptimConfig, RunConfig, VDDConfig)

GROUPS: dict[str, type[Config]] = {
    "data": DataConfig, "model": ModelConfig, "diffusion": DiffusionConfig, "optim": OptimConfig,
    "concepts": ConceptsConfig, "distill": DistillConfig, "eval": EvalConfig, "logger": LoggerConfig,
    "vdd": VDDConfig, "incremental": IncrementalConfig,
}
FREE_GROUPS = ("task", "env")  # the task layer checks these; here only their shape and task.name


class Settings(dict):
    """``validate_config``'s result: {"run": RunConfig, group: its dataclass, "task" / "env": dict}, each
    also an attribute (``settings.data.horizon``); a group the recipe's config lacks is a clear error."""

    def __getattr__(self, name: str):
        try:
            return self[name]
        except KeyError:
            raise AttributeError(f"this recipe's config has no '{name}' group (it has {sorted(self)})") from None


def validate_config(cfg: Mapping | DictConfig) -> Settings:
    """Checks every known group present in ``cfg`` (absent ones are skipped, unknown top-level keys
    ignored) and the settings that must agree across groups; raises ``ConfigError`` naming the key.
    Returns the ``Settings`` the run is built from."""
    if not isinstance(cfg, (Mapping, DictConfig)):
        raise ConfigError("config", type(cfg).__name__, "must be a mapping (a dict or DictConfig)")
    top = [f.name for f in dataclasses.fields(RunConfig)]
    out = Settings(run=RunConfig.from_mapping({k: _get(cfg, k) for k in top if k in cfg}, ""))
    given: set[str] = set()
    for name in cfg.keys():
        if name in GROUPS:
            mapping = _get(cfg, name)
            out[name] = GROUPS[name].from_mapping(mapping, name)
            given |= _keys(mapping, name)
        elif name in FREE_GROUPS:
            out[name] = _free_group(_get(cfg, name), name)
    check_across(out, given)
    return out


def _get(cfg, name: str):
    return resolved(cfg, name, name) if isinstance(cfg, DictConfig) else plain(cfg[name], name)


def _keys(mapping, prefix: str) -> set[str]:
    """The dotted keys given in ``mapping`` (nested mappings included)."""
    if not isinstance(mapping, Mapping):
        return set()
    keys = {join(prefix, k) for k in mapping}
    for k, v in mapping.items():
        keys |= _keys(v, join(prefix, k))
    return keys


def _free_group(mapping, name: str) -> dict:
    if mapping is None:
        return {}
    if not isinstance(mapping, Mapping):
        raise ConfigError(name, mapping, "must be a mapping")
    if name == "task" and "name" in mapping and not isinstance(mapping["name"], str):
        raise ConfigError("task.name", mapping["name"], "must be a string (a registered task's name)")
    return dict(mapping)


def check_across(groups: dict[str, object], given: set[str]) -> None:
    """The checks that need two groups (``given``: the dotted keys the config gave)."""
    data, diffusion, concepts = groups.get("data"), groups.get("diffusion"), groups.get("concepts")
    ev, distill, vdd = groups.get("eval"), groups.get("distill"), groups.get("vdd")

    if data is not None and "data.horizon" in given:
        chunks = [(ev, "data.n_action_steps")] if ev is not None else []
        chunks += [(distill.eval, "eval.n_action_steps")] if distill is not None else []
        for cfg, fallback in chunks:
            n = cfg.n_action_steps
            if n is not None and n > data.horizon:
                raise ConfigError(cfg.key("n_action_steps"), n, f"must be an integer in [1, data.horizon="
                                                                 f"{data.horizon}] (null: {fallback})")

    if diffusion is not None and "diffusion.num_steps" in given:
        steps = diffusion.num_steps
        if ev is not None and ev.nfe is not None:
            fresh = None if ev.fresh_start is None else ("eval.fresh_start", ev.fresh_start)
            _check_nfe(ev, "nfe", ev.nfe, diffusion, fresh)
        if ev is not None and ev.fresh_nfe is not None:
            _check_nfe(ev, "fresh_nfe", ev.fresh_nfe, diffusion,
                       None if ev.fresh_start is None else ("eval.fresh_start", ev.fresh_start))
        if distill is not None:
            start = ("distill.fresh_start", distill.fresh_start)
            _check_nfe(distill.eval, "nfe", distill.eval.nfe, diffusion, start)
            if distill.eval.fresh_nfe is not None:
                _check_nfe(distill.eval, "fresh_nfe", distill.eval.fresh_nfe, diffusion, start)
            for i, nfe in enumerate(distill.eval.nfe_sweep):
                _check_nfe(distill.eval, f"nfe_sweep[{i}]", nfe, diffusion, start)
        if vdd is not None and vdd.t_range[1] > steps:
            raise ConfigError("vdd.t_range", list(vdd.t_range), f"the high end must be <= diffusion.num_steps={steps}")

    if (distill is not None and ev is not None and distill.objective == "energy" and distill.fresh_fraction < 1
            and ev.warm_start is None):
        raise ConfigError("distill.objective", "energy",
                          f"its replan rows (1 - distill.fresh_fraction={distill.fresh_fraction}) are the teacher's warm "
                          "replans, but eval.warm_start is null: set it, or distill.fresh_fraction=1")
    if (distill is not None and concepts is not None and distill.mapping_init == "identity"
            and "concepts.n_concepts" in given and concepts.n_concepts != distill.n_experts):
        raise ConfigError("distill.mapping_init", "identity",
                          f"needs concepts.n_concepts={concepts.n_concepts} == distill.n_experts={distill.n_experts} "
                          "(concept c -> expert c)")


def _check_nfe(cfg: Config, name: str, nfe: int, diffusion: DiffusionConfig, start) -> None:
    """``nfe`` steps fit the schedule, and the chain from ``start`` = (its key, the fraction) when given."""
    key, steps = cfg.key(name), diffusion.num_steps
    if start is None and nfe > steps:
        raise ConfigError(key, nfe, f"must be an integer in [1, diffusion.num_steps={steps}]")
    if start is not None:
        step = diffusion.start_step(start[1])
        if nfe > step + 1:
            raise ConfigError(key, nfe, f"must be an integer in [1, {step + 1}]: only {step + 1} steps remain below "
                                        f"{start[0]}={start[1]} (the chain starts at step {step} of "
                                        f"diffusion.num_steps={steps})")
