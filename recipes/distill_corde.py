"""CoRDE distillation: `python recipes/distill_corde.py` (Avoiding; budget=smoke: under a minute; task=reach).

Demos -> teacher -> concept encoder -> CoRDE (each cached by its fingerprint) -> CoRDE and the
teacher evaluated on the same seeds; corde.pt, metrics.json and the routing pictures in the run dir.
"""

import json

import hydra
import numpy as np
import torch
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig
from tensordict import TensorDict

from corde_rl.builders import Builder, start_run
from corde_rl.evaluation.demo_routing import demo_stage_routing
from corde_rl.evaluation.pictures import save_rollout_artefacts
from corde_rl.evaluation.rollout_routing import rollout_report
from corde_rl.evaluation.stored import stored_evaluation
from corde_rl.metrics.expert_usage import plot_concepts_experts_tasks, rollout_experts
from corde_rl.metrics.plots import plot_mapping
from corde_rl.metrics.routing import mapping_information, routing_diagnostics
from corde_rl.training.fuse_routing import FUSION_RECORD
from corde_rl.utils import seed_everything
from corde_rl.utils.checkpoint import copy_checkpoint
from corde_rl.utils.timing import median_ms
from corde_rl.utils.run_record import write_metrics


def count(params) -> int:
    return sum(p.numel() for p in params)


def concepts_by_task(b, policy, device, windows: int = 512) -> np.ndarray:
    """[T, C]: mean p(c|o) over ``windows`` demonstration windows of each task (multi-task suites)."""
    rows = []
    with torch.no_grad():
        for name in b.task.groups:
            obs = b.replay_buffer(windows, task_weights={name: 1.0}).sample()["observation"].to(device)
            rows.append(policy.concept_prior(policy.inputs(TensorDict({"observation": obs}, [len(obs)])))
                        ["concept_probs"].mean(0).cpu().numpy())
    return np.stack(rows)


@hydra.main(config_path="config", config_name="distill_corde", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    run_dir, device, logger = start_run(cfg, "distill_corde")
    b = Builder(cfg, device=device, logger=logger)
    dataset = b.demos()
    teacher = b.teacher()
    encoder = b.concept_encoder()
    policy = b.corde(teacher, encoder)
    if not b.strategy.is_main:  # data parallel: the other ranks trained; rank 0 evaluates and reports
        return {}
    sampling = b.corde_sampling()
    copy_checkpoint(b.corde_path, run_dir / "corde.pt", {"eval": sampling})  # this run's sampling
    seed_everything(b.config.run.seed)  # the diagnostics' batch: the same whether the artefacts were built or reused
    with torch.no_grad():
        td = b.corde_pipeline(policy)(b.routing_batch(teacher, int(cfg.diagnostic_windows)))
    routing = routing_diagnostics(td["router_probs"], td["responsibility"])
    mapping = policy.prior.mapping.cpu()
    routing["mapping_information"] = mapping_information(td["concept_probs"].cpu(), mapping)
    plot_mapping(mapping, run_dir / "p_ce.png")
    corde_sampling = b.eval_sampling(sampling)
    summary, per_seed, results = b.evaluate(policy, corde_sampling)
    save_rollout_artefacts(b.task, results[0], run_dir=run_dir,
                           title=f"CoRDE: success {per_seed[0]['success_rate']:.2f}", plot=False)
    fused = policy.fused_router is not None and corde_sampling["nfe"] == 1  # the one-call planner routes fused
    route = policy.route_fused if fused else policy.route
    rollout = rollout_report(route, policy.experts.n_experts, task=b.task, result=results[0], run_dir=run_dir,
                             device=device)
    demo_routing = demo_stage_routing(route, dataset, device=device,
                                      n_obs_steps=teacher.n_obs_steps, n_experts=policy.experts.n_experts,
                                      run_dir=run_dir)
    if "usage_per_task" in rollout:  # concepts x experts x tasks in one picture
        per_task = concepts_by_task(b, policy, device)
        rollout["concepts_per_task"] = {name: row.tolist() for name, row in zip(b.task.groups, per_task)}
        plot_concepts_experts_tasks(per_task, mapping.numpy(),
                                    experts_by_task=np.array(list(rollout["usage_per_task"].values())),
                                    names=list(b.task.groups), path=run_dir / "concepts_experts_tasks.png")
    sweep = {int(n): b.evaluate(policy, corde_sampling | {"nfe": int(n)})[0] for n in b.config.distill.eval.nfe_sweep}
    teacher_summary, teacher_record = stored_evaluation(b, teacher, kind="teacher") if cfg.eval_teacher else ({}, None)
    obs = dataset["observation"][: teacher.n_obs_steps].unsqueeze(0).to(device)
    method = HydraConfig.get().runtime.choices.get("distill", "corde")
    metrics = {"method": method, "task": b.task.name, "seed": cfg.seed, "distill_seed": b.distill_seed()} | summary | {
        "h_route": routing["h_route"], "h_post": routing["h_post"], "ppl": routing["ppl"],
        "usage_min": routing["usage_min"], "mapping_information": routing["mapping_information"],
        "params_experts": count(policy.experts.lora_parameters()),
        "params_router": count(policy.router.parameters()), "params_trunk": count(teacher.parameters()),
        "latency_ms_nfe1": median_ms(lambda: policy.sample_chunk(obs, nfe=1, fresh_start=sampling["fresh_start"]),
                                     20, 3, device),
        "nfe_sweep": sweep, "rollout_routing": rollout, "demo_routing": demo_routing, "fingerprints": b.fingerprints,
        "per_seed": per_seed, "teacher_evaluation": teacher_record} | {f"teacher_{k}": v for k, v in teacher_summary.items()}
    if fused:  # the fused router against the exact rule: on demo windows (at fusion) and along the rollouts
        exact, approx = (np.concatenate(rollout_experts(r, results[0], device)) for r in (policy.route,
                                                                                         policy.route_fused))
        record = json.loads((b.corde_path.parent / FUSION_RECORD).read_text())  # written at fusion (demo windows)
        metrics["fused_routing"] = {"steps": record["fuse_steps"], "agreement": record["fuse_agreement"],
                                    "kl": record["fuse_kl"], "rollout_agreement": float((exact == approx).mean())}
        metrics["params_fused_router"] = count(policy.fused_router.parameters())
    metrics["experts_over_trunk"] = metrics["params_experts"] / metrics["params_trunk"]
    metrics["params_trainable"] = metrics["params_experts"] + metrics["params_router"]
    metrics["params_total"] = metrics["params_trainable"] + metrics["params_trunk"] + count(encoder.parameters())
    metrics = write_metrics(run_dir, metrics, b)
    print(f"{'':10s}{'success':>18s}{'task entropy':>18s}")
    for name, m in (("teacher", teacher_summary), (method, summary)):
        if m:
            print(f"{name:10s}{m['success_rate']:>11.3f} ± {m['success_rate_std']:.3f}"
                  f"{m.get('task_entropy', float('nan')):>11.3f} ± {m.get('task_entropy_std', float('nan')):.3f}")
    print(f"H_route {routing['h_route']:.3f}  H_post {routing['h_post']:.3f}  PPL {routing['ppl']:.2f}  "
          f"I(c;z)/H(c) of P_CE {routing['mapping_information']:.3f}  experts/trunk params {metrics['experts_over_trunk']:.3f}")
    if fused:
        f = metrics["fused_routing"]
        print(f"fused router: top-1 as the exact rule on {f['agreement']:.3f} of demo windows, "
              f"{f['rollout_agreement']:.3f} of rollout steps")
    print(f"rollouts (seed {per_seed[0]['seed']}): expert usage min {rollout['usage_min']:.3f}, "
          f"PPL {rollout['ppl']:.2f}, NMI(active expert, phase) {rollout.get('stage_nmi', float('nan')):.3f}"
          + (f", NMI(active expert, task) {rollout['task_nmi']:.3f}" if "task_nmi" in rollout else ""))
    if demo_routing is not None:
        print(f"demonstrations ({demo_routing['steps']} steps): NMI(active expert, demonstrator stage) "
              f"{demo_routing['stage_nmi']:.3f}" + (f", NMI(active expert, (task, stage)) {demo_routing['task_stage_nmi']:.3f}"
                                                    if "task_stage_nmi" in demo_routing else ""))
    if "success_rate_per_task" in summary:
        width = max(9, len(method) + 2)
        print(f"{'per task':26s}{'teacher':>9s}{method:>{width}s}")
        for name, value in summary["success_rate_per_task"].items():
            print(f"{name:26s}{teacher_summary.get('success_rate_per_task', {}).get(name, float('nan')):>9.3f}"
                  f"{value:>{width}.3f}")
    if teacher_record is not None and teacher_record["reused"]:
        print(f"the teacher's evaluation: read back from the artefact store (evaluations/{teacher_record['fingerprint']})")
    for name, m in (("teacher", teacher_summary), (method, summary)):
        if m.get("env_steps_per_s"):
            print(f"evaluation of {name}: {m['eval_seconds'] / 60:.1f} min a seed ({m['n_episodes']} episodes, "
                  f"{m['eval_workers']} worker(s)), {m['env_steps_per_s']:.0f} env-steps/s ("
                  f"{m.get('episode_steps_per_s', float('nan')):.0f} in scored episodes), policy share "
                  f"{m['policy_share']:.2f}")
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
