"""One dataclass per recipe config group (recipes/config/<group>/*.yaml): the yaml keys, their
defaults (the groups' default choices; distill: corde.yaml) and the values each one allows."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from pathlib import Path
from typing import ClassVar

import torch

from corde_rl.config.base import Config, ConfigError, at_least, fraction, join, need, one_of, to_plain, unit_interval
from corde_rl.diffusion.samplers import SAMPLERS
from corde_rl.diffusion.schedule import PREDICTION_TYPES

# the choices of the modules that read these keys, named here so that importing the schema stays light
# (tests/config/test_config.py checks they match the modules' own)
SCHEDULES = ("cosine", "linear")  # NoiseSchedule(kind=...)
BACKENDS = ("csv", "wandb", "tensorboard")  # corde_rl.utils.logging.BACKENDS
WANDB_MODES = ("online", "offline", "disabled")
CONCEPT_KINDS = ("autocgp", "himacon", "oracle", "none")  # Builder.concept_encoder
LEARNT_CONCEPTS = ("autocgp", "himacon")
LAMBDA_MODES = ("confidence", "fixed")  # PosteriorNet.LAMBDA_MODES
LOSS_WEIGHTINGS = ("uniform", "truncated_snr")  # CoRDELoss.WEIGHTINGS
ROUTER_TARGETS = ("responsibility", "score")  # CoRDELoss.ROUTER_TARGETS
MAPPING_INITS = ("uniform", "identity", "assignment")  # ConceptPriorNet(mapping_init=...)
FRESH_TARGETS = ("fresh_start", "pure_noise")  # make_corde_pipeline(fresh_target=...)
OBJECTIVES = ("score", "energy")  # distill.objective: CoRDELoss on epsilons, CoRDEEnergyLoss on plans
ENERGY_EVIDENCE = ("score", "distance")  # corde_rl.modules.energy_steps.EVIDENCE_MEASURES
VDD_GATES = ("sample", "argmax")  # VDDPolicy.GATES
VDD_BACKBONES = ("own", "trunk")  # VDDPolicy.BACKBONES
EVAL_BACKENDS = ("multiprocess", "ray")  # corde_rl.evaluation.parallel.BACKENDS
# corde_rl.utils.cache.ARTEFACT_VERSIONS
ARTEFACT_KINDS = ("demos", "teacher", "concepts", "corde", "vdd", "evaluations", "teacher_plans")
MODEL_KINDS = {  # denoiser kind -> its settings and their defaults (DiffusionTransformer, MLPDenoiser)
    "transformer": {"d_model": 64, "n_layers": 2, "n_heads": 4, "mlp_mult": 4},
    "mlp": {"hidden": 256, "n_layers": 4},
}
CONCEPT_SETTINGS = {  # concepts.kind -> the settings it reads (recipes/config/concepts/<kind>.yaml)
    "autocgp": ("kind", "n_concepts", "steps", "goal_offset", "lr", "d_model", "task_blind"),
    "himacon": ("kind", "n_concepts", "steps", "lr", "d_model", "d_concept", "horizons", "modalities", "coherence",
                "task_blind"),
    "oracle": ("kind", "n_concepts"),
    "none": ("kind", "n_concepts"),
}
VDD_NET_SETTINGS = {  # vdd.backbone -> the vdd.net settings it reads (recipes/config/vdd/{default,trunk}.yaml)
    "own": ("n_experts", "d_model", "n_layers", "n_heads", "gate_hidden", "min_std", "init_std", "init_bias_std"),
    "trunk": ("n_experts", "rank", "alpha", "lora_mlp", "gate_hidden", "min_std", "init_std", "start"),
}
ENCODER_HEADS = 4  # the learnt concept encoders' attention heads (HistoryTransformer's default)


def of(concern: str, default, *, key: bool = True, factory=None):
    """A field of ``concern`` (the module it configures); ``key=False``: it does not shape what is trained
    (inference-only settings), so it stays out of the artefact's cache key."""
    meta = {"concern": concern, "key": key}
    return field(default_factory=factory, metadata=meta) if factory else field(default=default, metadata=meta)


def positive(cfg: Config, *names: str) -> None:
    """Each of ``names`` an integer >= 1."""
    for name in names:
        at_least(cfg, name, low=1)


def in_unit(cfg: Config, name: str) -> None:
    value = getattr(cfg, name)
    need(cfg, name, 0.0 <= value <= 1.0, "must be a number in [0, 1]")


@dataclass(frozen=True, kw_only=True)
class RunConfig(Config):
    """The top-level keys every recipe shares."""

    seed: int = 0
    device: str = "auto"
    cache_dir: str = "cache"
    progress: bool = True
    resume: bool = False  # continue a killed build from its training checkpoint
    checkpoint_every: int = 500  # training steps between checkpoints (0: none)
    reuse_stale: bool = False  # reuse a cached artefact built by other code (flagged in every report)
    retrain: tuple[str, ...] = ()  # artefact kinds to build anew even when cached: [teacher, corde], or [all]
    diagnostic_windows: int = 4096  # training windows the distilling recipes' routing diagnostics are computed on

    def check(self) -> None:
        at_least(self, "seed", low=0)
        at_least(self, "checkpoint_every", low=0)
        at_least(self, "diagnostic_windows", low=1)
        need(self, "retrain", set(self.retrain) <= set(ARTEFACT_KINDS) | {"all"},
             f"must list artefact kinds to rebuild, from {list(ARTEFACT_KINDS)} (or [all]), e.g. retrain=[teacher]")
        need(self, "device", is_device(self.device), "must be auto or a torch device (cpu, cuda, cuda:1, mps, ...)")
        need(self, "cache_dir", bool(self.cache_dir), "must be a non-empty path")


def is_device(name: str) -> bool:
    if name == "auto":
        return True
    try:
        torch.device(name)
    except (RuntimeError, ValueError):
        return False
    return True


@dataclass(frozen=True, kw_only=True)
class DataConfig(Config):
    GROUP: ClassVar[str] = "data"

    n_demos: int = 480
    seed: int = 0
    n_obs_steps: int = 2
    horizon: int = 16
    n_action_steps: int = 4
    batch_size: int = 256
    hdf5: str | None = None
    hdf5_obs_keys: tuple[str, ...] | None = None

    def check(self) -> None:
        positive(self, "n_demos", "n_obs_steps", "horizon", "batch_size")
        if self.hdf5 is not None:
            need(self, "hdf5", Path(self.hdf5).exists(), "must be the path of an existing HDF5 file, or of a folder of "
                 "LIBERO's per-task files (null: scripted demos)")
        at_least(self, "seed", low=0)
        need(self, "n_action_steps", 1 <= self.n_action_steps <= self.horizon,
             f"must be an integer in [1, data.horizon={self.horizon}]")


@dataclass(frozen=True, kw_only=True)
class ModelConfig(Config):
    """The denoiser: ``kind`` and that kind's settings (``params``; the yaml keeps them beside ``kind``)."""

    GROUP: ClassVar[str] = "model"

    kind: str = "transformer"
    params: dict | None = None  # None: the kind's defaults

    def __post_init__(self) -> None:
        super().__post_init__()
        object.__setattr__(self, "params", {**MODEL_KINDS[self.kind], **(self.params or {})})
        known = ", ".join(sorted(self.known_keys({"kind": self.kind})))
        for name, value in self.params.items():
            key = self.key(name)
            if name not in MODEL_KINDS[self.kind]:
                raise ConfigError(key, value, f"not a setting of model.kind={self.kind}; known: [{known}]")
            if isinstance(value, bool) or not isinstance(value, int) or value < 1:
                raise ConfigError(key, value, "must be an integer >= 1")
        if self.kind == "transformer" and self.params["d_model"] % self.params["n_heads"]:
            raise ConfigError(self.key("d_model"), self.params["d_model"],
                              f"must be a multiple of model.n_heads={self.params['n_heads']}")

    def check(self) -> None:
        one_of(self, "kind", MODEL_KINDS)

    @classmethod
    def known_keys(cls, mapping) -> list[str]:
        kinds = [mapping["kind"]] if mapping.get("kind") in MODEL_KINDS else MODEL_KINDS
        return ["kind", *dict.fromkeys(name for kind in kinds for name in MODEL_KINDS[kind])]

    @classmethod
    def build(cls, mapping: dict) -> ModelConfig:
        if "kind" not in mapping:
            raise ConfigError(join(cls.GROUP, "kind"), None, f"must be given: one of {sorted(MODEL_KINDS)}")
        rest = {k: v for k, v in mapping.items() if k != "kind"}
        return cls(kind=mapping["kind"], params=rest)

    def to_dict(self) -> dict:
        return {"kind": self.kind, **self.params}


@dataclass(frozen=True, kw_only=True)
class DiffusionConfig(Config):
    GROUP: ClassVar[str] = "diffusion"

    num_steps: int = 64
    schedule: str = "cosine"
    prediction_type: str = "epsilon"
    clip_sample: float = 1.0

    def check(self) -> None:
        positive(self, "num_steps")
        one_of(self, "schedule", SCHEDULES)
        one_of(self, "prediction_type", PREDICTION_TYPES)
        at_least(self, "clip_sample", low=0, strict=True)

    def start_step(self, fraction: float) -> int:
        """The step a chain starts at for a fraction of the schedule (DiffusionPolicy.start_step)."""
        return max(0, min(self.num_steps - 1, round(fraction * self.num_steps) - 1))


@dataclass(frozen=True, kw_only=True)
class OptimConfig(Config):
    GROUP: ClassVar[str] = "optim"

    steps: int = 12000
    lr: float = 1.0e-3
    weight_decay: float = 1.0e-4
    warmup: int = 300
    ema_decay: float = 0.999
    grad_clip: float = 1.0
    log_every: int = 100

    def check(self) -> None:
        positive(self, "steps", "log_every")
        at_least(self, "lr", low=0, strict=True)
        at_least(self, "weight_decay", low=0)
        at_least(self, "warmup", low=0)
        need(self, "ema_decay", 0.0 <= self.ema_decay < 1.0, "must be a number in [0, 1)")
        at_least(self, "grad_clip", low=0, strict=True)


@dataclass(frozen=True, kw_only=True)
class ConceptsConfig(Config):
    """Every kind's settings in one (budget=smoke sets ``concepts.steps`` whatever the kind; a kind
    ignores the others' settings). Defaults: autocgp.yaml, the himacon-only ones himacon.yaml."""

    GROUP: ClassVar[str] = "concepts"

    kind: str = "autocgp"
    n_concepts: int = 8
    steps: int = 2000
    goal_offset: int = 20
    lr: float = 1.0e-3
    d_model: int = 64
    d_concept: int = 16
    horizons: tuple[int, ...] = (5, 10, 20)
    modalities: tuple[tuple[int, int], ...] = ((0, 2), (2, 4))
    coherence: float = 0.5
    task_blind: bool = False  # the encoder does not see the observation's task id tail (Task.task_id_dims)

    def check(self) -> None:
        one_of(self, "kind", CONCEPT_KINDS)
        low = 2 if self.kind in LEARNT_CONCEPTS else 1
        need(self, "n_concepts", self.n_concepts >= low, f"must be an integer >= {low} for concepts.kind={self.kind}")
        positive(self, "steps", "goal_offset", "d_concept")
        at_least(self, "lr", low=0, strict=True)
        need(self, "d_model", self.d_model >= 1 and self.d_model % ENCODER_HEADS == 0,
             f"must be a positive multiple of {ENCODER_HEADS} (the encoder's attention heads)")
        need(self, "horizons", bool(self.horizons) and min(self.horizons) >= 1,
             "must be a non-empty list of integers >= 1")
        spans = sorted(self.modalities)
        need(self, "modalities", bool(spans) and all(0 <= lo < hi for lo, hi in spans)
             and all(a[1] <= b[0] for a, b in zip(spans, spans[1:])),
             "must be a non-empty list of disjoint state ranges [low, high) with 0 <= low < high")
        need(self, "coherence", -1.0 <= self.coherence <= 1.0, "must be a cosine in [-1, 1]")

    def own_settings(self) -> dict:
        """The settings this kind reads (its yaml's keys: what keys its encoder), not the other kinds'."""
        return {name: to_plain(getattr(self, name)) for name in CONCEPT_SETTINGS[self.kind]}


@dataclass(frozen=True, kw_only=True)
class SamplingConfig(Config):
    """One planning scheme for evaluation (what ``make_eval_actor`` takes): ``eval.*`` for every policy, a
    CoRDE's own ``distill.eval.*`` over it. Null: not set at this level (``merge`` keeps the one below)."""

    GROUP: ClassVar[str] = "sampling"

    nfe: int | None = None
    fresh_nfe: int | None = None
    sampler: str | None = None
    fresh_start: float | None = None
    warm_start: float | None = None
    refine_start: float | None = None
    n_action_steps: int | None = None
    noise_persistence: float | None = None

    def check(self) -> None:
        at_least(self, "nfe", low=1, null="the chain's full length")
        at_least(self, "fresh_nfe", low=1, null="not set")
        need(self, "sampler", self.sampler is None or self.sampler in SAMPLERS, f"must be one of {sorted(SAMPLERS)}")
        for name in ("fresh_start", "warm_start", "refine_start"):
            fraction(self, name, null="not set")
        at_least(self, "n_action_steps", low=1, null="not set")
        unit_interval(self, "noise_persistence", null="not set")

    def merge(self, over: SamplingConfig | dict | None) -> SamplingConfig:
        """This scheme with every non-null setting of ``over`` in its place."""
        if over is None:
            return self
        over = over if isinstance(over, SamplingConfig) else SamplingConfig.from_mapping(over)
        return dataclasses.replace(self, **over.given())

    def given(self) -> dict:
        """The settings set at this level (a CoRDE checkpoint's ``extra.eval``)."""
        return {k: v for k, v in self.to_dict().items() if v is not None}


@dataclass(frozen=True, kw_only=True)
class EvalConfig(Config):
    GROUP: ClassVar[str] = "eval"

    n_episodes: int = 480
    seeds: tuple[int, ...] = (0, 1, 2)
    nfe: int | None = 64
    fresh_nfe: int | None = None
    sampler: str = "ancestral"
    plot: bool = True
    warm_start: float | None = 0.3
    n_action_steps: int | None = None
    fresh_start: float | None = None
    refine_start: float | None = None
    noise_persistence: float | None = None
    workers: int = 1
    backend: str = "multiprocess"

    def check(self) -> None:
        positive(self, "n_episodes", "workers")
        one_of(self, "backend", EVAL_BACKENDS)
        need(self, "workers", self.n_episodes % self.workers == 0,
             f"must divide eval.n_episodes={self.n_episodes} (each worker process runs an equal block of episodes)")
        need(self, "seeds", bool(self.seeds) and min(self.seeds) >= 0, "must be a non-empty list of integers >= 0")
        at_least(self, "nfe", low=1, null="the schedule's full chain")
        at_least(self, "fresh_nfe", low=1, null="eval.nfe")
        one_of(self, "sampler", SAMPLERS)
        fraction(self, "warm_start", null="every plan from noise")
        at_least(self, "n_action_steps", low=1, null="data.n_action_steps")
        fraction(self, "fresh_start", null="the last step")
        fraction(self, "refine_start", null="no refinement")
        unit_interval(self, "noise_persistence", null="every plan draws its own noise")

    def sampling(self) -> SamplingConfig:
        """The scheme every policy is evaluated at unless it brings its own."""
        return SamplingConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(SamplingConfig)})


@dataclass(frozen=True, kw_only=True)
class DistillEvalConfig(Config):
    """CoRDE's own sampling; null entries fall back to ``eval.*`` (the recipe merges the two)."""

    GROUP: ClassVar[str] = "distill.eval"

    nfe: int = 1
    fresh_nfe: int | None = None
    sampler: str = "ddim"
    n_action_steps: int | None = 1
    refine_start: float | None = None
    warm_start: float | None = 0.2
    noise_persistence: float | None = None
    nfe_sweep: tuple[int, ...] = ()

    def check(self) -> None:
        positive(self, "nfe")
        at_least(self, "fresh_nfe", low=1, null="eval.fresh_nfe")
        one_of(self, "sampler", SAMPLERS)
        at_least(self, "n_action_steps", low=1, null="eval.n_action_steps")
        fraction(self, "warm_start", null="eval.warm_start")
        fraction(self, "refine_start", null="eval.refine_start")
        unit_interval(self, "noise_persistence", null="eval.noise_persistence")
        need(self, "nfe_sweep", min(self.nfe_sweep, default=1) >= 1, "every entry must be an integer >= 1")

    def sampling(self, fresh_start: float) -> SamplingConfig:
        """CoRDE's own scheme (its plans start at ``fresh_start``, the level it was distilled for)."""
        own = {f.name: getattr(self, f.name) for f in dataclasses.fields(SamplingConfig) if hasattr(self, f.name)}
        return SamplingConfig(**own, fresh_start=fresh_start)


@dataclass(frozen=True, kw_only=True)
class DistillConfig(Config):
    GROUP: ClassVar[str] = "distill"

    seed: int | None = of("seed", None, key=False)  # the run's seed when null; keyed as the resolved seed
    n_experts: int = of("lora", 8)
    rank: int = of("lora", 3)
    alpha: float = of("lora", 8.0)
    lora_mlp: bool = of("lora", False)
    init_b_std: float = of("lora", 0.0)
    router_hidden: int = of("router", 128)
    lambda_max: float = of("posterior", 4.0)
    lambda_mode: str = of("posterior", "confidence")
    evidence_temperature: float = of("posterior", 0.1)
    relative_evidence: bool = of("posterior", True)
    score_evidence: bool = of("posterior", False)
    steps: int = of("optim", 2000)
    batch_size: int = of("optim", 64)
    lr_experts: float = of("optim", 3.0e-3)
    lr_router: float = of("optim", 1.0e-3)
    cosine_lr: bool = of("optim", True)
    data_weight: float = of("loss", 0.0)
    router_target: str = of("loss", "responsibility")
    loss_weighting: str = of("loss", "truncated_snr")
    target_steps: int = of("target", 16)
    fresh_start: float = of("target", 0.8)
    fresh_fraction: float = of("target", 0.5)
    fresh_target: str = of("target", "pure_noise")
    replan_fraction: float = of("target", 0.0)
    replan_start: float = of("target", 0.2)
    replan_shift: int = of("target", 4)
    replan_lead: int | tuple[int, int] | None = of("target", None)  # keyed only when set
    objective: str = of("energy", "score")  # score: match the teacher's epsilon / ODE endpoint; energy: its plans
    energy_samples: int = of("energy", 4)    # the student's one-call plans per bank row (m, >= 2)
    energy_targets: int = of("energy", 8)    # the teacher's plans per bank row (n)
    energy_bank: int = of("energy", 8192)    # bank rows (demonstration windows turned into plan inputs)
    energy_evidence: str = of("energy", "score")  # the E-step's measure: each expert's energy score, or distance
    onpolicy_fraction: float = of("onpolicy", 0.0)
    onpolicy_start: int = of("onpolicy", 1000)
    onpolicy_every: int = of("onpolicy", 250)
    onpolicy_episodes: int = of("onpolicy", 96)
    fuse_steps: int = of("fuse", 0)  # > 0: a fused router distilled from the exact rule after training (one-call plans)
    mapping_init: str = of("mapping_init", "assignment")
    mapping_init_peak: float = of("mapping_init", 0.5)
    mapping_init_noise: float = of("mapping_init", 0.0)
    mapping_warmup: int = of("mapping_init", 500)
    mapping_alpha: float = of("mapping", 0.1)
    mapping_eta: float = of("mapping", 0.05)
    beta: float = of("inference", 1.0, key=False)
    top_k: int = of("inference", 1, key=False)
    tasks: tuple[str, ...] | None = of("data", None)  # multi-task: distil on these tasks' demos only (null: all)
    eval: DistillEvalConfig = of("inference", None, key=False, factory=DistillEvalConfig)

    def part(self, concern: str) -> dict:
        """The settings of one concern (lora, router, posterior, optim, loss, target, onpolicy, mapping_init, mapping,
        inference, data) as plain values: what the module of that concern is built from."""
        return {f.name: to_plain(getattr(self, f.name)) for f in dataclasses.fields(self)
                if f.metadata.get("concern") == concern}

    def sampling(self) -> SamplingConfig:
        """CoRDE's own planning scheme (``distill.eval``, from the fresh start it was distilled for)."""
        return self.eval.sampling(self.fresh_start)

    def cache_key(self) -> dict:
        """What shapes a distilled CoRDE (every field the schema marks as keyed; ``tasks`` and ``fuse_steps`` only
        when set)."""
        return {f.name: to_plain(getattr(self, f.name)) for f in dataclasses.fields(self)
                if f.metadata.get("key", True) and not (f.name == "tasks" and self.tasks is None)
                and not (f.name == "fuse_steps" and self.fuse_steps == 0)
                and not (f.name == "replan_lead" and self.replan_lead is None)  # unset: the keys of before
                and not (f.metadata.get("concern") == "energy" and self.objective == "score")}

    def check(self) -> None:
        at_least(self, "seed", low=0, null="the run's seed")
        need(self, "tasks", self.tasks is None or (len(self.tasks) > 0 and len(set(self.tasks)) == len(self.tasks)),
             "must be null or a non-empty list of distinct task names")
        positive(self, "n_experts", "rank", "router_hidden", "steps", "batch_size", "target_steps")
        for name in ("alpha", "evidence_temperature", "lr_experts", "lr_router"):
            at_least(self, name, low=0, strict=True)
        for name in ("init_b_std", "lambda_max", "data_weight", "mapping_init_noise", "mapping_warmup",
                     "mapping_alpha", "beta"):
            at_least(self, name, low=0)
        one_of(self, "lambda_mode", LAMBDA_MODES)
        need(self, "score_evidence", not (self.score_evidence and self.relative_evidence),
             "needs distill.relative_evidence=false (relative errors are scale-free)")
        one_of(self, "router_target", ROUTER_TARGETS)
        one_of(self, "loss_weighting", LOSS_WEIGHTINGS)
        one_of(self, "mapping_init", MAPPING_INITS)
        fraction(self, "fresh_start")
        in_unit(self, "fresh_fraction")
        one_of(self, "fresh_target", FRESH_TARGETS)
        in_unit(self, "replan_fraction")
        need(self, "replan_fraction", self.fresh_fraction + self.replan_fraction <= 1.0,
             f"+ distill.fresh_fraction={self.fresh_fraction} must be <= 1 (shares of one batch)")
        fraction(self, "replan_start")
        positive(self, "replan_shift", "onpolicy_every", "onpolicy_episodes")
        lead = self.replan_lead
        need(self, "replan_lead", lead is None or (
            (isinstance(lead, int) and 0 <= lead <= self.replan_shift) or
            (isinstance(lead, tuple) and len(lead) == 2 and all(isinstance(v, int) for v in lead)
             and 0 <= lead[0] <= lead[1] <= self.replan_shift)),
             f"must be null, an int or a [low, high] pair in [0, distill.replan_shift={self.replan_shift}]")
        at_least(self, "fuse_steps", low=0)
        need(self, "fuse_steps", self.fuse_steps == 0 or self.top_k == 1,
             f"needs distill.top_k=1 (the fused router serves the one-call planner), got top_k={self.top_k}")
        one_of(self, "objective", OBJECTIVES)
        need(self, "energy_samples", self.energy_samples >= 2, "must be an integer >= 2 (the energy score's spread term)")
        need(self, "energy_targets", self.energy_targets >= 2, "must be an integer >= 2 (the energy distance's spread term)")
        positive(self, "energy_bank")
        one_of(self, "energy_evidence", ENERGY_EVIDENCE)
        if self.objective == "energy":
            need(self, "router_target", self.router_target == "responsibility",
                 "must be responsibility with distill.objective=energy")
        in_unit(self, "onpolicy_fraction")
        at_least(self, "onpolicy_start", low=0)
        need(self, "onpolicy_start", self.onpolicy_fraction == 0 or self.onpolicy_start < self.steps,
             f"must be below distill.steps={self.steps} (no on-policy rows would be used)")
        need(self, "onpolicy_fraction", self.onpolicy_fraction == 0 or self.eval.warm_start is not None,
             "needs warm-started replans (distill.eval.warm_start): the rows are the student's warm replans")
        need(self, "fresh_target", self.fresh_target == "fresh_start" or self.target_steps > 1,
             "=pure_noise needs distill.target_steps > 1 (the teacher's chain from noise)")
        in_unit(self, "mapping_eta")
        k = self.n_experts
        if self.mapping_init == "assignment":
            need(self, "mapping_init_peak", k == 1 or 1.0 / k < self.mapping_init_peak <= 1.0,
                 f"must be a number in (1/K, 1] = ({1.0 / k:.3f}, 1] (K = distill.n_experts={k}; 1/K is uniform)")
        else:
            fraction(self, "mapping_init_peak")
        need(self, "top_k", 1 <= self.top_k <= k, f"must be an integer in [1, distill.n_experts={k}]")


@dataclass(frozen=True, kw_only=True)
class IncrementalConfig(Config):
    """Incremental experts: a base CoRDE on the old tasks, then K' experts grown for ``new_tasks``."""

    GROUP: ClassVar[str] = "incremental"

    new_tasks: tuple[str | int, ...] = ()  # names or indices (distill_incremental resolves indices to names)
    base_experts: int = 6
    new_experts: int = 2
    step_fraction: float = 0.3
    new_share: float = 0.5
    new_mass: float | None = None
    new_peak: float = 0.8
    mapping_warmup: int = 150
    retrain_all: bool = True

    def check(self) -> None:
        need(self, "new_tasks", len(self.new_tasks) > 0 and len(set(self.new_tasks)) == len(self.new_tasks),
             "must be a non-empty list of distinct task names or indices (the tasks the new experts are for)")
        positive(self, "base_experts", "new_experts")
        need(self, "step_fraction", 0.0 < self.step_fraction <= 1.0, "must be a number in (0, 1] (of distill.steps)")
        need(self, "new_share", 0.0 < self.new_share <= 1.0, "must be a number in (0, 1] (1: no replay of old tasks)")
        need(self, "new_mass", self.new_mass is None or 0.0 < self.new_mass < 1.0,
             "must be null (K' / (K + K')) or a number in (0, 1)")
        need(self, "new_peak", self.new_experts == 1 or 1.0 / self.new_experts < self.new_peak <= 1.0,
             f"must be a number in (1/K', 1] (K' = incremental.new_experts={self.new_experts})")
        at_least(self, "mapping_warmup", low=0)


@dataclass(frozen=True, kw_only=True)
class LoggerConfig(Config):
    GROUP: ClassVar[str] = "logger"

    backend: str = "csv"
    project: str = "corde_rl"
    mode: str | None = None  # wandb only (null: wandb's own default)

    def check(self) -> None:
        one_of(self, "backend", BACKENDS)
        need(self, "project", bool(self.project), "must be a non-empty name")
        need(self, "mode", self.mode is None or self.mode in WANDB_MODES,
             f"must be null or one of {sorted(WANDB_MODES)}")


@dataclass(frozen=True, kw_only=True)
class VDDNetConfig(Config):
    GROUP: ClassVar[str] = "vdd.net"

    n_experts: int = 8
    d_model: int = 64       # own backbone only (vdd/default.yaml)
    n_layers: int = 2
    n_heads: int = 4
    gate_hidden: int = 128
    min_std: float = 1.0e-3
    init_std: float = 0.3
    init_bias_std: float = 0.5
    rank: int = 3           # the teacher's trunk only (vdd/trunk.yaml): LoRA as distill/corde.yaml
    alpha: float = 8.0
    lora_mlp: bool = False
    start: float = 0.8      # the level each component's one-call plan starts from

    def check(self) -> None:
        positive(self, "n_experts", "d_model", "n_layers", "n_heads", "gate_hidden", "rank")
        need(self, "start", 0 < self.start <= 1, "must be a fraction in (0, 1]")
        need(self, "d_model", self.d_model % self.n_heads == 0, f"must be a multiple of vdd.net.n_heads={self.n_heads}")
        at_least(self, "min_std", low=0, strict=True)
        need(self, "init_std", self.init_std > self.min_std, f"must be a number > vdd.net.min_std={self.min_std}")
        at_least(self, "init_bias_std", low=0)


@dataclass(frozen=True, kw_only=True)
class VDDConfig(Config):
    GROUP: ClassVar[str] = "vdd"

    seed: int | None = None
    steps: int = 2000
    expert_steps: int = 2
    batch_size: int = 64
    lr: float = 1.0e-3
    lr_gate: float = 1.0e-3
    cosine_lr: bool = True
    t_range: tuple[int, int] = (1, 9)
    n_samples: int = 2
    gate: str = "sample"
    backbone: str = "own"   # trunk: the mixture on the teacher's frozen trunk (vdd/trunk.yaml)
    net: VDDNetConfig = field(default_factory=VDDNetConfig)

    def check(self) -> None:
        at_least(self, "seed", low=0, null="the run's seed")
        positive(self, "steps", "expert_steps", "batch_size", "n_samples")
        at_least(self, "lr", low=0, strict=True)
        at_least(self, "lr_gate", low=0, strict=True)
        low, high = self.t_range
        need(self, "t_range", 0 <= low < high, "must be diffusion steps [low, high) with 0 <= low < high")
        one_of(self, "gate", VDD_GATES)
        one_of(self, "backbone", VDD_BACKBONES)

    def net_settings(self) -> dict:
        """The ``net`` settings this backbone reads (what ``VDDPolicy.from_teacher`` takes)."""
        return {name: to_plain(getattr(self.net, name)) for name in VDD_NET_SETTINGS[self.backbone]}

    def cache_key(self) -> dict:
        """What shapes a distilled VDD: every setting but the inference-only gate and the seed (keyed as resolved)."""
        return {k: v for k, v in self.to_dict().items() if k not in ("gate", "seed")} | {"net": self.net_settings()}
