"""Builders shared by the recipes: one ``Builder`` per run makes (or reuses) every artefact.

    b = Builder(cfg, device=device, logger=logger)
    dataset = b.demos()            # the task's scripted demonstrations, cached
    teacher = b.teacher()          # keyed by its config and the demos' fingerprint
    encoder = b.concept_encoder()  # keyed by its config and the demos' fingerprint
    corde = b.corde()              # keyed by cfg.distill and the teacher's and encoder's fingerprints
    summary, per_seed, results = b.evaluate(corde, b.corde_sampling())

Each artefact is built once per fingerprint (``corde_rl.utils.cache.cached``); ``b.fingerprints``
holds those of this run.
"""
import hashlib
import json
import os
from pathlib import Path

import torch
from omegaconf import OmegaConf

from corde_rl.data.dataset import demos_to_tensordict, load_dataset, save_dataset
from corde_rl.data.replay import make_replay_buffer
from corde_rl.evaluation.demos import replay_demos
from corde_rl.evaluation.seeds import evaluate_over_seeds
from corde_rl.tasks import get_task
from corde_rl.utils import seed_everything
from corde_rl.utils import distributed
from corde_rl.utils.cache import cached
from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint
from corde_rl.utils.source_hash import code_identity
from corde_rl.utils.timing import timed_training

__all__ = ["Builder", "resolve_device", "make_task", "start_run"]

GROWTH_CONCERNS = ("posterior", "target", "loss", "mapping", "optim")  # DistillConfig concerns incremental growth keeps
# the modules whose code (and what they import) builds each kind; the builders' own text counts for all
KIND_SOURCES = {
    "demos": ("corde_rl.data.dataset", "corde_rl.evaluation.demos"),  # + the task's own module
    "teacher": ("corde_rl.training.teacher", "corde_rl.data.replay"),
    "concepts": ("corde_rl.concepts.training", "corde_rl.data.replay"),
    "corde": ("corde_rl.training.corde", "corde_rl.modules.pipeline", "corde_rl.modules.mapping_step",
              "corde_rl.objectives.corde", "corde_rl.objectives.corde_energy", "corde_rl.training.teacher_plans",
              "corde_rl.policies.corde", "corde_rl.policies.expansion", "corde_rl.data.replay"),
    "vdd": ("corde_rl.training.vdd", "corde_rl.policies.vdd", "corde_rl.data.replay"),
    "teacher_plans": ("corde_rl.training.teacher_plans", "corde_rl.data.replay"),
}
# the Builder methods that build each kind: with what they reach (and the module's own functions) they key it,
# the other kinds' methods do not (corde_rl.utils.source_hash.pruned_text)
KIND_BUILDERS = {"demos": ("demos",), "teacher": ("teacher",), "concepts": ("concept_encoder",),
                 "corde": ("corde", "grown_corde"), "vdd": ("vdd",), "teacher_plans": ("teacher_plans",)}
# the keying itself, which no kind's key reads as text: a kind's entry in the registries reaches its key as the
# files it hashes, and ``Builder.code`` computes the key (it shapes no artefact's bytes)
KEY_NEUTRAL = ("KIND_SOURCES", "KIND_BUILDERS", "code")


def resolve_device(name: str = "auto") -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def container(node) -> dict:
    return OmegaConf.to_container(node, resolve=True) if OmegaConf.is_config(node) else dict(node)


DEMO_SOURCE_KEYS = ("hdf5", "hdf5_obs_keys")  # where the demos come from: in the demos' own key only


def data_key(data) -> dict:
    """The ``DataConfig`` as artefacts downstream of the demos see it (the demos' source reaches them
    through the demos' fingerprint)."""
    return {k: v for k, v in data.to_dict().items() if k not in DEMO_SOURCE_KEYS}


def make_task(cfg):
    """The task named by ``cfg.task.name`` with every ``cfg.env.*`` setting."""
    return get_task(str(cfg.task.name), **container(cfg.get("env") or {}))


def start_run(cfg, experiment: str) -> tuple:
    """A recipe's opening: the config validated (before anything is built), every RNG seeded by
    ``cfg.seed``; returns (hydra run directory, device, logger)."""
    from hydra.core.hydra_config import HydraConfig

    from corde_rl.config import validate_config
    from corde_rl.utils.logging import make_logger

    hydra_cfg = HydraConfig.get()
    check_top_level_keys(cfg, recipe_keys(hydra_cfg))
    validate_config(cfg)
    device = resolve_device(cfg.device)
    strategy = distributed.init_distributed(device)
    if strategy.distributed and device.type == "cuda":
        device = torch.device(f"cuda:{int(os.environ.get('LOCAL_RANK', strategy.rank))}")
    run_dir = Path(hydra_cfg.runtime.output_dir)
    seed_everything(cfg.seed)
    logger = None
    if strategy.is_main:
        logger = make_logger(cfg.logger.backend, run_dir, experiment=experiment, project=cfg.logger.project,
                             wandb_mode=cfg.logger.get("mode"), config=container(cfg))
    return run_dir, device, logger


def recipe_keys(hydra_cfg) -> set[str]:
    """The top-level keys the running recipe's own yaml defines (its settings and its default groups)."""
    name = hydra_cfg.job.config_name
    for source in hydra_cfg.runtime.config_sources:
        if source.provider == "main" and source.schema == "file":
            path = Path(source.path.removeprefix("file://")) / f"{name}.yaml"
            if path.is_file():
                return yaml_keys(path)
    return set()


def yaml_keys(path: Path) -> set[str]:
    """A recipe yaml's top-level settings and the names of its default groups."""
    import yaml

    text = yaml.safe_load(Path(path).read_text()) or {}
    groups = {next(iter(d)) if isinstance(d, dict) else d for d in text.get("defaults", [])}
    return set(text) | {str(g).split("@")[0].lstrip("/") for g in groups}


def check_top_level_keys(cfg, own: set[str]) -> None:
    """Every top-level key is one the recipe, a config group or the shared run settings define: a typo
    (``+retrian=true``) stops the run, naming the key and the nearest known ones."""
    import dataclasses
    import difflib

    from corde_rl.config import GROUPS, ConfigError, RunConfig
    from corde_rl.config.validate import FREE_GROUPS

    if not own:
        return
    known = own | set(GROUPS) | set(FREE_GROUPS) | {f.name for f in dataclasses.fields(RunConfig)} | {"hydra"}
    for key in cfg.keys():
        if key not in known:
            near = difflib.get_close_matches(str(key), sorted(known), n=3)
            raise ConfigError(str(key), cfg.get(key), "not a setting of this recipe"
                              + (f"; did you mean {' or '.join(near)}?" if near else f"; known: {sorted(known)}"))


def distill_seed(cfg, group: str = "distill") -> int:
    """``<group>.seed``, or the run's ``seed`` when null (teacher and encoder always use ``seed``); ``cfg``:
    a recipe config or its validated ``Settings``."""
    settings = as_settings(cfg)
    own = settings[group].seed
    return settings.run.seed if own is None else own


def growth_steps(cfg) -> int:
    """Incremental experts' training steps: ``incremental.step_fraction`` of ``distill.steps`` (at least 1)."""
    settings = as_settings(cfg)
    return max(1, round(settings.incremental.step_fraction * settings.distill.steps))


def as_settings(cfg):
    from corde_rl.config import Settings, validate_config

    return cfg if isinstance(cfg, Settings) else validate_config(cfg)


class Builder:
    """Everything is built from ``self.config``, the run's validated ``Settings`` (one dataclass per group),
    never from the raw config."""

    def __init__(self, cfg, *, device="cpu", logger=None, progress: bool | None = None):
        self.config = as_settings(cfg)
        self.device, self.logger = torch.device(device), logger
        run = self.config.run
        self.progress = run.progress if progress is None else bool(progress)
        self.cache_dir = Path(run.cache_dir)
        self.task = get_task(str(self.config.task.get("name")), **self.config.get("env", {}))
        self.fingerprints: dict[str, str] = {}
        self.artefacts: dict = {}  # kind -> the Artefact this run used (its fingerprint, code, stale flag)
        self._made: dict = {}  # id(module) -> (module, kind, artefact) of the teachers / encoders made here
        self.demo_stats: dict = {}
        self._dataset = None
        self.strategy = distributed.current()
        self.resume, self.checkpoint_every, self.reuse_stale = run.resume, run.checkpoint_every, run.reuse_stale
        self.retrain = set(run.retrain)
        self.check_task_names()

    def check_task_names(self) -> None:
        """Sub-task names in the config (``distill.tasks``, ``incremental.new_tasks``) exist in the task:
        checked before anything is built."""
        for group, key in (("distill", "tasks"), ("incremental", "new_tasks")):
            names = getattr(self.config.get(group), key, None)
            if names is not None:
                try:
                    self.task_indices({str(n): 1.0 for n in names})
                except ValueError as err:
                    raise ValueError(f"{group}.{key}: {err}") from None

    def _own(self, module, kind: str):
        """A module passed back in must be one this builder made: its artefact keys what is built on it (the
        artefact it came from, not merely the last one of its kind)."""
        made = self._made.get(id(module))
        if made is None or made[0] is not module or made[1] != kind:
            raise ValueError(f"pass the {kind} this Builder made (b.{'teacher' if kind == 'teacher' else 'concept_encoder'}()"
                             f"), or none: its fingerprint keys the artefacts built on it")
        if isinstance(made[2], str):  # oracle / uniform concepts: named, not cached
            self.artefacts.pop(kind, None)
        else:
            self.artefacts[kind] = made[2]
        self.fingerprints[kind] = made[2] if isinstance(made[2], str) else made[2].fingerprint
        return module

    def _made_by(self, module, kind: str, artefact):
        self._made[id(module)] = (module, kind, artefact)
        return module

    def _record(self, artefact):
        self.fingerprints[artefact.kind] = artefact.fingerprint
        self.artefacts[artefact.kind] = artefact
        return artefact

    def code(self, kind: str) -> dict:
        """The code identity of ``kind`` (its source hash and package versions)."""
        roots = KIND_SOURCES[kind] + ((type(self.task).__module__,) if kind == "demos" else ())
        return code_identity(roots, shallow=(("corde_rl.builders", "Builder", KIND_BUILDERS[kind], KEY_NEUTRAL),))

    def _cached(self, kind: str, *, config, build, upstream=None, rebuild: bool = False, collective: bool = True):
        rebuild = rebuild or kind in self.retrain or "all" in self.retrain
        return cached(self.cache_dir, kind, config=config, build=build, upstream=upstream, rebuild=rebuild,
                      code=self.code(kind), reuse_stale=self.reuse_stale, collective=collective)

    def checkpoint_spec(self, resume_dir: Path, name: str, key: dict):
        """The training loop's periodic state in the artefact's resume directory (``resume=true`` continues it)."""
        from corde_rl.training.loop import CheckpointSpec

        return CheckpointSpec(Path(resume_dir) / f"{name}_state.pt", every=self.checkpoint_every, resume=self.resume,
                              config=json.loads(json.dumps(key, default=str)))

    def upstream(self, *kinds: str) -> dict:
        return {k: self.artefacts.get(k, self.fingerprints.get(k)) for k in kinds}

    def artefact_report(self) -> dict:
        """{kind: {fingerprint, source, stale}} of every artefact this run used (for metrics.json)."""
        return {k: a.summary() for k, a in self.artefacts.items()}

    # demonstrations
    def demos(self):
        """The task's demonstrations for ``cfg.data`` / ``cfg.task.demo`` (generated once, then reused), or
        those of the HDF5 file ``cfg.data.hdf5`` (keyed by its content)."""
        if self._dataset is not None:
            return self._dataset
        data, task = self.config.data, self.task
        if data.hdf5:
            return self._demos_from_hdf5(Path(data.hdf5), data.hdf5_obs_keys)
        demo = task.check_demo_settings(dict(self.config.task.get("demo") or {}))
        key = {"task": task.name, "env": task.settings, "scene": task.fingerprint(), "demo": demo,
               "n_demos": data.n_demos, "seed": data.seed}

        def build(path: Path, resume: Path) -> None:
            from tqdm.auto import tqdm

            with tqdm(total=key["n_demos"], desc="demos", disable=not self.progress) as bar:
                episodes = task.demonstrations(key["n_demos"], key["seed"], progress=bar, **demo)
            td = demos_to_tensordict(episodes)
            save_dataset(td, path / "data")
            stats = replay_demos(task, td) | dict(task.last_demo_stats)
            (path / "stats.json").write_text(json.dumps(stats, indent=2))

        return self._load_demos(self._cached("demos", config=key, build=build, collective=False))

    def _demos_from_hdf5(self, file: Path, obs_keys):
        keys = None if obs_keys is None else list(obs_keys)
        digest = hashlib.sha256()
        for part in sorted(file.glob("*.hdf5")) if file.is_dir() else [file]:  # a folder: LIBERO's per-task files
            digest.update(part.name.encode() + part.read_bytes())
        key = {"hdf5_sha256": digest.hexdigest(), "obs_keys": keys, "task": self.task.name}

        def build(path: Path, resume: Path) -> None:
            td = self.task.read_hdf5(file, keys)
            save_dataset(td, path / "data")
            stats = replay_demos(self.task, td, replay=False) | {"hdf5": str(file)}
            (path / "stats.json").write_text(json.dumps(stats, indent=2))

        return self._load_demos(self._cached("demos", config=key, build=build, collective=False))

    def _load_demos(self, artefact):
        art = self._record(artefact)
        self.demo_stats = json.loads((art.path / "stats.json").read_text()) | {"path": str(art.path / "data")}
        self._dataset = load_dataset(art.path / "data", self.task.obs_dim, self.task.action_dim)
        return self._dataset

    def replay_buffer(self, batch_size: int | None = None, task_weights: dict[str, float] | None = None, *,
                      shard: bool = True):
        """Windows of the demos; multi-task: every task equally likely, or by ``task_weights`` ({task name:
        mass}; tasks left out are never drawn). Under data parallelism (``shard``) each rank draws its share
        of the global ``batch_size``, which the world size must divide."""
        data = self.config.data
        size = int(batch_size or data.batch_size)
        world = self.strategy.world_size if shard else 1
        if size % world:
            raise ValueError(f"batch size {size} is not divisible by the {world} data-parallel ranks "
                             "(set data.batch_size / distill.batch_size / vdd.batch_size to a multiple)")
        return make_replay_buffer(self.demos(), n_obs_steps=data.n_obs_steps, horizon=data.horizon,
                                  batch_size=size // world,
                                  group_weights=None if task_weights is None else self.task_indices(task_weights))

    def task_indices(self, weights: dict[str, float]) -> dict[int, float]:
        """{task name: w} -> {the task's index in the demos' labels: w}, with a clear error for unknown names."""
        groups = self.task.groups
        if groups is None:
            raise ValueError(f"task '{self.task.name}' has no sub-tasks to choose from (got {sorted(weights)})")
        unknown = sorted(set(weights) - set(groups))
        if unknown:
            raise ValueError(f"unknown task names {unknown}; task '{self.task.name}' has {list(groups)}")
        return {groups.index(name): float(w) for name, w in weights.items()}

    # teacher
    def make_teacher(self):
        from corde_rl.policies.diffusion import DiffusionPolicy

        data, diffusion, task = self.config.data, self.config.diffusion, self.task
        return DiffusionPolicy(
            obs_dim=task.obs_dim, action_dim=task.action_dim, horizon=data.horizon, n_obs_steps=data.n_obs_steps,
            n_action_steps=data.n_action_steps, denoiser=self.config.model.to_dict(),
            num_diffusion_steps=diffusion.num_steps, schedule=diffusion.schedule,
            prediction_type=diffusion.prediction_type, clip_sample=diffusion.clip_sample)

    def teacher(self, retrain: bool = False):
        """The teacher for data / model / diffusion / optim / seed, trained once on these demos."""
        from corde_rl.training.teacher import train_diffusion_policy

        config, dataset = self.config, self.demos()
        key = {k: config[k].to_dict() for k in ("model", "diffusion", "optim")} | {"data": data_key(config.data),
                                                                                  "seed": config.run.seed}

        def build(path: Path, resume: Path) -> None:
            seed_everything(config.run.seed)
            policy = self.make_teacher()
            policy.set_normalizers(dataset["observation"], dataset["action"])
            teacher = train_diffusion_policy(policy.to(self.device), self.replay_buffer(), device=self.device,
                                             logger=self.logger, progress=self.progress,
                                             checkpoint=self.checkpoint_spec(resume, "teacher", key),
                                             **config.optim.to_dict())
            save_checkpoint(path / "teacher.pt", teacher, kind="diffusion_policy", config=key, task=self.task.name)

        art = self._record(self._cached("teacher", config=key, build=build, rebuild=retrain,
                                        upstream=self.upstream("demos")))
        self.teacher_path = art.path / "teacher.pt"
        teacher = load_checkpoint(self.teacher_path, map_location=self.device, expect_kind="diffusion_policy",
                                  expect_task=self.task.name, expect_config=key)[0].eval()
        return self._made_by(teacher, "teacher", art)

    # concept encoder
    def concept_encoder(self):
        """The frozen concept encoder for ``cfg.concepts`` (learnt ones trained once on the demos, label-free)."""
        from corde_rl.concepts.reference import UniformConcepts
        from corde_rl.concepts.training import train_autocgp, train_himacon

        config, c = self.config, self.config.concepts
        if c.kind == "oracle":
            encoder = self.task.oracle_concepts()
            if encoder is None:
                raise ValueError(f"concepts.kind=oracle: task '{self.task.name}' has no oracle phases")
            if c.n_concepts != encoder.n_concepts:
                raise ValueError(f"concepts.n_concepts={c.n_concepts}: the oracle of task '{self.task.name}' "
                                 f"has {encoder.n_concepts} phases")
            self.fingerprints["concepts"] = f"oracle-{self.task.name}-{encoder.n_concepts}"
            self.artefacts.pop("concepts", None)
            return self._made_by(encoder.to(self.device), "concepts", self.fingerprints["concepts"])
        if c.kind == "none":
            self.fingerprints["concepts"] = f"none-{c.n_concepts}"
            self.artefacts.pop("concepts", None)
            return self._made_by(UniformConcepts(c.n_concepts).to(self.device), "concepts",
                                 self.fingerprints["concepts"])
        dataset = self.demos()
        key = {"data": data_key(config.data), "concepts": c.own_settings(), "seed": config.run.seed}

        def build(path: Path, resume: Path) -> None:
            seed_everything(config.run.seed)
            common = dict(n_obs_steps=config.data.n_obs_steps, n_concepts=c.n_concepts, steps=c.steps, lr=c.lr,
                          d_model=c.d_model, device=self.device, progress=self.progress, logger=self.logger,
                          blind_tail=self.task_id_tail() if c.task_blind else 0,
                          checkpoint=self.checkpoint_spec(resume, "concepts", key))
            buffer = self.replay_buffer(shard=False)  # replicated on every rank (corde_rl.concepts.training)
            if c.kind == "autocgp":
                encoder = train_autocgp(dataset, buffer, horizon=config.data.horizon, goal_offset=c.goal_offset,
                                        **common)
            else:
                encoder = train_himacon(dataset, buffer, horizons=c.horizons, modalities=c.modalities,
                                        d_concept=c.d_concept, coherence=c.coherence, seed=config.run.seed, **common)
            save_checkpoint(path / "encoder.pt", encoder, kind=c.kind, config=key, task=self.task.name)

        art = self._record(self._cached("concepts", config=key, build=build, upstream=self.upstream("demos")))
        encoder = load_checkpoint(art.path / "encoder.pt", map_location=self.device, expect_kind=c.kind,
                                  expect_task=self.task.name, expect_config=key)[0].eval().requires_grad_(False)
        return self._made_by(encoder, "concepts", art)

    def task_id_tail(self) -> int:
        """The observation dims a task-blind concept encoder leaves out: the task's one-hot."""
        tail = self.task.task_id_dims
        if tail == 0:
            raise ValueError(f"concepts.task_blind=true: task '{self.task.name}' has no task id in its observation")
        return tail

    # CoRDE
    def distill_config(self, distill=None):
        """``cfg.distill`` (or ``distill``) as the validated ``DistillConfig``: what every CoRDE piece is built from."""
        from corde_rl.config.schema import DistillConfig

        d = self.config.distill if distill is None else distill
        return d if isinstance(d, DistillConfig) else DistillConfig.from_mapping(container(d), "distill")

    def corde_policy(self, teacher, encoder, distill=None):
        """An undistilled CoRDE policy for ``cfg.distill`` (or ``distill``) on ``teacher``'s trunk (seeded by the
        distill seed)."""
        from corde_rl.modules.concept_prior import ConceptPriorNet
        from corde_rl.nets.lora_experts import LoRAExperts
        from corde_rl.nets.router import RouterNet
        from corde_rl.policies.corde import CoRDEPolicy

        d = self.distill_config(distill)
        seed = self.distill_seed(d)
        seed_everything(seed)  # LoRA A, the router and the batches: the distillation's own seed
        init = d.part("mapping_init")
        prior = ConceptPriorNet(encoder, n_concepts=self.config.concepts.n_concepts, n_experts=d.n_experts,
                                mapping_init=init["mapping_init"], init_noise=init["mapping_init_noise"],
                                generator=torch.Generator().manual_seed(seed), init_peak=init["mapping_init_peak"])
        experts = LoRAExperts(teacher.denoiser, **d.part("lora"))
        router = RouterNet(obs_dim=teacher.obs_dim, n_obs_steps=teacher.n_obs_steps, n_experts=d.n_experts,
                           hidden=d.router_hidden)
        return CoRDEPolicy(teacher=teacher, experts=experts, concept_prior=prior, router=router, beta=d.beta,
                           top_k=d.top_k, merged=d.top_k == 1).to(self.device)

    def corde_pipeline(self, policy, distill=None):
        from corde_rl.modules.pipeline import make_corde_energy_pipeline, make_corde_pipeline

        d = self.distill_config(distill)
        if d.objective == "energy":
            posterior = {k: v for k, v in d.part("posterior").items() if k != "score_evidence"}
            return make_corde_energy_pipeline(policy, **posterior, samples=d.energy_samples,
                                              warm_start=d.replan_start, fresh_start=d.fresh_start,
                                              evidence=d.energy_evidence)
        return make_corde_pipeline(policy, **d.part("posterior"), **d.part("target"))

    def corde(self, teacher=None, encoder=None, retrain: bool = False, distill=None):
        """CoRDE distilled with ``cfg.distill`` (or ``distill``), keyed by the fields the schema marks as shaping
        it (``DistillConfig.cache_key``: not the inference-only ones)."""

        teacher = self.teacher() if teacher is None else self._own(teacher, "teacher")
        encoder = self.concept_encoder() if encoder is None else self._own(encoder, "concepts")
        d = self.distill_config(distill)
        key = d.cache_key() | {"seed": self.distill_seed(d), "n_concepts": self.config.concepts.n_concepts}
        key |= self.energy_scheme_key(d)
        weights = None if d.tasks is None else {name: 1.0 for name in d.tasks}
        bank = self.teacher_plans(teacher, d, key["seed"], weights) if d.objective == "energy" else None

        def build(path: Path, resume: Path) -> None:
            policy = self.corde_policy(teacher, encoder, d)
            self._distil_and_save(policy, teacher, d, path, key=key, steps=d.steps, task_weights=weights,
                                  mapping_warmup=d.mapping_warmup, resume=resume, bank=bank)

        kinds = ("teacher", "concepts") + (("teacher_plans",) if bank is not None else ())
        art = self._record(self._cached("corde", config=key, build=build, rebuild=retrain,
                                        upstream=self.upstream(*kinds)))
        self.corde_path = art.path / "corde.pt"
        return self._load_corde(self.corde_path, d, key)

    def _distil_and_save(self, policy, teacher, d, path: Path, *, key: dict, steps: int, task_weights,
                         mapping_warmup: int, resume: Path, frozen_experts: int = 0, bank=None) -> None:
        """Trains ``policy`` with the losses, P_CE hook and optimiser settings of ``d`` (timed into
        ``training.json``; ``bank``: the teacher's plans of ``distill.objective=energy``), then writes ``corde.pt``."""
        from corde_rl.modules.mapping_step import MappingUpdate
        from corde_rl.objectives.corde import CoRDELoss
        from corde_rl.training.corde import train_corde

        hook = MappingUpdate(policy.prior, alpha=d.mapping_alpha, eta=d.mapping_eta, warmup=mapping_warmup)
        buffer, hooks = self.replay_buffer(d.batch_size, task_weights), [hook]
        if d.objective == "energy":  # the teacher's own plans, banked; scored by the energy score
            from corde_rl.objectives.corde_energy import CoRDEEnergyLoss

            from corde_rl.training.teacher_plans import BankBatches

            loss, buffer = CoRDEEnergyLoss(), BankBatches(bank, d.batch_size // self.strategy.world_size)
        else:
            loss = CoRDELoss(d.data_weight, d.loss_weighting, teacher.schedule, d.router_target)
        if d.onpolicy_fraction > 0:  # the student's own warm replans in every batch, from onpolicy_start on
            from corde_rl.training.on_policy import OnPolicyReplans

            buffer = OnPolicyReplans(policy, self.task, buffer=buffer, fraction=d.onpolicy_fraction, start=d.onpolicy_start,
                                     every=d.onpolicy_every, episodes=d.onpolicy_episodes, device=self.device,
                                     sampling=self.eval_sampling(d.sampling().given()), seed=key["seed"],
                                     **(self.onpolicy_plan_rows(teacher, d, key["seed"]) if d.objective == "energy" else {}))
            hooks.append(buffer)
        with timed_training(path, steps=steps):
            train_corde(self.corde_pipeline(policy, d), loss, policy=policy, buffer=buffer, steps=steps,
                        lr_experts=d.lr_experts, lr_router=d.lr_router, cosine_lr=d.cosine_lr,
                        hooks=hooks, logger=self.logger, device=self.device, progress=self.progress,
                        frozen_experts=frozen_experts, checkpoint=self.checkpoint_spec(resume, "corde", key))
        if d.fuse_steps:  # the exact routing rule distilled into one small net for the one-call planner
            from corde_rl.training.fuse_routing import FUSION_RECORD, fuse_routing
            from corde_rl.utils.run_record import write_json

            write_json(path / FUSION_RECORD, fuse_routing(policy, self.replay_buffer(256, task_weights),
                                                          steps=d.fuse_steps, progress=self.progress))
        save_checkpoint(path / "corde.pt", policy, kind="corde", config=key, extra={"eval": d.sampling().given()},
                        task=self.task.name)

    def routing_batch(self, teacher, windows: int, distill=None):
        """``windows`` demonstration windows as the distillation's E-step reads them (for its routing diagnostics):
        the windows themselves, or, with ``distill.objective=energy``, the first rows of its teacher-plan bank."""
        d = self.distill_config(distill)
        if d.objective != "energy":
            return self.replay_buffer(windows).sample().to(self.device)
        weights = None if d.tasks is None else {name: 1.0 for name in d.tasks}
        return self.teacher_plans(teacher, d, self.distill_seed(d), weights)[:windows]

    def energy_scheme_key(self, d) -> dict:
        """With ``distill.objective=energy``: the teacher's scheme its targets are drawn by."""
        if d.objective != "energy":
            return {}
        return {"energy_scheme": self.teacher_scheme()}  # its settings: DistillConfig.cache_key / GROWTH_CONCERNS

    def teacher_scheme(self) -> dict:
        """The settings of the teacher's ``eval`` scheme its plans are drawn by (the energy objective's targets)."""
        from corde_rl.training.teacher_plans import SCHEME_KEYS

        return {k: v for k, v in self.eval_sampling().items() if k in SCHEME_KEYS}

    def onpolicy_plan_rows(self, teacher, d, seed: int) -> dict:
        """``OnPolicyReplans``' settings for the energy objective: each collected replan becomes a plan input with
        the teacher's plans from it, as a bank row."""
        from corde_rl.training.teacher_plans import BANK_KEYS, replan_rows, with_teacher_plans

        def convert(rows, collection: int):
            inputs = replan_rows(teacher, rows.to(self.device), shift=d.replan_shift)
            return with_teacher_plans(teacher, inputs, samples=d.energy_targets, scheme=self.teacher_scheme(),
                                      seed=seed + 7919 * (collection + 1), progress=False)

        return {"convert": convert, "row_keys": BANK_KEYS}

    def teacher_plans(self, teacher, d, seed: int, task_weights=None):
        """The bank of ``distill.objective=energy``: ``distill.energy_bank`` demonstration windows as plan inputs, each
        with ``distill.energy_targets`` plans of the teacher at its own ``eval`` scheme. An artefact of its own, so
        every distillation of one seed and bank shape (CoRDE, evidence-only, the ablations) learns from the same plans."""
        from corde_rl.training.teacher_plans import BANK_FILE, teacher_plan_bank

        shape = {"rows": d.energy_bank, "samples": d.energy_targets, "fresh_fraction": d.fresh_fraction,
                 "replan_shift": d.replan_shift, "replan_lead": d.replan_lead}
        key = shape | {"scheme": self.teacher_scheme(), "seed": seed, "data": data_key(self.config.data),
                       "tasks": task_weights}

        def build(path: Path, resume: Path) -> None:
            demos = self.replay_buffer(d.batch_size, task_weights, shard=False)
            torch.manual_seed(seed)  # the windows drawn
            bank = teacher_plan_bank(teacher, demos, **shape, scheme=key["scheme"], seed=seed, progress=self.progress)
            torch.save(bank.cpu(), path / BANK_FILE)

        art = self._record(self._cached("teacher_plans", config=key, build=build,
                                        upstream=self.upstream("demos", "teacher")))
        return torch.load(art.path / BANK_FILE, weights_only=False).to(self.device)

    def _load_corde(self, path: Path, d, key: dict | None = None):
        from corde_rl.policies.corde import CoRDEPolicy

        saved = load_checkpoint(path, map_location=self.device, expect_kind="corde", expect_task=self.task.name,
                                expect_config=key)[0]
        return CoRDEPolicy(teacher=saved.teacher, experts=saved.experts, concept_prior=saved.concept_prior,
                           router=saved.router, beta=d.beta, top_k=d.top_k,  # this run's, checked
                           merged=d.top_k == 1,  # a fused router learnt another beta's rule: dropped
                           fused_router=saved.fused_router if d.beta == saved.beta else None).eval()

    def grown_corde(self, base, *, base_fingerprint: str, teacher, encoder, old_tasks, retrain: bool = False):
        """``cfg.incremental.new_experts`` experts grown on ``base`` (a CoRDE distilled on ``old_tasks``) for
        ``cfg.incremental.new_tasks``, its experts frozen: the router, the new experts and P_CE learn from
        batches with ``new_share`` new-task windows (the rest replays the old tasks' demos), the E-step
        over all experts. Returns (artefact, policy)."""
        from corde_rl.policies.expansion import add_experts

        d, inc = self.distill_config(), self.config.incremental
        new_tasks = list(inc.new_tasks)
        share = inc.new_share
        weights = {t: share / len(new_tasks) for t in new_tasks} | (
            {t: (1.0 - share) / len(old_tasks) for t in old_tasks} if share < 1.0 else {})
        seed = self.distill_seed(d)
        steps = growth_steps(self.config)
        # the growth keeps the base's E-step, targets, loss, P_CE update and optimiser, with its own budget
        concerns = GROWTH_CONCERNS + (("energy",) if d.objective == "energy" else ())
        shared = {k: v for concern in concerns for k, v in d.part(concern).items() if k != "steps"}
        key = {"incremental": {k: v for k, v in inc.to_dict().items() if k != "retrain_all" and v is not None},
               "steps": steps, "old_tasks": list(old_tasks), "seed": seed} | shared | self.energy_scheme_key(d)
        bank = self.teacher_plans(teacher, d, seed, weights) if d.objective == "energy" else None

        def build(path: Path, resume: Path) -> None:
            seed_everything(seed)
            policy = add_experts(base, inc.new_experts, new_mass=inc.new_mass, new_peak=inc.new_peak,
                                 generator=torch.Generator().manual_seed(seed)).to(self.device).train()
            self._distil_and_save(policy, teacher, d, path, key=key, steps=steps, task_weights=weights,
                                  mapping_warmup=inc.mapping_warmup, frozen_experts=base.experts.n_experts,
                                  resume=resume, bank=bank)

        upstream = self.upstream("teacher", "concepts") | {"base": base_fingerprint}
        art = self._cached("corde", config=key, build=build, rebuild=retrain, upstream=upstream)
        return art, self._load_corde(art.path / "corde.pt", d, key)

    def distill_seed(self, d=None) -> int:
        """The distillation's seed (``distill.seed``, or the run's when null)."""
        d = self.config.distill if d is None else d
        return self.config.run.seed if d.seed is None else d.seed

    def corde_sampling(self) -> dict:
        """CoRDE's own inference settings from ``distill`` (what a corde.pt carries in ``extra.eval``; a null
        key leaves ``eval.*``'s value)."""
        return self.config.distill.sampling().given()

    # VDD
    def vdd(self, teacher=None, retrain: bool = False):
        """VDD distilled from the teacher with ``cfg.vdd`` (``vdd.gate`` is inference-only)."""
        from corde_rl.policies.vdd import VDDPolicy
        from corde_rl.training.vdd import train_vdd

        teacher = self.teacher() if teacher is None else self._own(teacher, "teacher")
        v = self.config.vdd
        key = v.cache_key() | {"seed": distill_seed(self.config, "vdd")}

        def build(path: Path, resume: Path) -> None:
            seed_everything(key["seed"])
            policy = VDDPolicy.from_teacher(teacher, v.gate, v.backbone, **v.net_settings()).to(self.device)
            train_vdd(policy, teacher, buffer=self.replay_buffer(v.batch_size), steps=v.steps, lr=v.lr,
                      lr_gate=v.lr_gate, expert_steps=v.expert_steps, t_range=v.t_range, n_samples=v.n_samples,
                      cosine_lr=v.cosine_lr, logger=self.logger, device=self.device, progress=self.progress,
                      checkpoint=self.checkpoint_spec(resume, "vdd", key))
            save_checkpoint(path / "vdd.pt", policy, kind="vdd", config=key, task=self.task.name)

        art = self._record(self._cached("vdd", config=key, build=build, rebuild=retrain,
                                        upstream=self.upstream("teacher")))
        self.vdd_path = art.path / "vdd.pt"
        policy = load_checkpoint(self.vdd_path, map_location=self.device, expect_kind="vdd",
                                 expect_task=self.task.name, expect_config=key)[0]
        policy.gate = v.gate
        return policy.eval()

    # evaluation
    def eval_sampling(self, overrides: dict | None = None) -> dict:
        """The teacher's sampling from ``eval`` (``overrides``: e.g. ``corde_sampling()``, non-null keys win)."""
        return self.config.eval.sampling().merge(overrides).to_dict()

    def evaluate(self, policy, sampling: dict | None = None):
        """``policy`` on every seed of ``eval``: (summary, per-seed metrics, results)."""
        e = self.config.eval
        sampling = self.eval_sampling() if sampling is None else sampling
        return evaluate_over_seeds(policy, self.task, seeds=list(e.seeds), n_episodes=e.n_episodes,
                                   device=self.device, progress=self.progress, workers=e.workers,
                                   backend=e.backend, **sampling)
