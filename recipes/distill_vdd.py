"""VDD baseline on Avoiding: `python recipes/distill_vdd.py` (budget=smoke: under a minute)."""
import json
import shutil

import hydra
import torch
from omegaconf import DictConfig

from corde_rl.builders import distill_seed, evaluate_over_seeds, get_demos, get_teacher, get_vdd, make_replay_buffer, start_run
from corde_rl.metrics.plots import plot_rollouts
from corde_rl.metrics.rollouts import save_rollouts
from corde_rl.utils.timing import median_ms
from corde_rl.vdd_training import vdd_diagnostics, vdd_pipeline


@hydra.main(config_path="config", config_name="distill_vdd", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, logger = start_run(cfg, "distill_vdd")
    dataset, _ = get_demos(cfg.data, cfg.cache_dir, cfg.progress)
    teacher, _, _ = get_teacher(cfg, dataset, cfg.cache_dir, device, None, cfg.progress, cfg.retrain)
    teacher = teacher.to(device).eval().requires_grad_(False)
    buffer = make_replay_buffer(dataset, cfg.data.n_obs_steps, cfg.data.horizon, int(cfg.vdd.batch_size))
    policy, path, _ = get_vdd(cfg, teacher, buffer, cfg.cache_dir, device, logger, cfg.progress, bool(cfg.retrain_vdd))
    shutil.copy2(path, run_dir / "vdd.pt")

    with torch.no_grad():
        routing = vdd_diagnostics(vdd_pipeline(teacher, policy)(buffer.sample(4096).to(device)))
    summary, per_seed, results = evaluate_over_seeds(policy, cfg.eval, device)
    save_rollouts(results[0], run_dir / "rollouts.npz")
    if cfg.eval.plot:
        plot_rollouts(results[0].paths, results[0].success, results[0].modes, run_dir / "rollouts.png",
                      f"VDD: success {per_seed[0]['success_rate']:.2f}, entropy {per_seed[0]['task_entropy']:.2f}")
    obs = dataset["observation"][: teacher.n_obs_steps].unsqueeze(0).to(device)
    params = sum(p.numel() for p in policy.net.parameters())
    metrics = {"method": "vdd", "task": cfg.env.name, "seed": cfg.seed, "distill_seed": distill_seed(cfg, "vdd")} | summary | {
        "h_route": routing["h_route"], "h_post": routing["h_post"], "ppl": routing["ppl"],
        "usage_min": routing["usage_min"], "params_trainable": params, "params_total": params,
        "latency_ms": median_ms(lambda: policy.sample_chunk(obs), 20, 3, device), "per_seed": per_seed}
    (run_dir / "metrics.json").write_text(json.dumps(metrics, indent=2))
    print(f"VDD: success {summary['success_rate']:.3f} ± {summary['success_rate_std']:.3f}, task entropy "
          f"{summary['task_entropy']:.3f} ± {summary['task_entropy_std']:.3f}; H_route {routing['h_route']:.3f}, "
          f"H_post {routing['h_post']:.3f}, PPL {routing['ppl']:.2f}; {params:,} parameters")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
