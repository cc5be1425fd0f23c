"""Benchmarks, each part timed in one process (medians over repeats).

`python recipes/benchmark.py` (part=table): every method x seed on the task as resumable cells
(each finished cell cached; a rerun fills only what is missing), then docs/results.md.
`python recipes/benchmark.py part=latency`: one action chunk (noise to clean chunk, through the planner an
evaluation actor uses) at each NFE and batch size for the teacher, CoRDE and VDD in this one process, with success and entropy at each
NFE (checkpoints: given, or those of the seed-0 cells).
`python recipes/benchmark.py part=experts checkpoint=...`: the K-expert LoRA ensemble in one
batched pass against a loop over the experts, and merged top-1 against one teacher forward.
"""
import datetime
import json
import statistics
from pathlib import Path

import hydra
import torch
from omegaconf import DictConfig, OmegaConf

from corde_rl.benchmark.cells import make_cells, read_cell, recipe_code_key, run_missing, without_nulls
from corde_rl.benchmark.libero_report import SUITES as LIBERO_SUITES
from corde_rl.benchmark.libero_report import libero_section, load_suite_records, save_suite_record, suite_record
from corde_rl.benchmark.multitask_report import multitask_section
from corde_rl.benchmark.report import code_note, step_cost_names, write_report, write_section
from corde_rl.builders import Builder, make_task, start_run
from corde_rl.evaluation.seeds import SAMPLING_KEYS, actor_and_env, evaluate_over_seeds, fresh_plan_nfe
from corde_rl.evaluation.timing import timed_evaluate
from corde_rl.nets.lora_experts import LoRAExperts
from corde_rl.utils.cache import config_hash
from corde_rl.utils.checkpoint import load_checkpoint
from corde_rl.utils.timing import median_ms
from corde_rl.utils.run_record import git_commit, write_json, write_metrics

PARTS = ("table", "latency", "experts", "scale")
ROOT = Path(__file__).resolve().parents[1]
LATENCY_RECORD = "benchmark/latency.json"  # under cache_dir: the latest latency run, read by the report
CHECKPOINTS = {"checkpoint": ("diffusion_policy", "teacher.pt"), "corde_checkpoint": ("corde", "corde.pt"),
               "vdd_checkpoint": ("vdd", "vdd.pt")}


def composed_config_key(recipe: str, overrides: list[str]) -> str:
    """A hash of the config the recipe will run with (run-place keys and null settings left out)."""
    from hydra import compose

    composed = OmegaConf.to_container(compose(config_name=recipe, overrides=overrides), resolve=True)
    return config_hash(without_nulls({k: v for k, v in composed.items() if k not in ("cache_dir", "progress", "logger")}))


def table_cells(cfg: DictConfig) -> list:
    t = cfg.table
    methods = OmegaConf.to_container(t.methods, resolve=True)
    return make_cells(methods, list(t.seeds), common=list(t.common), fingerprint=composed_config_key,
                      code=lambda recipe: recipe_code_key(recipe, ROOT, str(cfg.task.name)))


def cells_dir(cfg: DictConfig) -> Path:
    return Path(cfg.cache_dir) / "benchmark" / "cells"


def fill_checkpoints(cfg: DictConfig) -> None:
    """Checkpoints not given on the command line come from the first seed's finished cells."""
    first = {c.method: c for c in table_cells(cfg) if c.seed == cfg.table.seeds[0]}
    for key, (method, name) in CHECKPOINTS.items():
        cell = first.get(method)
        if not cfg.get(key) and cell is not None and read_cell(cell, cells_dir(cfg)) is not None:  # own code only
            cfg[key] = str(cell.directory(cells_dir(cfg)) / name)


def table_part(cfg: DictConfig, device) -> dict:
    t = cfg.table
    cells = table_cells(cfg)
    unknown = set(t.only or []) - {c.method for c in cells}
    if unknown:
        raise ValueError(f"table.only names unknown methods {sorted(unknown)}; known: {sorted(t.methods)}")
    todo = [c for c in cells if not t.only or c.method in t.only]
    stale = bool(cfg.reuse_stale)
    run_missing(todo, cells_dir(cfg), root=ROOT, cache_dir=Path(cfg.cache_dir), jobs=int(t.jobs),
                progress=bool(cfg.progress), max_cells=t.max_cells, reuse_stale=stale)
    results = {c: m for c in cells if (m := read_cell(c, cells_dir(cfg), stale)) is not None}
    record = Path(cfg.cache_dir) / LATENCY_RECORD
    latency = json.loads(record.read_text()) if record.exists() else None
    first = {c.method: c.directory(cells_dir(cfg)) for c in cells if c.seed == t.seeds[0] and c in results}
    task, analysis = make_task(cfg), Path(t.analysis) if t.get("analysis") else None
    if task.groups is None:
        report = write_report(task, results, seeds=list(t.seeds), latency=latency, report=Path(t.report),
                              figures=Path(t.figures), command="python recipes/benchmark.py", cell_dirs=first,
                              analysis=analysis)
        print(report.read_text().split("## Inference latency")[0])
    else:  # a multi-task suite: its own section of the report, per task
        text = multitask_section(task, results, seeds=list(t.seeds), figures=Path(t.figures),
                                 command=f"python recipes/benchmark.py task={task.name}", cell_dirs=first,
                                 analysis=analysis)
        report = write_section(Path(t.report), task.name, text)
        print(text.split("## Analysis")[0])
        if task.name in LIBERO_SUITES:  # the four suites side by side, from the records of those that ran
            records = Path(cfg.cache_dir) / "benchmark" / "libero_suites"
            save_suite_record(records, task.name, suite_record(results, code_note(results)))
            write_section(Path(t.report), "libero", libero_section(load_suite_records(records), n_seeds=len(t.seeds)))
    print(f"{len(results)}/{len(cells)} cells finished; report: {report}")
    return {"part": "table", "finished": len(results), "cells": len(cells), "report": str(report)}


def load_teacher(cfg: DictConfig, device):
    if cfg.checkpoint:
        policy, _ = load_checkpoint(cfg.checkpoint, map_location=device, expect_kind="diffusion_policy",
                                    expect_task=make_task(cfg).name)
    else:
        policy = Builder(cfg, device=device).make_teacher().to(device)
    return policy.eval()


def plan_call(policy, **sampling):
    """A fresh plan as an evaluation actor makes it: the policy's planner (CoRDE's one-call planner on tensors at
    NFE 1, else a TensorDict module), seeded."""
    from tensordict import TensorDict

    planner = policy.make_planner(**sampling)
    for module in planner.modules():
        if hasattr(module, "manual_seed"):
            module.manual_seed(0)
    if hasattr(planner, "plan"):
        return planner.plan
    return lambda obs: planner(TensorDict({"observation": obs}, batch_size=obs.shape[:1]))["action_plan"]


def time_policy(name: str, policy, cfg: DictConfig, device, nfes, eval_cfg, sample_kwargs: dict) -> tuple[dict, list]:
    """Latency of one chunk per NFE and batch size (+ success / entropy per NFE) for one policy."""
    metrics, rows = {}, []
    for nfe in nfes:
        run = fresh_plan_nfe(policy, int(nfe), fresh_start=sample_kwargs.get("fresh_start"))  # what a plan really takes
        row = {"nfe": int(nfe), "nfe_run": run}
        nfe = run
        plan = plan_call(policy, nfe=int(nfe), **sample_kwargs)
        for batch in cfg.latency.batch_sizes:
            obs = torch.randn(int(batch), policy.n_obs_steps, policy.obs_dim, device=device)
            ms = statistics.median(median_ms(lambda: plan(obs), cfg.latency.repeats, cfg.latency.warmup, device)
                                   for _ in range(int(cfg.latency.rounds)))  # a burst of load hits one round
            metrics[f"latency_ms_{name}_nfe{nfe}_b{batch}"] = row[f"b{batch}"] = ms
            planner = getattr(plan, "__self__", None)  # CoRDE's one-call planner
            if planner is not None and hasattr(planner, "expert"):  # its routing alone (fused, or the exact rule)
                norm = policy.teacher.obs_normalizer.normalize(obs)
                metrics[f"latency_ms_{name}_route_b{batch}"] = statistics.median(
                    median_ms(lambda: planner.expert(obs, norm), cfg.latency.repeats, cfg.latency.warmup, device)
                    for _ in range(int(cfg.latency.rounds)))
                if planner.fused:  # the same plan routed by the exact rule, for the fused router's saving
                    exact = plan_call(policy, nfe=int(nfe), fused=False, **sample_kwargs)
                    metrics[f"latency_ms_{name}_exact_nfe{nfe}_b{batch}"] = statistics.median(
                        median_ms(lambda: exact(obs), cfg.latency.repeats, cfg.latency.warmup, device)
                        for _ in range(int(cfg.latency.rounds)))
        metrics[f"latency_ms_{name}_nfe{nfe}"] = row[f"b{cfg.latency.batch_sizes[0]}"]
        if cfg.latency.quality and eval_cfg is not None:
            sampling = {k: eval_cfg.get(k) for k in SAMPLING_KEYS} | {"nfe": int(nfe)}
            summary, _, _ = evaluate_over_seeds(policy, make_task(cfg), seeds=list(eval_cfg.seeds),
                                                n_episodes=int(eval_cfg.n_episodes), device=device, **sampling)
            for key in ("success_rate", "success_rate_std", "task_entropy", "task_entropy_std"):
                metrics[f"{name}_nfe{nfe}_{key}"] = row[key] = summary[key]
        rows.append(row)
    return metrics, rows


def step_costs(name: str, policy, sampling: dict, cfg: DictConfig, device) -> dict:
    """Whole rollouts at the policy's own execution scheme: ms per control step of the policy's compute,
    the simulator, the collector's rest and the loop (median over rounds), per number of envs."""
    task, lat = make_task(cfg), cfg.latency
    out = {}
    for n in lat.rollout_envs:
        runs = []
        for seed in range(int(lat.rollout_rounds)):
            actor, env = actor_and_env(policy, task, n_episodes=int(n), seed=seed, device=device, **sampling)
            result, cost = timed_evaluate(actor, env, max_steps=task.max_steps, seed=seed,
                                          failure_keys=task.failure_keys, device=device)
            runs.append(cost | result.metrics(task.n_modes))
        for part in ("policy", "simulator", "collector", "loop"):
            out[f"{part}_ms_per_step_{name}_b{n}"] = statistics.median(r[f"{part}_ms_per_step"] for r in runs)
        out[f"rollout_success_rate_{name}_b{n}"] = statistics.mean(r["success_rate"] for r in runs)
    first = lat.rollout_envs[0]
    out[f"latency_ms_per_step_{name}"] = out[f"policy_ms_per_step_{name}_b{first}"]
    out[f"loop_ms_per_step_{name}"] = out[f"loop_ms_per_step_{name}_b{first}"]
    out[f"scheme_{name}"] = dict(sampling) | {
        "n_action_steps": sampling.get("n_action_steps") or policy.n_action_steps,
        "calls_per_plan": fresh_plan_nfe(policy, sampling.get("nfe"), fresh_start=sampling.get("fresh_start"),
                                         refine_start=sampling.get("refine_start"),
                                         fresh_nfe=sampling.get("fresh_nfe"))}
    return out


def latency_part(cfg: DictConfig, device) -> dict:
    fill_checkpoints(cfg)
    policy = load_teacher(cfg, device)
    metrics = {"part": "latency", "device": str(device), "threads": torch.get_num_threads(),
               "date": datetime.date.today().isoformat(), "repeats": int(cfg.latency.repeats),
               "batch_sizes": list(cfg.latency.batch_sizes), "rollout_rounds": int(cfg.latency.rollout_rounds),
               "quality_episodes": f"{len(cfg.eval.seeds)} x {cfg.eval.n_episodes}",
               "checkpoint": cfg.checkpoint, "corde_checkpoint": cfg.corde_checkpoint,
               "vdd_checkpoint": cfg.vdd_checkpoint}
    timed, rows = time_policy("teacher", policy, cfg, device, cfg.latency.nfes, cfg.eval if cfg.checkpoint else None,
                              {"sampler": cfg.eval.sampler})
    metrics |= timed
    teacher_scheme = {k: cfg.eval.get(k) for k in SAMPLING_KEYS}
    if cfg.latency.rollouts:
        metrics |= step_costs("teacher", policy, teacher_scheme, cfg, device)
    tables = {"teacher": rows}
    if cfg.corde_checkpoint:  # timed in this same process, so the ratios below compare like with like
        corde, payload = load_checkpoint(cfg.corde_checkpoint, map_location=device, expect_kind="corde",
                                         expect_task=make_task(cfg).name)
        own = {k: v for k, v in payload.get("extra", {}).get("eval", {}).items() if v is not None}  # null: eval/*
        corde_eval = OmegaConf.merge(cfg.eval, own)
        timed, tables["corde"] = time_policy("corde", corde.eval(), cfg, device, cfg.latency.corde_nfes, corde_eval,
                                             {"sampler": own.get("sampler", "ddim"),
                                              "fresh_start": own.get("fresh_start")})
        metrics |= timed
        if cfg.latency.rollouts:
            metrics |= step_costs("corde", corde, teacher_scheme | {k: v for k, v in own.items() if k in SAMPLING_KEYS},
                                  cfg, device)
            metrics["teacher_over_corde_policy_ms_per_step"] = (metrics["latency_ms_per_step_teacher"]
                                                               / metrics["latency_ms_per_step_corde"])
            metrics["teacher_over_corde_loop_ms_per_step"] = (metrics["loop_ms_per_step_teacher"]
                                                             / metrics["loop_ms_per_step_corde"])
            for scheme, settings in (cfg.latency.corde_schemes or {}).items():  # the same model, other schemes
                name = f"corde_{scheme}"
                metrics |= step_costs(name, corde, teacher_scheme | {k: v for k, v in own.items() if k in SAMPLING_KEYS}
                                      | dict(settings), cfg, device)
                metrics[f"teacher_over_{name}_policy_ms_per_step"] = (metrics["latency_ms_per_step_teacher"]
                                                                      / metrics[f"latency_ms_per_step_{name}"])
        for b in cfg.latency.batch_sizes:
            metrics[f"teacher_nfe64_over_corde_nfe1_b{b}"] = (metrics.get(f"latency_ms_teacher_nfe64_b{b}", float("nan"))
                                                              / metrics[f"latency_ms_corde_nfe1_b{b}"])
    if cfg.vdd_checkpoint:
        vdd, _ = load_checkpoint(cfg.vdd_checkpoint, map_location=device, expect_kind="vdd",
                                 expect_task=make_task(cfg).name)
        vdd_eval = OmegaConf.merge(cfg.eval, {"warm_start": None, "nfe": 1})
        timed, tables["vdd"] = time_policy("vdd", vdd.eval(), cfg, device, [1], vdd_eval, {})
        metrics |= timed | {"latency_ms_vdd": timed["latency_ms_vdd_nfe1"]}
        if cfg.latency.rollouts:
            metrics |= step_costs("vdd", vdd.eval(), teacher_scheme | {"nfe": 1, "warm_start": None}, cfg, device)
    metrics["tables"] = tables
    write_json(Path(cfg.cache_dir) / LATENCY_RECORD, metrics | {"git": git_commit()})  # atomic
    for name, table in tables.items():
        print(f"{name} latency per action chunk (ms, median of {cfg.latency.repeats}; {device}, "
              f"{metrics['threads']} threads):")
        for row in table:
            print("  " + "  ".join(f"{k}={v:.3f}" if isinstance(v, float) else f"{k}={v}" for k, v in row.items()))
    for name in step_cost_names(metrics):
        print(f"{name} per control step at its own scheme {metrics[f'scheme_{name}']} (ms, median of "
              f"{cfg.latency.rollout_rounds} rollouts):")
        for n in cfg.latency.rollout_envs:
            print(f"  {n} envs: " + "  ".join(f"{part}={metrics[f'{part}_ms_per_step_{name}_b{n}']:.3f}"
                                               for part in ("policy", "simulator", "collector", "loop"))
                  + f"  success={metrics[f'rollout_success_rate_{name}_b{n}']:.2f}")
    for key in sorted(k for k in metrics if k.startswith(("teacher_nfe64_over", "teacher_over_corde"))):
        print(f"{key}: {metrics[key]:.1f}")
    return metrics


def experts_part(cfg: DictConfig, device) -> dict:
    """Expert-ensemble speed: batched vs looped K experts, merged top-1 vs the teacher's forward."""
    teacher = load_teacher(cfg, device)
    b = cfg.experts_bench
    experts = LoRAExperts(teacher.denoiser, n_experts=int(b.n_experts), rank=int(b.rank), lora_mlp=bool(b.lora_mlp),
                          init_b_std=0.02).to(device).eval()
    k = experts.n_experts
    rounds = int(b.rounds)
    metrics = {"part": "experts", "device": str(device), "threads": torch.get_num_threads(), "n_experts": k,
               "rank": int(b.rank), "checkpoint": cfg.checkpoint}
    print(f"expert ensemble, K={k}, rank {int(b.rank)} (ms; per timing the median over {rounds} interleaved "
          f"rounds of a {cfg.latency.repeats}-call median; {device}, {metrics['threads']} threads):")
    for batch in cfg.latency.batch_sizes:
        x = torch.randn(int(batch), teacher.horizon, teacher.action_dim, device=device)
        o = torch.randn(int(batch), teacher.n_obs_steps, teacher.obs_dim, device=device)
        t = torch.randint(0, teacher.schedule.num_steps, (int(batch),), device=device)
        one = lambda z: torch.full((int(batch), 1), z, device=device)  # noqa: E731
        mixed_index = torch.randint(0, k, (int(batch), 1), device=device)
        calls = {"ensemble": (False, lambda: experts(x, o, t)),
                 "loop": (False, lambda: [experts.forward_routed(x, o, t, one(z)) for z in range(k)]),
                 "teacher": (False, lambda: teacher.denoiser(x, o, t)),
                 "merged_top1": (True, lambda: experts.forward_routed(x, o, t, one(0))),
                 "merged_top1_mixed_experts": (True, lambda: experts.forward_routed(x, o, t, mixed_index))}
        times = {name: [] for name in calls}
        for _ in range(rounds):  # interleaved, so a burst of load on the shared machine hits every call alike
            for name, (merged, fn) in calls.items():
                experts.merge() if merged else experts.unmerge()
                times[name].append(median_ms(fn, cfg.latency.repeats, cfg.latency.warmup, device))
        experts.unmerge()
        row = {name: statistics.median(values) for name, values in times.items()}
        row |= {"loop_over_ensemble": row["loop"] / row["ensemble"],
                "merged_over_teacher": row["merged_top1"] / row["teacher"],
                "merged_mixed_over_teacher": row["merged_top1_mixed_experts"] / row["teacher"]}
        metrics |= {f"{key}_b{batch}": value for key, value in row.items()}
        print(f"  batch {batch}: " + "  ".join(f"{key}={value:.3f}" for key, value in row.items()))
    return metrics


def scale_part(cfg: DictConfig, device) -> dict:
    """Training throughput (1 and 2 processes), evaluation env-steps/s against workers, memory against K and
    batch, checkpoint cost: cache/benchmark/scale.json and the "Scaling" section of the report."""
    from corde_rl.benchmark.scale import run_scale, scale_section

    record = run_scale(cfg.scale)
    write_json(Path(cfg.cache_dir) / "benchmark" / "scale.json", record)
    text = scale_section(record, "python recipes/benchmark.py part=scale")
    report = write_section(Path(cfg.table.report), "scale", text)
    print(f"report: {report}")
    return {"part": "scale"} | record


@hydra.main(config_path="config", config_name="benchmark", version_base="1.3")
def main(cfg: DictConfig) -> dict:
    if cfg.part not in PARTS:
        raise ValueError(f"part must be one of {PARTS}, got '{cfg.part}'")
    run_dir, device, _ = start_run(cfg, "benchmark")
    part = {"table": table_part, "latency": latency_part, "experts": experts_part, "scale": scale_part}[cfg.part]
    metrics = part(cfg, device)
    metrics = write_metrics(run_dir, metrics)
    print(f"run directory: {run_dir}")
    return metrics


if __name__ == "__main__":
    main()
