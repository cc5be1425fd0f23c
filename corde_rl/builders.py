"""Builders shared by the recipes: device, demonstrations, policies, replay buffers, evaluation."""
import json
import shutil
from pathlib import Path

import numpy as np
import torch
from tqdm.auto import tqdm

from corde_envs.avoiding import N_MODES, AvoidingDemonstrator, AvoidingTask, DemoConfig
from corde_envs.avoiding.model import avoiding_xml
from corde_rl.data.dataset import demos_to_tensordict, load_dataset, save_dataset
from corde_rl.data.replay import make_replay_buffer
from corde_rl.metrics.entropy import task_entropy
from corde_rl.metrics.rollouts import evaluate_avoiding
from corde_rl.policies.diffusion import DiffusionPolicy
from corde_rl.utils import seed_everything
from corde_rl.utils.cache import cache_path

__all__ = ["resolve_device", "get_demos", "make_teacher", "make_replay_buffer", "evaluate_over_seeds",
           "summarise"]


def resolve_device(name: str = "auto") -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def start_run(cfg, experiment: str) -> tuple:
    """A recipe's opening: (hydra run directory, device, logger), with every RNG seeded by ``cfg.seed``."""
    from hydra.core.hydra_config import HydraConfig
    from omegaconf import OmegaConf

    from corde_rl.utils.logging import make_logger

    run_dir = Path(HydraConfig.get().runtime.output_dir)
    seed_everything(cfg.seed)
    logger = make_logger(cfg.logger.backend, run_dir, experiment, cfg.logger.project, cfg.logger.get("mode"),
                         OmegaConf.to_container(cfg, resolve=True))
    return run_dir, resolve_device(cfg.device), logger


def demo_config(data_cfg) -> DemoConfig:
    mode_probs = data_cfg.get("mode_probs")
    return DemoConfig(n_demos=int(data_cfg["n_demos"]), seed=int(data_cfg["seed"]),
                      mode_probs=list(mode_probs) if mode_probs is not None else None)


def get_demos(data_cfg, cache_dir: str | Path, progress: bool = True) -> tuple:
    """The demo dataset for ``data_cfg`` (generated once, then read from the cache) and its stats."""
    cfg = demo_config(data_cfg)
    # the scene (physics, geometry) is part of the key: demos replayed in another scene are stale
    path = cache_path(cache_dir, "demos", vars(cfg), avoiding_xml())
    data_path, stats_path = path / "data", path / "stats.json"
    if not stats_path.exists():
        shutil.rmtree(path, ignore_errors=True)  # an interrupted earlier write, never a finished one
        with tqdm(total=cfg.n_demos, desc="demos", disable=not progress) as bar:
            demos = AvoidingDemonstrator(cfg).generate(progress=bar)
        td = demos_to_tensordict(demos)
        path.mkdir(parents=True, exist_ok=True)
        save_dataset(td, data_path)
        lengths = [len(d["action"]) for d in demos]
        success, modes = replay_demos(td)
        stats = {"n_demos": len(demos), "n_steps": int(td.batch_size[0]), "modes_present": len(set(modes[success].tolist())),
                 "demo_mode_entropy": task_entropy(modes[success], N_MODES),
                 "demo_success_rate": float(success.mean()),
                 "demo_mode_matches_label": float((modes == np.array([d["mode"] for d in demos])).mean()),
                 "demo_length_min": min(lengths), "demo_length_max": max(lengths),
                 "demo_length_mean": float(np.mean(lengths)), "path": str(data_path)}
        stats_path.write_text(json.dumps(stats, indent=2))
    stats = json.loads(stats_path.read_text())
    return load_dataset(data_path, AvoidingTask.obs_dim, AvoidingTask.action_dim), stats


def replay_demos(dataset) -> tuple[np.ndarray, np.ndarray]:
    """Replays every episode's actions in a fresh task: (success [E], 9-bit mode [E])."""
    episode = dataset["episode"].numpy()
    starts = np.flatnonzero(np.r_[True, episode[1:] != episode[:-1]])
    ends = np.r_[starts[1:], len(episode)]
    actions = dataset["action"].numpy()
    task = AvoidingTask(len(starts))
    task.reset()
    success = np.zeros(len(starts), dtype=bool)
    done = np.zeros(len(starts), dtype=bool)
    for t in range(int((ends - starts).max())):
        step = np.stack([actions[min(s + t, e - 1)] for s, e in zip(starts, ends)])
        res = task.step(step)
        success |= res.success & ~done
        done |= res.success | res.collision | res.truncated
    return success, task.modes.modes()


def make_teacher(cfg, obs_dim: int, action_dim: int) -> DiffusionPolicy:
    return DiffusionPolicy(
        obs_dim=obs_dim, action_dim=action_dim, horizon=int(cfg.data.horizon),
        n_obs_steps=int(cfg.data.n_obs_steps), n_action_steps=int(cfg.data.n_action_steps),
        denoiser=dict(cfg.model), num_diffusion_steps=int(cfg.diffusion.num_steps),
        schedule=cfg.diffusion.schedule, prediction_type=cfg.diffusion.prediction_type,
        clip_sample=float(cfg.diffusion.clip_sample),
    )


def get_teacher(cfg, dataset, cache_dir, device, logger=None, progress: bool = True, retrain: bool = False) -> tuple:
    """The teacher for this data / model / diffusion / optim config: trained once, then cached
    (``retrain`` trains and overwrites anyway). Returns (teacher, checkpoint path, trained now)."""
    from omegaconf import OmegaConf

    from corde_rl.training import train_diffusion_policy
    from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint

    parts = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("data", "model", "diffusion", "optim")}
    path = cache_path(cache_dir, "teacher", parts, cfg.seed, avoiding_xml()) / "teacher.pt"
    if path.exists() and not retrain:
        teacher, _ = load_checkpoint(path, map_location=device)
        return teacher, path, False
    policy = make_teacher(cfg, AvoidingTask.obs_dim, AvoidingTask.action_dim)
    policy.set_normalizers(dataset["observation"], dataset["action"])
    buffer = make_replay_buffer(dataset, cfg.data.n_obs_steps, cfg.data.horizon, cfg.data.batch_size)
    teacher = train_diffusion_policy(policy.to(device), buffer, device=device, logger=logger, progress=progress,
                                     **cfg.optim)
    save_checkpoint(path, teacher, "diffusion_policy", parts)
    return teacher, path, True


def corde_pipeline(d, teacher: DiffusionPolicy, policy):
    """The distillation step (one TensorDictSequential) over a CoRDE policy's parts, from ``cfg.distill``."""
    from corde_rl.modules.pipeline import make_corde_pipeline

    fresh_step = teacher.start_step(float(d.fresh_start), "distill.fresh_start")
    return make_corde_pipeline(teacher, policy.prior, policy.experts, policy.router, float(d.lambda_max),
                               float(d.evidence_temperature), (0, fresh_step + 1), int(d.target_steps), fresh_step,
                               float(d.fresh_fraction), bool(d.relative_evidence), str(d.lambda_mode))


# inference-only settings and the seed (keyed on its own) are not part of a distilled CoRDE's cache
# key; settings added later are left out at their neutral value, so earlier entries stay valid
CORDE_KEY_EXCLUDED = ("beta", "top_k", "eval", "seed")
CORDE_KEY_NEUTRAL = {"lambda_mode": "confidence", "router_target": "responsibility"}


def distill_seed(cfg, group: str = "distill") -> int:
    """The distillation's seed: ``<group>.seed``, or the run's ``seed`` when that is null (the teacher and
    the concept encoder always use ``seed``, so distillation seeds can vary over one teacher)."""
    own = cfg[group].get("seed")
    return int(cfg.seed if own is None else own)


def get_corde(cfg, teacher: DiffusionPolicy, encoder, buffer, cache_dir, device, logger=None,
              progress: bool = True, retrain: bool = False) -> tuple:
    """CoRDE distilled from ``teacher`` with ``cfg.distill``: trained once, then cached by the configs
    that shape it (inference-only settings excluded). Returns (policy, checkpoint path, trained now)."""
    from omegaconf import OmegaConf

    from corde_rl.distill import train_corde
    from corde_rl.modules.concept_prior import ConceptPriorNet
    from corde_rl.nets.lora_experts import LoRAExperts
    from corde_rl.nets.router import RouterNet
    from corde_rl.objectives.corde import CoRDELoss
    from corde_rl.policies.corde import CoRDEPolicy
    from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint

    d = cfg.distill
    seed = distill_seed(cfg)
    parts = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("data", "model", "diffusion", "optim", "concepts")}
    parts["distill"] = {k: v for k, v in OmegaConf.to_container(d, resolve=True).items()
                        if k not in CORDE_KEY_EXCLUDED and CORDE_KEY_NEUTRAL.get(k, object()) != v}
    path = cache_path(cache_dir, "corde", parts, seed, avoiding_xml()) / "corde.pt"
    merged = int(d.top_k) == 1
    if path.exists() and not retrain:
        cached, _ = load_checkpoint(path, map_location=device)
        policy = CoRDEPolicy(cached.teacher, cached.experts, cached.router, cached.prior, float(d.beta), int(d.top_k),
                             merged)  # this run's inference settings, checked like any new policy
        return policy.eval(), path, False
    seed_everything(seed)  # LoRA A, the router and the batches: the distillation's own seed
    generator = torch.Generator().manual_seed(seed)
    prior = ConceptPriorNet(encoder, int(cfg.concepts.n_concepts), int(d.n_experts), str(d.mapping_init),
                            float(d.mapping_init_noise), generator, float(d.mapping_init_peak))
    experts = LoRAExperts(teacher.denoiser, int(d.n_experts), int(d.rank), float(d.alpha), bool(d.lora_mlp),
                          float(d.init_b_std))
    router = RouterNet(teacher.obs_dim, teacher.n_obs_steps, int(d.n_experts), int(d.router_hidden))
    policy = CoRDEPolicy(teacher, experts, router, prior, float(d.beta), int(d.top_k), merged).to(device)
    loss = CoRDELoss(float(d.data_weight), str(d.loss_weighting), teacher.schedule, str(d.router_target))
    train_corde(corde_pipeline(d, teacher, policy), loss, prior, experts, router, buffer,
                int(d.steps), float(d.lr_experts), float(d.lr_router), float(d.mapping_alpha), float(d.mapping_eta),
                int(d.mapping_warmup), logger=logger, device=device, progress=progress,
                cosine_lr=bool(d.cosine_lr))
    save_checkpoint(path, policy, "corde", parts, {"eval": corde_sampling(d)})
    return policy.eval(), path, True


def corde_sampling(d) -> dict:
    """CoRDE's own inference settings from ``cfg.distill`` (what a corde.pt carries in ``extra.eval``)."""
    return {"nfe": int(d.eval.nfe), "sampler": str(d.eval.sampler), "fresh_start": d.fresh_start,
            "warm_start": d.eval.get("warm_start"), "n_action_steps": d.eval.get("n_action_steps")}


def get_vdd(cfg, teacher: DiffusionPolicy, buffer, cache_dir, device, logger=None, progress: bool = True,
            retrain: bool = False) -> tuple:
    """VDD distilled from ``teacher`` with ``cfg.vdd``: trained once, then cached (``vdd.gate`` is
    inference-only). Returns (policy, checkpoint path, trained now)."""
    from omegaconf import OmegaConf

    from corde_rl.policies.vdd import VDDPolicy
    from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint
    from corde_rl.vdd_training import train_vdd

    v = cfg.vdd
    seed = distill_seed(cfg, "vdd")
    parts = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("data", "model", "diffusion", "optim")}
    parts["vdd"] = {k: x for k, x in OmegaConf.to_container(v, resolve=True).items() if k not in ("gate", "seed")}
    path = cache_path(cache_dir, "vdd", parts, seed, avoiding_xml()) / "vdd.pt"
    if path.exists() and not retrain:
        cached, _ = load_checkpoint(path, map_location=device)
        cached.gate = str(v.gate)
        return cached.eval(), path, False
    seed_everything(seed)
    policy = VDDPolicy.from_teacher(teacher, str(v.gate), **OmegaConf.to_container(v.net, resolve=True)).to(device)
    train_vdd(policy, teacher, buffer, int(v.steps), float(v.lr), float(v.lr_gate), int(v.expert_steps),
              tuple(v.t_range), int(v.n_samples), bool(v.cosine_lr), logger, device=device, progress=progress)
    save_checkpoint(path, policy, "vdd", parts)
    return policy.eval(), path, True


CONCEPT_KINDS = ("autocgp", "himacon", "oracle", "none")


def get_concept_encoder(cfg, dataset, buffer, cache_dir, device, progress: bool = True):
    """The frozen concept encoder for ``cfg.concepts`` (learnt ones trained once on the demos, then cached)."""
    from omegaconf import OmegaConf

    from corde_envs.avoiding.geometry import LAYER_Y
    from corde_rl.concepts.reference import OracleConcepts, UniformConcepts
    from corde_rl.concepts.training import train_autocgp, train_himacon
    from corde_rl.utils.checkpoint import load_checkpoint, save_checkpoint

    c = cfg.concepts
    if c.kind not in CONCEPT_KINDS:
        raise ValueError(f"concepts.kind must be one of {CONCEPT_KINDS}, got '{c.kind}'")
    if c.kind == "oracle":  # the demonstrator's phase rule on the end effector's y (observation dim 3)
        encoder = OracleConcepts(LAYER_Y, coordinate=3)
        if int(c.n_concepts) != encoder.n_concepts:
            raise ValueError(f"the oracle has {encoder.n_concepts} phases; set concepts.n_concepts={encoder.n_concepts}")
        return encoder.to(device)
    if c.kind == "none":
        return UniformConcepts(int(c.n_concepts)).to(device)
    parts = {k: OmegaConf.to_container(cfg[k], resolve=True) for k in ("data", "concepts")}
    path = cache_path(cache_dir, "concepts", parts, cfg.seed, avoiding_xml()) / "encoder.pt"
    if path.exists():
        return load_checkpoint(path, map_location=device)[0].eval().requires_grad_(False)
    common = dict(n_obs_steps=cfg.data.n_obs_steps, n_concepts=int(c.n_concepts), steps=int(c.steps),
                  lr=float(c.lr), d_model=int(c.d_model), device=device, progress=progress)
    if c.kind == "autocgp":
        encoder = train_autocgp(dataset, buffer, horizon=cfg.data.horizon, goal_offset=int(c.goal_offset), **common)
    else:
        encoder = train_himacon(dataset, buffer, horizons=tuple(c.horizons), modalities=tuple(c.modalities),
                                d_concept=int(c.d_concept), coherence=float(c.coherence), seed=int(cfg.seed), **common)
    save_checkpoint(path, encoder, c.kind, parts)
    return encoder


def summarise(per_seed: list[dict], keys=("success_rate", "task_entropy")) -> dict:
    out = {}
    for key in keys:
        values = np.array([m[key] for m in per_seed], dtype=float)
        out[key] = float(values.mean())
        out[f"{key}_std"] = float(values.std())
    return out


def evaluate_over_seeds(policy: DiffusionPolicy, eval_cfg, device, nfe: int | None = None,
                        sampler: str | None = None):
    """Evaluates on every seed in ``eval_cfg.seeds``; returns (summary, per-seed metrics, results)."""
    nfe = int(nfe or eval_cfg.nfe)
    sampler = sampler or eval_cfg.sampler
    warm = eval_cfg.get("warm_start")
    fresh = eval_cfg.get("fresh_start")
    n_action_steps = int(eval_cfg.get("n_action_steps") or policy.n_action_steps)
    if not 1 <= n_action_steps <= policy.horizon:
        raise ValueError(f"eval.n_action_steps must be in [1, horizon={policy.horizon}], got {n_action_steps}")
    policy = policy.to(device).eval()
    per_seed, results = [], []
    for seed in tqdm(list(eval_cfg.seeds), desc=f"eval nfe={nfe}", mininterval=2.0):
        generator = torch.Generator(device=device).manual_seed(int(seed))
        predict = lambda obs, plan: policy.sample_chunk(  # noqa: E731
            obs.to(device), nfe=nfe, sampler=sampler, generator=generator, warm_chunk=plan, warm_start=warm,
            fresh_start=fresh)
        res = evaluate_avoiding(predict, policy.n_obs_steps, n_action_steps, policy.horizon,
                                policy.action_dim, n_episodes=int(eval_cfg.n_episodes), seed=int(seed),
                                warm_start=warm is not None, device=device)
        per_seed.append(res.metrics() | {"seed": int(seed)})
        results.append(res)
    summary = summarise(per_seed) | {"nfe": nfe, "sampler": sampler, "warm_start": warm, "fresh_start": fresh,
                                     "n_action_steps": n_action_steps, "n_episodes": int(eval_cfg.n_episodes),
                                     "seeds": [int(s) for s in eval_cfg.seeds],
                                     "clipped_actions": int(sum(m["clipped_actions"] for m in per_seed))}
    return summary, per_seed, results
