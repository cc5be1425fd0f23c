"""CoRDE distillation on Avoiding: `python recipes/distill_corde.py` (budget=smoke: under a minute)."""
import json
from pathlib import Path

import hydra
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

from corde_envs.avoiding import AvoidingTask
from corde_rl.builders import (evaluate_over_seeds, get_concept_encoder, get_demos, get_teacher, make_replay_buffer,
                               resolve_device)
from corde_rl.distill import train_corde
from corde_rl.metrics.plots import plot_mapping
from corde_rl.metrics.routing import routing_diagnostics
from corde_rl.modules.concept_prior import ConceptPriorNet
from corde_rl.modules.pipeline import make_corde_pipeline
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.nets.router import RouterNet
from corde_rl.objectives.corde import CoRDELoss
from corde_rl.policies.corde import CoRDEPolicy
from corde_rl.utils import seed_everything
from corde_rl.utils.checkpoint import save_checkpoint
from corde_rl.utils.logging import make_logger
from corde_rl.utils.timing import median_ms


def count(params) -> int:
    return sum(p.numel() for p in params)


@hydra.main(config_path="config", config_name="distill_corde", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    seed_everything(cfg.seed)
    device = resolve_device(cfg.device)
    logger = make_logger(cfg.logger.backend, run_dir, "distill_corde", cfg.logger.project, cfg.logger.get("mode"),
                         OmegaConf.to_container(cfg, resolve=True))
    d = cfg.distill

    dataset, _ = get_demos(cfg.data, cfg.cache_dir, cfg.progress)
    teacher, _, _ = get_teacher(cfg, dataset, cfg.cache_dir, device, None, cfg.progress, cfg.retrain)
    teacher = teacher.to(device).eval().requires_grad_(False)
    buffer = make_replay_buffer(dataset, cfg.data.n_obs_steps, cfg.data.horizon, int(d.batch_size))
    encoder = get_concept_encoder(cfg, dataset, buffer, cfg.cache_dir, device, cfg.progress)

    generator = torch.Generator().manual_seed(int(cfg.seed))
    prior = ConceptPriorNet(encoder, int(cfg.concepts.n_concepts), int(d.n_experts), str(d.mapping_init),
                            float(d.mapping_init_noise), generator, float(d.mapping_init_peak)).to(device)
    experts = LoRAExperts(teacher.denoiser, int(d.n_experts), int(d.rank), float(d.alpha), bool(d.lora_mlp),
                          float(d.init_b_std)).to(device)
    router = RouterNet(AvoidingTask.obs_dim, int(cfg.data.n_obs_steps), int(d.n_experts), int(d.router_hidden)).to(device)
    fresh_step = teacher.start_step(float(d.fresh_start), "distill.fresh_start")
    pipeline = make_corde_pipeline(teacher, prior, experts, router, float(d.lambda_max), float(d.evidence_temperature),
                                   (0, fresh_step + 1), int(d.target_steps), fresh_step, float(d.fresh_fraction),
                                   bool(d.relative_evidence))
    train_corde(pipeline, CoRDELoss(float(d.data_weight)), prior, experts, router, buffer, int(d.steps),
                float(d.lr_experts), float(d.lr_router), float(d.mapping_alpha), float(d.mapping_eta),
                int(d.mapping_warmup), logger=logger, device=device, progress=cfg.progress)

    with torch.no_grad():
        td = pipeline(buffer.sample(4096).to(device))
    routing = routing_diagnostics(td["router_probs"], td["responsibility"])
    plot_mapping(prior.mapping.cpu(), run_dir / "p_ce.png")
    policy = CoRDEPolicy(teacher, experts, router, prior, float(d.beta), int(d.top_k), merged=int(d.top_k) == 1)
    save_checkpoint(run_dir / "corde.pt", policy, "corde", OmegaConf.to_container(cfg, resolve=True),
                    {"eval": {"nfe": int(d.eval.nfe), "sampler": str(d.eval.sampler), "fresh_start": d.fresh_start}})
    corde_eval = OmegaConf.merge(cfg.eval, {"nfe": d.eval.nfe, "sampler": d.eval.sampler, "fresh_start": d.fresh_start})
    summary, per_seed, _ = evaluate_over_seeds(policy, corde_eval, device)
    sweep = {int(n): evaluate_over_seeds(policy, corde_eval, device, nfe=int(n))[0] for n in d.eval.nfe_sweep}
    teacher_summary, _, _ = evaluate_over_seeds(teacher, cfg.eval, device)
    obs = torch.randn(1, teacher.n_obs_steps, teacher.obs_dim, device=device) * 0.01 + dataset["observation"][0].to(device)
    metrics = {"method": "corde", "task": cfg.env.name, "seed": cfg.seed} | summary | {
        "h_route": routing["h_route"], "h_post": routing["h_post"], "ppl": routing["ppl"],
        "usage_min": routing["usage_min"], "params_experts": count(experts.lora_parameters()),
        "params_router": count(router.parameters()), "params_trunk": count(teacher.parameters()),
        "latency_ms_nfe1": median_ms(lambda: policy.sample_chunk(obs, nfe=1, fresh_start=d.fresh_start), 20, 3, device),
        "nfe_sweep": sweep,
        "per_seed": per_seed} | {f"teacher_{k}": v for k, v in teacher_summary.items()}
    metrics["experts_over_trunk"] = metrics["params_experts"] / metrics["params_trunk"]
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"{'':10s}{'success':>18s}{'task entropy':>18s}")
    for name, m in (("teacher", teacher_summary), ("corde", summary)):
        print(f"{name:10s}{m['success_rate']:>11.3f} ± {m['success_rate_std']:.3f}"
              f"{m['task_entropy']:>11.3f} ± {m['task_entropy_std']:.3f}")
    print(f"H_route {routing['h_route']:.3f}  H_post {routing['h_post']:.3f}  PPL {routing['ppl']:.2f}  "
          f"experts/trunk params {metrics['experts_over_trunk']:.3f}")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
