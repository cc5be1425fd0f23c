"""A multi-task suite's section of docs/results.md: success per task and method, routing per task,
incremental experts, from the benchmark's finished cells."""
import datetime
import shutil
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from corde_rl.benchmark.report import by_method, code_note, fmt, label, mean_std, scheme  # noqa: E402

METHODS = ("diffusion_policy", "vdd", "evidence_only", "corde")
ROUTES = {"base": "CoRDE on the old tasks (base, K experts)", "incremental": "+ K' experts grown, old experts frozen",
          "retrain_all": "retrain all: K + K' experts on every task"}


def protocol(task) -> tuple[str, str]:
    """(the starts a suite's evaluation runs from, whose success check it uses), for the section's text."""
    if task.name.startswith("libero"):
        return "LIBERO's 50 fixed initial states per task", "LIBERO's own check (the BDDL goal predicates)"
    return "held-out goal variations", "Meta-World's own check"


def per_task_stat(rows: list[dict], name: str):
    return mean_std([{"v": r["success_rate_per_task"][name]} for r in rows if name in r.get("success_rate_per_task", {})],
                    "v")


def plot_per_task(grouped: dict, tasks: list[str], path: Path) -> Path:
    names = [m for m in METHODS if grouped.get(m)]
    fig, ax = plt.subplots(figsize=(12, 3.8))
    width = 0.8 / max(len(names), 1)
    for i, m in enumerate(names):
        stats = [per_task_stat(grouped[m], t) or (np.nan, 0.0) for t in tasks]
        ax.bar(np.arange(len(tasks)) + i * width, [s[0] for s in stats], width, yerr=[s[1] for s in stats],
               capsize=2, label=label(m))
    ax.set_xticks(np.arange(len(tasks)) + 0.4 - width / 2, [t.removesuffix("-v3") for t in tasks], rotation=25,
                  ha="right", fontsize=8)
    ax.set_ylim(0, 1.05)
    ax.set_ylabel("success")
    ax.legend(fontsize=7, ncol=len(names))
    ax.set_title("success per task (mean ± std over seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def incremental_lines(rows: list[dict], n_seeds: int) -> list[str]:
    if not rows:
        return ["No incremental cell finished yet (`distill_incremental`).", ""]
    r0 = rows[0]
    lines = [f"Old tasks: {', '.join(r0['old_tasks'])}; new tasks: {', '.join(r0['new_tasks'])} "
             f"({len(rows)}/{n_seeds} seeds; each route evaluated on every task).", "",
             "| route | experts | old tasks | new tasks | all tasks | training s | training steps |",
             "|---|---|---|---|---|---|---|"]
    for route, text in ROUTES.items():
        sub = [r[route] for r in rows if route in r]
        if not sub:
            continue
        seconds = mean_std(sub, "train_seconds")
        lines.append(f"| {text} | {sub[0]['n_experts']} | {fmt(mean_std(sub, 'old_tasks_success'))} | "
                     f"{fmt(mean_std(sub, 'new_tasks_success'))} | {fmt(mean_std(sub, 'success_rate'))} | "
                     f"{fmt(seconds, 0)} | {sub[0].get('train_steps') or '—'} |")
    lines += ["", f"- forgetting (old-task success, base − after growth): {fmt(mean_std(rows, 'forgetting'))} "
              "(acceptance ≤ 0.03)",
              f"- new-task success of the grown model / retraining all: {fmt(mean_std(rows, 'new_over_retrain_all'), 2)} "
              "(acceptance ≥ 0.90)",
              f"- training time of the growth / retraining all: {fmt(mean_std(rows, 'time_over_retrain_all'), 2)} "
              f"(steps {r0.get('steps_over_retrain_all', float('nan')):.2f}; acceptance ≤ 0.33)",
              f"- parameters added: {r0['params_added']:,} (the base model's experts: {r0['params_base_experts']:,})", ""]
    return lines


def multitask_section(task, results: dict, *, seeds, figures: Path, command: str, cell_dirs: dict | None = None,
                      analysis: Path | None = None) -> str:
    grouped = by_method(results)
    tasks, n_seeds = list(task.groups), len(list(seeds))
    figures.mkdir(parents=True, exist_ok=True)
    names = [m for m in METHODS if grouped.get(m)]
    episodes = sorted({int(m["n_episodes"]) for m in results.values() if "n_episodes" in m})
    lines = [f"# {task.title}", "",
             f"Written by `{command}` on {datetime.date.today().isoformat()} from the benchmark's finished cells (one "
             f"method at one seed each: distillation seed and evaluation seed, {'/'.join(map(str, episodes)) or '?'} "
             f"rollouts = {len(tasks)} tasks in turn over {protocol(task)[0]}; one teacher and one concept encoder, "
             "seed 0; identical demos and step budgets; the distilled methods share the teacher's trunk, K and LoRA "
             "settings: VDD's Gaussian components are LoRA experts on the trunk, each mean an expert's one-call plan, "
             f"its gate CoRDE's router network). Success is {protocol(task)[1]}; "
             "the macro mean weighs every task alike.", "", *code_note(results),
             "| task | " + " | ".join(label(m) for m in names) + " |", "|---|" + "---|" * len(names)]
    for t in tasks:
        lines.append(f"| {t} | " + " | ".join(fmt(per_task_stat(grouped[m], t)) for m in names) + " |")
    lines += ["| **macro mean** | " + " | ".join(f"**{fmt(mean_std(grouped[m], 'success_rate'))}**" for m in names) + " |",
              "| seeds | " + " | ".join(f"{len(grouped[m])}/{n_seeds}" for m in names) + " |",
              "| execution | " + " | ".join(scheme(grouped[m]) for m in names) + " |", ""]
    if names:
        bars = plot_per_task(grouped, tasks, figures / f"{task.name}_per_task.png")
        lines += [f"![success per task and method]({bars.name})", ""]
    lines += ["## Routing (H_route, H_post, PPL, smallest expert: 4096 training windows; rollout PPL, NMI: the "
              "active expert along each cell's rollouts; mean ± std over cells)", "",
              "| method | H_route | H_post | PPL | smallest expert | rollout PPL | NMI(active expert, task) | trainable params |",
              "|---|---|---|---|---|---|---|---|"]
    for m in [m for m in names if m != "diffusion_policy"]:
        rows = grouped[m]
        rollouts = [r.get("rollout_routing") or {} for r in rows]
        lines.append(f"| {label(m)} | {fmt(mean_std(rows, 'h_route'), 2)} | {fmt(mean_std(rows, 'h_post'), 2)} | "
                     f"{fmt(mean_std(rows, 'ppl'), 2)} | {fmt(mean_std(rows, 'usage_min'))} | "
                     f"{fmt(mean_std(rollouts, 'ppl'), 2)} | {fmt(mean_std(rollouts, 'task_nmi'), 2)} | "
                     f"{rows[0].get('params_trainable', 0):,} |")
    pictures = (("corde", "experts_by_task.png", "", "CoRDE: which experts serve which task (rollouts, seed 0)"),
                ("corde", "p_ce.png", "", "CoRDE: the learnt P_CE(z|c), concepts × experts"),
                ("vdd", "experts_by_task.png", "vdd_",
                 "VDD: which components serve which task (the gate's likeliest, rollouts, seed 0)"))
    for method, picture, prefix, caption in pictures:
        source = (cell_dirs or {}).get(method)
        if source is not None and (Path(source) / picture).exists():
            target = figures / f"{task.name}_{prefix}{picture}"
            shutil.copyfile(Path(source) / picture, target)
            lines += ["", f"![{caption}]({target.name})"]
    lines += ["", "## Incremental experts", ""] + incremental_lines(grouped.get("incremental", []), n_seeds)
    if analysis is not None and Path(analysis).exists():
        lines += ["## Analysis", "", f"(from {Path(analysis).name}, written by hand for the run it names)", "",
                  Path(analysis).read_text().strip(), ""]
    missing = [f"{m} seed {s}" for m in sorted(set(grouped) | set(METHODS) | {"incremental"}) for s in seeds
               if s not in [r["_cell_seed"] for r in grouped.get(m, [])]]
    return "\n".join(lines + ["## Cells not run yet", "", ", ".join(missing) if missing else "none", ""])
