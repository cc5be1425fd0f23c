"""VDD baseline: `python recipes/distill_vdd.py` (budget=smoke: under a minute; task=reach for the toy task)."""
import shutil

import hydra
import torch
from omegaconf import DictConfig

from corde_rl.builders import Builder, distill_seed, start_run
from corde_rl.evaluation.pictures import save_rollout_artefacts
from corde_rl.evaluation.rollout_routing import rollout_report
from corde_rl.training.vdd import vdd_diagnostics, vdd_pipeline
from corde_rl.utils.timing import median_ms
from corde_rl.utils.run_record import write_metrics


@hydra.main(config_path="config", config_name="distill_vdd", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, logger = start_run(cfg, "distill_vdd")
    b = Builder(cfg, device=device, logger=logger)
    dataset = b.demos()
    teacher = b.teacher()
    policy = b.vdd(teacher)
    if not b.strategy.is_main:  # data parallel: the other ranks trained; rank 0 evaluates and reports
        return {}
    shutil.copy2(b.vdd_path, run_dir / "vdd.pt")

    with torch.no_grad():
        routing = vdd_diagnostics(vdd_pipeline(teacher, policy)(b.replay_buffer().sample(int(cfg.diagnostic_windows)).to(device)))
    summary, per_seed, results = b.evaluate(policy)  # distill_vdd.yaml: one call per plan, no warm start
    save_rollout_artefacts(b.task, results[0], run_dir=run_dir,
                           title=f"VDD: success {per_seed[0]['success_rate']:.2f}",
                           plot=b.config.eval.plot)
    rollout = rollout_report(policy.route, policy.net.n_experts, task=b.task, result=results[0], run_dir=run_dir,
                             device=device, name="VDD")
    rollout["route"] = "the gate's likeliest component at each replan"
    obs = dataset["observation"][: teacher.n_obs_steps].unsqueeze(0).to(device)
    params = sum(p.numel() for p in policy.net.parameters())  # on the trunk: its frozen copy included
    metrics = {"method": "vdd", "task": b.task.name, "seed": cfg.seed, "distill_seed": distill_seed(cfg, "vdd")} | summary | {
        "h_route": routing["h_route"], "h_post": routing["h_post"], "ppl": routing["ppl"],
        "usage_min": routing["usage_min"], "params_trainable": policy.params_trainable, "params_total": params,
        "latency_ms": median_ms(lambda: policy.sample_chunk(obs), 20, 3, device), "fingerprints": b.fingerprints,
        "rollout_routing": rollout, "per_seed": per_seed}
    metrics = write_metrics(run_dir, metrics, b)
    print(f"VDD: success {summary['success_rate']:.3f} ± {summary['success_rate_std']:.3f}, task entropy "
          f"{summary.get('task_entropy', float('nan')):.3f}; H_route {routing['h_route']:.3f}, "
          f"H_post {routing['h_post']:.3f}, PPL {routing['ppl']:.2f}; {policy.params_trainable:,} of {params:,} parameters trained")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
