"""CoRDE distillation on Avoiding: `python recipes/distill_corde.py` (budget=smoke: under a minute)."""
import json
from pathlib import Path

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from corde_envs.avoiding.demonstrator import phase_of_y
from corde_rl.builders import (corde_pipeline, corde_sampling, distill_seed, evaluate_over_seeds, get_concept_encoder,
                               get_corde, get_demos, get_teacher, make_replay_buffer, start_run)
from corde_rl.metrics.expert_usage import plot_usage_along_field, rollout_experts, stage_alignment
from corde_rl.metrics.plots import plot_labels_on_paths, plot_mapping
from corde_rl.metrics.rollouts import save_rollouts
from corde_rl.metrics.routing import routing_diagnostics
from corde_rl.policies.corde import CoRDEPolicy
from corde_rl.utils.checkpoint import copy_checkpoint
from corde_rl.utils.timing import median_ms


def count(params) -> int:
    return sum(p.numel() for p in params)


def rollout_report(policy: CoRDEPolicy, result, run_dir: Path, device) -> dict:
    """The active expert at every step of the first seed's rollouts: pictures and stage alignment."""
    experts = rollout_experts(policy.route, result, device)
    k = policy.experts.n_experts
    steps = np.concatenate(experts)
    plot_labels_on_paths(np.concatenate([p[: len(e)] for e, p in zip(experts, result.paths)]), steps,
                         run_dir / "rollouts_by_expert.png", "CoRDE rollouts, coloured by the active expert", "expert")
    plot_usage_along_field(experts, result.paths, k, run_dir / "expert_usage.png")
    usage = np.bincount(steps, minlength=k) / len(steps)
    return {"stage_nmi": stage_alignment(experts, result.paths, phase_of_y), "usage": usage.tolist(),
            "usage_min": float(usage.min()), "ppl": float(np.exp(-(usage * np.log(np.maximum(usage, 1e-12))).sum()))}


@hydra.main(config_path="config", config_name="distill_corde", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, logger = start_run(cfg, "distill_corde")
    d = cfg.distill

    dataset, _ = get_demos(cfg.data, cfg.cache_dir, cfg.progress)
    teacher, _, _ = get_teacher(cfg, dataset, cfg.cache_dir, device, None, cfg.progress, cfg.retrain)
    teacher = teacher.to(device).eval().requires_grad_(False)
    buffer = make_replay_buffer(dataset, cfg.data.n_obs_steps, cfg.data.horizon, int(d.batch_size))
    encoder = get_concept_encoder(cfg, dataset, buffer, cfg.cache_dir, device, cfg.progress)

    policy, corde_path, _ = get_corde(cfg, teacher, encoder, buffer, cfg.cache_dir, device, logger, cfg.progress,
                                      bool(cfg.retrain_corde))
    copy_checkpoint(corde_path, run_dir / "corde.pt", {"eval": corde_sampling(d)})  # this run's sampling
    experts, router, prior = policy.experts, policy.router, policy.prior
    with torch.no_grad():
        td = corde_pipeline(d, teacher, policy)(buffer.sample(4096).to(device))
    routing = routing_diagnostics(td["router_probs"], td["responsibility"])
    plot_mapping(prior.mapping.cpu(), run_dir / "p_ce.png")
    corde_eval = OmegaConf.merge(cfg.eval, {k: v for k, v in corde_sampling(d).items() if v is not None})
    summary, per_seed, results = evaluate_over_seeds(policy, corde_eval, device)
    save_rollouts(results[0], run_dir / "rollouts.npz")
    rollout = rollout_report(policy, results[0], run_dir, device)
    sweep = {int(n): evaluate_over_seeds(policy, corde_eval, device, nfe=int(n))[0] for n in d.eval.nfe_sweep}
    teacher_summary = evaluate_over_seeds(teacher, cfg.eval, device)[0] if cfg.eval_teacher else {}
    obs = torch.randn(1, teacher.n_obs_steps, teacher.obs_dim, device=device) * 0.01 + dataset["observation"][0].to(device)
    method = HydraConfig.get().runtime.choices.get("distill", "corde")
    metrics = {"method": method, "task": cfg.env.name, "seed": cfg.seed, "distill_seed": distill_seed(cfg)} | summary | {
        "h_route": routing["h_route"], "h_post": routing["h_post"], "ppl": routing["ppl"],
        "usage_min": routing["usage_min"], "params_experts": count(experts.lora_parameters()),
        "params_router": count(router.parameters()), "params_trunk": count(teacher.parameters()),
        "latency_ms_nfe1": median_ms(lambda: policy.sample_chunk(obs, nfe=1, fresh_start=d.fresh_start), 20, 3, device),
        "nfe_sweep": sweep, "rollout_routing": rollout,
        "per_seed": per_seed} | {f"teacher_{k}": v for k, v in teacher_summary.items()}
    metrics["experts_over_trunk"] = metrics["params_experts"] / metrics["params_trunk"]
    metrics["params_trainable"] = metrics["params_experts"] + metrics["params_router"]
    metrics["params_total"] = metrics["params_trainable"] + metrics["params_trunk"] + count(prior.encoder.parameters())
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"{'':10s}{'success':>18s}{'task entropy':>18s}")
    for name, m in (("teacher", teacher_summary), (method, summary)):
        if not m:
            continue
        print(f"{name:10s}{m['success_rate']:>11.3f} ± {m['success_rate_std']:.3f}"
              f"{m['task_entropy']:>11.3f} ± {m['task_entropy_std']:.3f}")
    print(f"H_route {routing['h_route']:.3f}  H_post {routing['h_post']:.3f}  PPL {routing['ppl']:.2f}  "
          f"experts/trunk params {metrics['experts_over_trunk']:.3f}")
    print(f"rollouts (seed {per_seed[0]['seed']}): expert usage min {rollout['usage_min']:.3f}, "
          f"PPL {rollout['ppl']:.2f}, NMI(active expert, phase) {rollout['stage_nmi']:.3f}")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
