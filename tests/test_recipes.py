"""Each recipe end to end with budget=smoke, in a temporary run directory and cache."""
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch
from omegaconf import OmegaConf

from corde_rl.benchmark.report import latency_section
from corde_rl.utils.checkpoint import load_checkpoint

ROOT = Path(__file__).resolve().parents[1]


def finished(kind_dir: Path) -> list[Path]:
    """A cache kind's finished entries (not its lock files, resume or half-built directories)."""
    return [p for p in kind_dir.iterdir() if p.is_dir() and "." not in p.name]


def run_recipe(name: str, *overrides: str, env: dict | None = None) -> subprocess.CompletedProcess:
    cmd = [sys.executable, str(ROOT / "recipes" / f"{name}.py"), *overrides]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600,
                          env={**os.environ, "OMP_NUM_THREADS": "1", **(env or {})})
    assert proc.returncode == 0, proc.stderr[-3000:]
    return proc


def run_cached(name: str, base: Path, out_name: str, *overrides: str) -> tuple[dict, subprocess.CompletedProcess]:
    """Runs a recipe with budget=smoke on the module's cache; returns its metrics.json and process."""
    out = base / out_name
    proc = run_recipe(name, "budget=smoke", f"cache_dir={base / 'cache'}", f"hydra.run.dir={out}", "progress=false",
                      *overrides)
    return json.loads((out / "metrics.json").read_text()), proc


@pytest.fixture(scope="module")
def teacher_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("recipes")
    run_dir = base / "teacher"
    proc = run_recipe("train_teacher", "budget=smoke", f"hydra.run.dir={run_dir}", f"cache_dir={base / 'cache'}",
                      "progress=false")
    return base, run_dir, proc


def test_train_teacher_smoke_writes_checkpoint_metrics_and_plot(teacher_run):
    base, run_dir, proc = teacher_run
    metrics = json.loads((run_dir / "metrics.json").read_text())
    for key in ("success_rate", "task_entropy", "n_episodes", "nfe", "seed", "success_rate_std",
                "demo_modes_present", "demo_mode_entropy", "clipped_actions"):
        assert key in metrics, key
    per_seed = metrics["per_seed"][0]
    assert metrics["success_rate"] == per_seed["success_rate"] and per_seed["n_episodes"] == 8
    assert metrics["n_episodes"] == 8 and metrics["demo_modes_present"] == 24
    assert (run_dir / "teacher.pt").exists() and (run_dir / "rollouts.png").stat().st_size > 1000
    csvs = list((run_dir / "logs").rglob("*.csv"))
    assert csvs and all(f.read_text().startswith("step,") for f in csvs), "CSV logs without headers"
    loss = next(f for f in csvs if f.name == "loss_diffusion.csv").read_text().splitlines()
    assert loss[0] == "step,teacher/loss_diffusion" and len(loss) > 2
    assert "teacher NFE" in proc.stdout


def test_demos_are_cached_by_config(teacher_run):
    base, _, _ = teacher_run
    assert len(finished(base / "cache" / "demos")) == 1


def test_make_demos_reuses_the_cache_and_draws_the_demos(teacher_run):
    base, _, _ = teacher_run
    stats, proc = run_cached("make_demos", base, "demos_run")
    assert stats["n_demos"] == 48 and stats["demo_success_rate"] == 1.0
    assert (base / "demos_run" / "demos.png").stat().st_size > 1000
    assert len(finished(base / "cache" / "demos")) == 1 and "demo_mode_entropy" in proc.stdout


def test_evaluate_recipe_on_the_checkpoint(teacher_run):
    base, run_dir, _ = teacher_run
    out = base / "eval"
    run_recipe("evaluate", f"checkpoint={run_dir / 'teacher.pt'}", "budget=smoke", "eval.nfe=2",
               "eval.sampler=ddim", f"hydra.run.dir={out}")
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["nfe"] == 2 and metrics["sampler"] == "ddim" and metrics["n_episodes"] == 8


def test_latency_benchmark(teacher_run):
    base, run_dir, _ = teacher_run
    out = base / "bench"
    run_recipe("benchmark", "part=latency", f"checkpoint={run_dir / 'teacher.pt'}", "budget=smoke",
               "latency.repeats=2", "latency.warmup=1", "latency.nfes=[1,8]", f"hydra.run.dir={out}",
               f"cache_dir={base / 'cache'}")  # its latency record goes there, not into the checkout's cache
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["latency_ms_teacher_nfe8_b64"] > metrics["latency_ms_teacher_nfe1_b1"] > 0
    assert "teacher_nfe8_success_rate" in metrics
    for n in (1, 64):  # whole rollouts at the teacher's own scheme: the parts add up to the loop
        parts = sum(metrics[f"{part}_ms_per_step_teacher_b{n}"] for part in ("policy", "simulator", "collector"))
        assert parts == pytest.approx(metrics[f"loop_ms_per_step_teacher_b{n}"], rel=0.1)  # loose: a loaded machine stretches the loop
    assert metrics["scheme_teacher"]["n_action_steps"] == 4 and metrics["scheme_teacher"]["warm_start"] == 0.3  # resolved


def lora_parameter_count(d_model: int, n_layers: int, n_experts: int, rank: int) -> int:
    """Every decoder block has a self- and a cross-attention with LoRA on q, k, v, out (d -> d each)."""
    return n_layers * 2 * 4 * n_experts * rank * (d_model + d_model)


def test_distill_corde_smoke_reuses_cached_demos_and_teacher(teacher_run):
    base, _, _ = teacher_run
    metrics, proc = run_cached("distill_corde", base, "corde")
    for key in ("success_rate", "task_entropy", "h_route", "h_post", "ppl", "params_experts", "params_router",
                "params_trunk", "latency_ms_nfe1", "teacher_success_rate", "teacher_task_entropy", "nfe",
                "n_action_steps", "warm_start"):
        assert key in metrics, key
    assert metrics["params_experts"] == lora_parameter_count(64, 2, 8, 3)  # the smoke run's K, rank and trunk
    assert (metrics["nfe"], metrics["n_action_steps"], metrics["warm_start"]) == (1, 1, 0.2)  # distill/corde.yaml
    demo = metrics["demo_routing"]  # Avoiding's demonstrator labels its stages: the router's alignment on the demos
    assert 0.0 <= demo["stage_nmi"] <= 1.0 and abs(sum(demo["stage_share"].values()) - 1) < 1e-6
    for picture in ("p_ce.png", "rollouts_by_expert.png", "expert_usage.png", "experts_by_demo_stage.png"):
        assert (base / "corde" / picture).stat().st_size > 1000, picture
    assert len(finished(base / "cache" / "teacher")) == 1  # the smoke teacher, trained once
    assert "corde" in proc.stdout
    # a rerun with another inference setting reuses the distilled experts: identical weights, identical
    # routing diagnostics (same seed, same batch), and no second CoRDE in the cache
    again, _ = run_cached("distill_corde", base, "corde_again", "distill.beta=0.5")
    assert len(finished(base / "cache" / "corde")) == 1
    assert again["h_post"] == metrics["h_post"] and again["fingerprints"] == metrics["fingerprints"]
    # the same teacher under the same evaluation settings: its summary read back from the store, not simulated
    assert not metrics["teacher_evaluation"]["reused"] and again["teacher_evaluation"] == {
        "fingerprint": metrics["teacher_evaluation"]["fingerprint"], "reused": True}
    assert again["teacher_success_rate"] == metrics["teacher_success_rate"]
    assert len(finished(base / "cache" / "evaluations")) == 1
    first = torch.load(base / "corde" / "corde.pt", weights_only=False)["state_dict"]
    second = torch.load(base / "corde_again" / "corde.pt", weights_only=False)["state_dict"]
    assert first.keys() == second.keys() and all(torch.equal(first[k], second[k]) for k in first)
    # the latency benchmark times teacher and CoRDE in one process, with quality beside each NFE
    out = base / "bench_corde"
    run_recipe("benchmark", "part=latency", f"checkpoint={base / 'teacher' / 'teacher.pt'}",
               f"corde_checkpoint={base / 'corde' / 'corde.pt'}", "budget=smoke", "latency.repeats=2",
               "latency.warmup=1", "latency.nfes=[1,64]", "latency.corde_nfes=[1,2]", f"hydra.run.dir={out}",
               f"cache_dir={base / 'cache'}")
    bench = json.loads((out / "metrics.json").read_text())
    assert bench["teacher_nfe64_over_corde_nfe1_b1"] > 1 and "corde_nfe2_success_rate" in bench
    assert bench["scheme_corde"]["n_action_steps"] == 1 and bench["scheme_corde"]["warm_start"] == 0.2
    assert bench["teacher_over_corde_policy_ms_per_step"] == pytest.approx(
        bench["latency_ms_per_step_teacher"] / bench["latency_ms_per_step_corde"])
    # the same CoRDE model at the other scheme of latency.corde_schemes: fresh plans, 4 actions, 2 calls
    fresh = bench["scheme_corde_fresh"]
    assert fresh["warm_start"] is None and fresh["n_action_steps"] == 4 and fresh["refine_start"] == 0.2
    assert bench["scheme_teacher"]["n_action_steps"] == 4  # the policy's own, resolved
    assert bench["teacher_over_corde_fresh_policy_ms_per_step"] == pytest.approx(
        bench["latency_ms_per_step_teacher"] / bench["latency_ms_per_step_corde_fresh"])
    report = "\n".join(latency_section(bench))
    assert "| corde_fresh | 2 calls per fresh plan (ddim), 4 actions per plan, no warm start | 1 |" in report
    # evaluate.py takes CoRDE's own sampling from its checkpoint; the command line still wins
    for name, extra in (("eval_corde", ()), ("eval_corde_nfe2", ("eval.nfe=2",))):
        run_recipe("evaluate", f"checkpoint={base / 'corde' / 'corde.pt'}", "budget=smoke", *extra,
                   f"hydra.run.dir={base / name}")
        got = json.loads((base / name / "metrics.json").read_text())
        assert got["sampler"] == "ddim" and got["fresh_start"] == 0.8 and got["nfe"] == (2 if extra else 1)


def test_one_step_corde_and_its_evidence_only_twin_share_one_bank_of_teacher_plans(teacher_run):
    base, _, _ = teacher_run
    common = ("distill=one_step", "eval_teacher=false", "eval.n_episodes=4", "distill.fuse_steps=5")
    corde, _ = run_cached("distill_corde", base, "one_step", *common)
    twin, _ = run_cached("distill_corde", base, "one_step_evidence", *common, "distill.lambda_max=0",
                         "distill.onpolicy_fraction=0.25", "distill.onpolicy_start=4", "distill.onpolicy_every=4",
                         "distill.onpolicy_episodes=2")  # on-policy rows: the student's replans, the teacher's plans
    assert (corde["n_action_steps"], corde["warm_start"], corde["nfe"]) == (4, 0.3, 1)
    assert corde["fingerprints"]["teacher_plans"] == twin["fingerprints"]["teacher_plans"]
    assert corde["fingerprints"]["corde"] != twin["fingerprints"]["corde"]
    assert len(finished(base / "cache" / "teacher_plans")) == 1
    bank = torch.load(next(finished(base / "cache" / "teacher_plans")[0].glob("*.pt")), weights_only=False)
    assert len(bank) == 64 and bank["teacher_plans"].shape[1] == 8 and 0 < bank["fresh_row"].sum() < 64


def test_a_changed_teacher_config_rebuilds_the_corde_that_depends_on_it(teacher_run):
    base, _, _ = teacher_run
    first, _ = run_cached("distill_corde", base, "corde_fp", "eval_teacher=false", "eval.n_episodes=2",
                          "distill.fuse_steps=30")  # with a fused router: its report reaches metrics.json
    other, _ = run_cached("distill_corde", base, "corde_fp_other_teacher", "eval_teacher=false", "eval.n_episodes=2",
                          "optim.steps=41")
    fused = first["fused_routing"]
    assert fused["steps"] == 30 and 0 <= fused["agreement"] <= 1 and 0 <= fused["rollout_agreement"] <= 1
    assert first["params_fused_router"] == first["params_router"] and "fused_routing" not in other
    assert first["fingerprints"]["teacher"] != other["fingerprints"]["teacher"]
    assert first["fingerprints"]["corde"] != other["fingerprints"]["corde"]  # keyed by its teacher's fingerprint
    assert first["fingerprints"]["concepts"] == other["fingerprints"]["concepts"]  # the encoder does not see it


def test_experts_benchmark_and_corde_checkpoint_evaluation(teacher_run):
    base, run_dir, _ = teacher_run
    out = base / "bench_experts"
    run_recipe("benchmark", "part=experts", f"checkpoint={run_dir / 'teacher.pt'}", "budget=smoke",
               "latency.repeats=2", "latency.warmup=1", f"hydra.run.dir={out}", f"cache_dir={run_dir.parent / 'cache'}")
    metrics = json.loads((out / "metrics.json").read_text())
    for b in (1, 64):
        assert metrics[f"loop_over_ensemble_b{b}"] == pytest.approx(metrics[f"loop_b{b}"] / metrics[f"ensemble_b{b}"])
        assert metrics[f"merged_over_teacher_b{b}"] == pytest.approx(metrics[f"merged_top1_b{b}"] / metrics[f"teacher_b{b}"])


def test_train_concepts_reports_nmi_for_each_kind(teacher_run):
    base, _, _ = teacher_run
    for kind, nmi in (("oracle", 1.0), ("none", 0.0)):  # the true phases; one uniform concept for every step
        metrics, _ = run_cached("train_concepts", base, f"concepts_{kind}", f"concepts={kind}")
        assert metrics["nmi_phase"] == pytest.approx(nmi, abs=1e-9)
        assert (base / f"concepts_{kind}" / "concepts.png").exists()
    metrics, _ = run_cached("train_concepts", base, "concepts_himacon", "concepts=himacon")
    assert metrics["concepts_used"] >= 1 and len(metrics["usage"]) == 8


def test_wandb_logger_offline(tmp_path):
    pytest.importorskip("wandb")
    run_recipe("train_teacher", "budget=smoke", "logger=wandb", "eval.n_episodes=2", "optim.steps=3",
               f"hydra.run.dir={tmp_path / 'run'}", f"cache_dir={tmp_path / 'cache'}", "progress=false",
               env={"WANDB_MODE": "offline", "WANDB_DIR": str(tmp_path)})
    assert list(tmp_path.rglob("offline-run-*")), "no offline W&B run written"


def test_bad_override_fails_with_a_clear_message(tmp_path):
    cmd = [sys.executable, str(ROOT / "recipes" / "benchmark.py"), "part=everything", f"hydra.run.dir={tmp_path}"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert proc.returncode != 0 and "part must be one of" in proc.stderr


def test_benchmark_table_runs_missing_cells_once_and_writes_the_report(teacher_run):
    base, _, _ = teacher_run
    report = base / "bench" / "results.md"
    args = ["part=table", "table.common=['budget=smoke']", "table.seeds=[0]", "table.jobs=1",
            "table.only=[diffusion_policy,beta0]", f"table.report={report}", f"table.figures={base / 'bench'}"]
    metrics, _ = run_cached("benchmark", base, "bench_run", *args)
    methods = OmegaConf.load(ROOT / "recipes" / "config" / "table" / "avoiding.yaml").methods
    assert metrics["finished"] == 2 and metrics["cells"] == len(methods) >= 16  # every method at seed 0
    text = report.read_text()
    assert "| Diffusion Policy (teacher) |" in text and "1/1" in text and "0/1" in text
    assert "| beta = 0 at inference | " in text and (base / "bench" / "benchmark_rollouts.png").stat().st_size > 1000
    logs = sorted((base / "cache" / "benchmark" / "cells").rglob("log.txt"))
    assert len(logs) == 2
    stamps = [p.stat().st_mtime_ns for p in logs]
    again, _ = run_cached("benchmark", base, "bench_rerun", *args)  # every cell cached: nothing runs again
    assert again["finished"] == 2 and [p.stat().st_mtime_ns for p in logs] == stamps


def test_distill_vdd_smoke_writes_metrics_and_a_reusable_checkpoint(teacher_run):
    base, _, _ = teacher_run
    metrics, proc = run_cached("distill_vdd", base, "vdd_run")
    for key in ("success_rate", "task_entropy", "h_route", "h_post", "ppl", "params_trainable", "latency_ms"):
        assert key in metrics, key
    assert (base / "vdd_run" / "vdd.pt").exists() and (base / "vdd_run" / "rollouts.npz").exists()
    again, _ = run_cached("distill_vdd", base, "vdd_rerun")
    first, second = (base / "vdd_run" / "vdd.pt").read_bytes(), (base / "vdd_rerun" / "vdd.pt").read_bytes()
    assert first == second  # the cached model, not a new one
    assert "VDD: success" in proc.stdout
    assert metrics["params_trainable"] == metrics["params_total"]  # its own network, all of it trained
    on_trunk, _ = run_cached("distill_vdd", base, "vdd_trunk_run", "vdd=trunk")
    assert on_trunk["fingerprints"]["teacher"] == metrics["fingerprints"]["teacher"]
    assert on_trunk["fingerprints"]["vdd"] != metrics["fingerprints"]["vdd"]
    assert 0 < on_trunk["params_trainable"] < on_trunk["params_total"] / 2  # LoRA, stds and gate on a frozen trunk
    for m in (metrics, on_trunk):  # the gate's likeliest component along the rollouts
        usage = m["rollout_routing"]["usage"]
        assert len(usage) == 8 and abs(sum(usage) - 1) < 1e-6 and "stage_nmi" in m["rollout_routing"]
    run_recipe("evaluate", f"checkpoint={base / 'vdd_trunk_run' / 'vdd.pt'}", "budget=smoke", "gate=argmax",
               f"hydra.run.dir={base / 'vdd_argmax'}")
    assert json.loads((base / "vdd_argmax" / "metrics.json").read_text())["method"] == "vdd"
    wrong = subprocess.run([sys.executable, str(ROOT / "recipes" / "evaluate.py"), f"checkpoint={base / 'teacher' / 'teacher.pt'}",
                            "budget=smoke", "gate=argmax", f"hydra.run.dir={base / 'gate_on_teacher'}"],
                           capture_output=True, text=True, cwd=ROOT, timeout=300)
    assert wrong.returncode != 0 and "only a VDD checkpoint takes a gate" in wrong.stderr


@pytest.mark.parametrize("recipe", ["distill_corde", "train_teacher"])
def test_bad_settings_fail_before_anything_is_built(tmp_path, recipe):
    for override, needle in (("eval.sampler=ddmi", "eval.sampler=ddmi"), ("eval.nfe=0", "eval.nfe=0"),
                             ("eval.seeds=[]", "eval.seeds=[]"), ("eval.n_episodes=0", "eval.n_episodes=0")):
        cmd = [sys.executable, str(ROOT / "recipes" / f"{recipe}.py"), override, f"cache_dir={tmp_path / 'cache'}",
               f"hydra.run.dir={tmp_path / 'run'}", "budget=smoke"]
        proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
        assert proc.returncode != 0 and needle in proc.stderr, (override, proc.stderr[-2000:])
        assert not (tmp_path / "cache").exists()  # failed before demos or a teacher were made


def test_the_second_task_trains_and_evaluates_through_the_same_recipes(tmp_path):
    """The tiny MuJoCo reach task: one module plus one config file, through the same recipes."""
    common = ("task=reach", "budget=smoke", f"cache_dir={tmp_path / 'cache'}", "progress=false")
    run_recipe("train_teacher", *common, "env.max_steps=30", f"hydra.run.dir={tmp_path / 'teacher'}")
    teacher = json.loads((tmp_path / "teacher" / "metrics.json").read_text())
    assert teacher["task"] == "reach" and teacher["demo_success_rate"] == 1.0 and teacher["demo_modes_present"] == 2
    assert teacher["mean_episode_length"] <= 30  # env.max_steps reached the env
    run_recipe("distill_corde", *common, "env.max_steps=30", "concepts=oracle", "concepts.n_concepts=2",
               f"hydra.run.dir={tmp_path / 'corde'}")
    corde = json.loads((tmp_path / "corde" / "metrics.json").read_text())
    assert corde["task"] == "reach" and corde["n_episodes"] == 8 and corde["mean_episode_length"] <= 30
    assert corde["fingerprints"]["teacher"] == teacher["fingerprints"]["teacher"]  # the same cached teacher
    assert len(corde["rollout_routing"]["usage"]) == 8 and (tmp_path / "corde" / "rollouts_by_expert.png").exists()
    assert sum(corde["rollout_routing"]["usage"]) == pytest.approx(1.0)


@pytest.mark.parametrize("recipe", ["train_teacher", "distill_corde", "distill_vdd", "evaluate", "make_demos",
                                    "train_concepts", "benchmark"])
def test_every_recipe_takes_logger_device_budget_and_run_dir(recipe, tmp_path):
    from hydra import compose, initialize_config_dir

    from corde_rl.config import validate_config

    overrides = ["logger=wandb", "device=cpu", "budget=smoke", f"hydra.run.dir={tmp_path}"]
    if recipe == "evaluate":
        overrides.append("checkpoint=x.pt")
    with initialize_config_dir(config_dir=str(ROOT / "recipes" / "config"), version_base="1.3"):
        cfg = compose(config_name=recipe, overrides=overrides[:-1], return_hydra_config=False)
    assert cfg.logger.backend == "wandb" and cfg.device == "cpu" and cfg.eval.n_episodes == 8
    validate_config(cfg)


def test_hdf5_export_then_training_from_the_file(tmp_path):
    """make_demos writes robomimic-style HDF5; train_teacher trains from that file (keyed by its content)."""
    common = ("task=reach", "budget=smoke", f"cache_dir={tmp_path / 'cache'}", "progress=false")
    file = tmp_path / "reach.hdf5"
    run_recipe("make_demos", *common, f"export_hdf5={file}", f"hydra.run.dir={tmp_path / 'demos'}")
    made = json.loads((tmp_path / "demos" / "metrics.json").read_text())
    run_recipe("train_teacher", *common, f"data.hdf5={file}", f"hydra.run.dir={tmp_path / 'teacher'}")
    teacher = json.loads((tmp_path / "teacher" / "metrics.json").read_text())
    assert teacher["demo_n_steps"] == made["n_steps"] and teacher["demo_hdf5"] == str(file)
    assert len(finished(tmp_path / "cache" / "demos")) == 2  # the scripted set and the file's own


def test_metaworld_mt10_through_the_recipes(tmp_path):
    """task=mt10: per-task success for the teacher and CoRDE, and which experts serve which task."""
    pytest.importorskip("metaworld")
    common = ("task=mt10", "budget=smoke", "env.max_steps=150", "eval.n_episodes=10", f"cache_dir={tmp_path / 'cache'}",
              "progress=false")
    run_recipe("distill_corde", *common, f"hydra.run.dir={tmp_path / 'corde'}")
    m = json.loads((tmp_path / "corde" / "metrics.json").read_text())
    names = ["reach-v3", "push-v3", "pick-place-v3", "door-open-v3", "drawer-open-v3", "drawer-close-v3",
             "button-press-topdown-v3", "peg-insert-side-v3", "window-open-v3", "window-close-v3"]
    for prefix in ("", "teacher_"):
        per = m[f"{prefix}success_rate_per_task"]
        assert list(per) == names and m[f"{prefix}success_rate"] == pytest.approx(np.mean(list(per.values())))
    usage = m["rollout_routing"]["usage_per_task"]
    assert list(usage) == names and all(sum(row) == pytest.approx(1.0) for row in usage.values())
    assert m["mean_episode_length"] <= 150 and (tmp_path / "corde" / "experts_by_task.png").exists()
    concepts = m["rollout_routing"]["concepts_per_task"]  # mean p(c|o) over each task's demo windows
    assert list(concepts) == names and all(sum(row) == pytest.approx(1.0, abs=1e-4) for row in concepts.values())
    assert (tmp_path / "corde" / "concepts_experts_tasks.png").stat().st_size > 1000

    # incremental experts on the same cache (the new tasks by index): its retrain-all route is the model
    # distill_corde just made
    run_recipe("distill_incremental", *common, "incremental.new_tasks=[7,8,9]", f"hydra.run.dir={tmp_path / 'inc'}")
    inc = json.loads((tmp_path / "inc" / "metrics.json").read_text())
    assert inc["fingerprints"]["corde_retrain_all"] == m["fingerprints"]["corde"]
    assert inc["new_tasks"] == names[-3:] and inc["old_tasks"] == names[:-3]
    assert inc["forgetting"] == pytest.approx(inc["base"]["old_tasks_success"] - inc["incremental"]["old_tasks_success"])
    assert (inc["base"]["n_experts"], inc["incremental"]["n_experts"]) == (6, 8)
    assert inc["lifelong"]["bwt"] == pytest.approx(-inc["forgetting"])
    assert inc["lifelong"]["fwt"] == pytest.approx((inc["base"]["old_tasks_success"]
                                                    + inc["incremental"]["new_tasks_success"]) / 2)
    base, _ = load_checkpoint(tmp_path / "inc" / "corde_base.pt")
    grown, _ = load_checkpoint(tmp_path / "inc" / "corde_incremental.pt")
    for old_layer, new_layer in zip(base.experts.lora_layers, grown.experts.lora_layers, strict=True):
        assert torch.equal(old_layer.lora_b, new_layer.lora_b[:6])  # the old experts, frozen
    assert inc["params_added"] == sum(p[6:].numel() for p in grown.experts.lora_parameters()) + 2 * 129
    assert inc["steps_over_retrain_all"] == pytest.approx(0.3)


def test_retrain_rebuilds_only_the_kinds_it_names(tmp_path):
    common = ("budget=smoke", f"cache_dir={tmp_path / 'cache'}", "progress=false", "eval.n_episodes=2",
              "eval_teacher=false")
    run_recipe("distill_corde", *common, f"hydra.run.dir={tmp_path / 'a'}")
    built = {k: sorted(p.stat().st_mtime_ns for p in finished(tmp_path / "cache" / k))
             for k in ("demos", "teacher", "concepts", "corde")}
    run_recipe("distill_corde", *common, "retrain=[corde]", f"hydra.run.dir={tmp_path / 'b'}")
    again = {k: sorted(p.stat().st_mtime_ns for p in finished(tmp_path / "cache" / k)) for k in built}
    assert {k for k in built if built[k] != again[k]} == {"corde"}


def test_torchrun_with_two_ranks_runs_the_main_recipe(tmp_path):
    """The README's data-parallel command: 2 gloo ranks, one metrics.json from rank 0 with world_size 2."""
    out = tmp_path / "ddp"
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc_per_node", "2",
           str(ROOT / "recipes" / "distill_corde.py"), "budget=smoke", f"cache_dir={tmp_path / 'cache'}",
           f"hydra.run.dir={out}", "progress=false", "eval.n_episodes=2", "eval_teacher=false"]
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=600,
                          env={**os.environ, "OMP_NUM_THREADS": "1"})
    assert proc.returncode == 0, proc.stderr[-3000:]
    metrics = json.loads((out / "metrics.json").read_text())
    assert metrics["world_size"] == 2 and metrics["artefacts"]["corde"]["fingerprint"]
    manifest = json.loads(next((tmp_path / "cache" / "corde").glob("*/artefact.json")).read_text())
    assert manifest["world_size"] == 2


def test_incremental_new_tasks_by_index_name_an_index_out_of_range():
    """A task index past the suite's end is a clear error naming the range, before anything is built."""
    pytest.importorskip("metaworld")
    import importlib.util

    spec = importlib.util.spec_from_file_location("distill_incremental", ROOT / "recipes" / "distill_incremental.py")
    recipe = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(recipe)
    cfg = OmegaConf.create({"task": {"name": "mt10"}, "env": {}, "incremental": {"new_tasks": [9, "reach-v3"]}})
    recipe.resolve_new_tasks(cfg)
    assert list(cfg.incremental.new_tasks) == ["window-close-v3", "reach-v3"]
    cfg.incremental.new_tasks = [10]
    with pytest.raises(ValueError, match=r"index 10 is not a task of 'mt10' \(it has 10: 0 to 9\)"):
        recipe.resolve_new_tasks(cfg)
