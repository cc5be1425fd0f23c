"""docs/results.md from the benchmark's finished cells and its latency run: tables and pictures."""
import datetime
import re
from pathlib import Path
from typing import NamedTuple

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from corde_rl.evaluation.rollouts import load_rollouts  # noqa: E402

LABELS = {"diffusion_policy": "Diffusion Policy (teacher)", "vdd": "VDD", "evidence_only": "Distill-MoE (evidence only)",
          "corde": "CoRDE", "identity_pce": "identity P_CE", "fixed_lambda": "fixed lambda",
          "router_e2e": "router without responsibility supervision", "beta0": "beta = 0 at inference",
          "evidence_only_random_b": "evidence only, random LoRA B", "paper": "the paper's configuration",
          "no_assignment": "no assignment start (P_CE random, EM from step 0)",
          "score_evidence": "score-unit evidence (not relative)", "oracle_concepts": "oracle concepts (phase labels)",
          "oracle_no_assignment": "oracle concepts, no assignment start",
          "diffusion_policy_fresh": "Diffusion Policy (teacher), fresh plans", "corde_fresh": "CoRDE, fresh plans",
          "diffusion_policy_fresh_correlated": "Diffusion Policy (teacher), fresh plans, correlated noise",
          "corde_fresh_correlated": "CoRDE, fresh plans, correlated noise",
          "diffusion_policy_corde_scheme": "Diffusion Policy (teacher) at CoRDE's scheme",
          "corde_teacher_cadence": "CoRDE at the teacher's cadence (not trained for it)",
          "corde_cadence": "CoRDE distilled for the teacher's cadence (distill=cadence)",
          "diffusion_policy_cadence": "Diffusion Policy (teacher) at distill=cadence's scheme",
          "corde_one_step": "one-step CoRDE (distill=one_step, energy score on the teacher's plans)",
          "evidence_only_one_step": "one-step Distill-MoE (distill=one_step, evidence only)",
          "diffusion_policy_one_step": "Diffusion Policy (teacher) at distill=one_step's scheme"}
# the paper's ablation figures (its hardware and data), never ours; per-task figures: Task.paper_figures
PAPER_PPL = {"corde": 3.6, "identity_pce": 2.3, "fixed_lambda": 1.4, "evidence_only": 2.9, "router_e2e": 1.1}
MAIN = ("diffusion_policy", "vdd", "evidence_only", "corde")
ABLATIONS = ("corde", "evidence_only", "no_assignment", "score_evidence", "paper", "identity_pce", "oracle_concepts",
             "oracle_no_assignment", "fixed_lambda", "evidence_only_random_b", "router_e2e", "beta0")
# the same models, every plan from noise (no warm start), with independent or AR(1)-correlated plan noise
FRESH = ("diffusion_policy_fresh", "corde_fresh", "diffusion_policy_fresh_correlated", "corde_fresh_correlated")
# each policy at its own default scheme and at the other's
LIKE_FOR_LIKE = ("diffusion_policy", "diffusion_policy_corde_scheme", "corde", "corde_teacher_cadence", "corde_cadence",
                 "diffusion_policy_cadence", "corde_one_step", "evidence_only_one_step", "diffusion_policy_one_step")


def by_method(results: dict) -> dict:
    """{cell: metrics} -> {method: [metrics of each finished seed, by seed]}."""
    out = {}
    for cell, metrics in sorted(results.items(), key=lambda item: (item[0].method, item[0].seed)):
        out.setdefault(cell.method, []).append(metrics | {"_cell_seed": cell.seed})
    return out


class MeanStd(NamedTuple):
    mean: float
    std: float
    n: int


def mean_std(rows: list[dict], key: str) -> MeanStd | None:
    values = [r[key] for r in rows if r.get(key) is not None]
    return MeanStd(float(np.mean(values)), float(np.std(values)), len(values)) if values else None


def fmt(stat, digits: int = 3) -> str:
    """mean ± std over seeds; one seed: its value alone (no spread to show)."""
    if stat is None:
        return "—"
    return f"{stat[0]:.{digits}f}" if getattr(stat, "n", 2) == 1 else f"{stat[0]:.{digits}f} ± {stat[1]:.{digits}f}"


def label(method: str) -> str:
    return LABELS.get(method, method)


def scheme(rows: list[dict]) -> str:
    """The execution scheme a method's rows were evaluated with (calls per plan, actions per plan, warm start)."""
    if not rows:
        return "—"
    r = rows[0]
    calls = int(r.get("calls_per_plan", r.get("nfe")) or 0)  # a summary's nfe counts the refinement call
    warm = r.get("warm_start")
    return (f"{calls} call{'s' if calls != 1 else ''} per fresh plan ({r.get('sampler', '?')}), "
            f"{r.get('n_action_steps', '?')} action{'s' if r.get('n_action_steps') != 1 else ''} per plan, "
            + (f"warm start {warm}" if warm else "no warm start")
            + (f", plan noise AR(1) rho {r['noise_persistence']}" if r.get("noise_persistence") is not None else ""))


def nested_stat(rows: list[dict], outer: str, key: str):
    return mean_std([r.get(outer) or {} for r in rows], key)


def plot_bars(grouped: dict, methods, path: Path) -> Path:
    fig, axes = plt.subplots(1, 2, figsize=(11, 3.8))
    names = [m for m in methods if m in grouped]
    for ax, key, title in zip(axes, ("success_rate", "task_entropy"), ("success rate", "task entropy")):
        stats = [mean_std(grouped[m], key) for m in names]
        ax.bar(range(len(names)), [s[0] for s in stats], yerr=[s[1] for s in stats], capsize=4,
               color=plt.get_cmap("tab10")(np.arange(len(names)) % 10))
        ax.set_xticks(range(len(names)), [label(m) for m in names], rotation=30, ha="right", fontsize=8)
        ax.set_ylim(0, 1)
        ax.set_title(f"{title} (mean ± std over seeds)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def plot_rollout_grid(task, rollout_files: dict, path: Path, max_paths: int = 200) -> Path | None:
    """One panel per method: its first seed's rollouts, successes coloured by mode, failures red."""
    if not rollout_files:
        return None
    n = len(rollout_files)
    fig, axes = plt.subplots(1, n, figsize=(3.2 * n, 4.2), squeeze=False)
    n_modes = task.n_modes or 1
    cmap = plt.get_cmap("tab20", n_modes)
    for ax, (method, file) in zip(axes[0], rollout_files.items()):
        paths, success, modes = load_rollouts(file)
        task.draw_scene(ax)
        ax.set_aspect("equal")
        for p, ok, m in list(zip(paths, success, modes))[:max_paths]:
            ax.plot(p[:, 0], p[:, 1], color=cmap(int(m) % n_modes) if ok else "red", lw=0.6, alpha=0.6 if ok else 0.8)
        ax.set_title(f"{label(method)}\nsuccess {np.mean(success):.2f}", fontsize=8)
        ax.set_xlabel("")
        ax.set_ylabel("")
    fig.tight_layout()
    fig.savefig(path, dpi=100)
    plt.close(fig)
    return path


def comparisons(grouped: dict) -> list[str]:
    """CoRDE against each baseline, in words, from the means (a loss is said as plainly as a win)."""
    mine = {k: mean_std(grouped.get("corde", []), k) for k in ("success_rate", "task_entropy")}
    if mine["success_rate"] is None:
        return []
    lines = []
    for m in MAIN[:-1]:
        theirs = {k: mean_std(grouped.get(m, []), k) for k in mine}
        if theirs["success_rate"] is None:
            continue
        parts = []
        for key, word in (("success_rate", "success"), ("task_entropy", "entropy")):
            delta = mine[key][0] - theirs[key][0]
            parts.append(f"{word} {'+' if delta >= 0 else '−'}{abs(delta):.3f} "
                         f"({verdict(delta, mine[key][1], theirs[key][1])})")
        lines.append(f"- CoRDE vs {label(m)}: " + ", ".join(parts))
    return lines + ["", "(\"beats\" / \"loses to\": the difference exceeds both spreads; \"within the spread\" "
                    "otherwise. The teacher's spread is over evaluation seeds of one model; a distilled method's "
                    "over distillation seeds, each with its own evaluation seed.)", ""]


def verdict(delta: float, spread_a: float, spread_b: float) -> str:
    """'beats it' / 'loses to it' only where |delta| exceeds both spreads, else 'within the spread'."""
    if abs(delta) <= max(spread_a, spread_b):
        return "within the spread"
    return "beats it" if delta > 0 else "loses to it"


def latency_section(latency: dict | None) -> list[str]:
    if not latency:
        return ["No latency run recorded yet: `python recipes/benchmark.py part=latency` (it takes the seed-0 "
                "checkpoints of the cells) writes it.", ""]
    batches = latency.get("batch_sizes", [1, 64])
    git = latency.get("git") or {}
    commit = f"commit {str(git['commit'])[:10]}{', dirty' if git.get('dirty') else ''}; " if git.get("commit") else ""
    lines = [f"`python recipes/benchmark.py part=latency` ({latency.get('date', '?')}; {commit}{latency['device']}, "
             f"{latency['threads']} threads; one chunk from noise, median of {latency.get('repeats', '?')} calls; "
             f"success / entropy over {latency.get('quality_episodes', '?')} rollouts at that NFE"
             + (f"; CoRDE: `{latency['corde_checkpoint']}`" if latency.get("corde_checkpoint") else "") + "):", "",
             "| policy | NFE | " + " | ".join(f"ms, batch {b}" for b in batches) + " | success | task entropy |",
             "|---|---|" + "---|" * len(batches) + "---|---|"]
    for name in ("teacher", "corde", "vdd"):
        for row in latency.get("tables", {}).get(name, []):
            cells = " | ".join(f"{row.get(f'b{b}', float('nan')):.2f}" for b in batches)
            quality = (f"{row['success_rate']:.3f} ± {row['success_rate_std']:.3f} | "
                       f"{row['task_entropy']:.3f} ± {row['task_entropy_std']:.3f}") if "success_rate" in row else "— | —"
            run = row.get("nfe_run", row["nfe"])  # the calls a plan really took (a fresh start caps the chain)
            nfe = f"{run}" if run == row["nfe"] else f"{run} (asked {row['nfe']}; capped by the fresh start)"
            lines.append(f"| {name} | {nfe} | {cells} | {quality} |")
    lines.append("")
    for b in batches:
        ratio = latency.get(f"teacher_nfe64_over_corde_nfe1_b{b}")
        if ratio is not None:
            lines.append(f"- teacher (NFE 64) / CoRDE (NFE 1) at batch {b}: **{ratio:.1f}x** per chunk "
                         "(paper, Pushing: 21x)")
    lines += one_call_lines(latency, batches)
    return lines + [""] + step_cost_section(latency)


def one_call_lines(latency: dict, batches) -> list[str]:
    """A one-call CoRDE plan against one teacher call (the teacher's NFE-1 plan), fused and exact routing."""
    lines = []
    for b in batches:
        teacher, corde = latency.get(f"latency_ms_teacher_nfe1_b{b}"), latency.get(f"latency_ms_corde_nfe1_b{b}")
        if not teacher or corde is None:
            continue
        exact = latency.get(f"latency_ms_corde_exact_nfe1_b{b}")
        route = latency.get(f"latency_ms_corde_route_b{b}")
        lines.append(f"- one CoRDE plan at NFE 1 / one teacher call at batch {b}: **{corde / teacher:.2f}x** "
                     f"({corde:.3f} against {teacher:.3f} ms" + (f"; routing alone {route:.3f} ms" if route else "")
                     + (f"; routed by the exact rule instead of the fused router {exact:.3f} ms, {exact / teacher:.2f}x"
                        if exact else "") + ")")
    return lines


def step_cost_names(latency: dict) -> list[str]:
    """The policies (and CoRDE schemes) a latency run timed per control step."""
    return [k.removeprefix("scheme_") for k in latency if k.startswith("scheme_")]


def step_cost_section(latency: dict) -> list[str]:
    """ms per control step of whole rollouts at each policy's (or CoRDE scheme's) execution scheme."""
    names = step_cost_names(latency)
    if not names:
        return []
    envs = sorted({int(m.group(1)) for k in latency if (m := re.search(r"^loop_ms_per_step_.+_b(\d+)$", k))})
    lines = ["Per control step (whole rollouts at each policy's execution scheme, median of "
             f"{latency.get('rollout_rounds', '?')}; ms per step of the batched env):", "",
             "| policy | scheme | envs | policy compute | simulator | collector, rest | whole loop | teacher / it (policy) |",
             "|---|---|---|---|---|---|---|---|"]
    for name in names:
        for n in envs:
            if f"loop_ms_per_step_{name}_b{n}" not in latency:
                continue
            parts = " | ".join(f"{latency[f'{part}_ms_per_step_{name}_b{n}']:.3f}"
                               for part in ("policy", "simulator", "collector", "loop"))
            ratio = (latency[f"policy_ms_per_step_teacher_b{n}"] / latency[f"policy_ms_per_step_{name}_b{n}"]
                     if f"policy_ms_per_step_teacher_b{n}" in latency else float("nan"))
            lines.append(f"| {name} | {scheme([latency[f'scheme_{name}']])} | {n} | {parts} | {ratio:.1f}x |")
    return lines + [""]


def code_note(results: dict) -> list[str]:
    """Lines that say, above a table, which code built its cells: per recipe its code hash (the identity that
    decides reuse), the commits the cells ran at (provenance), and a warning where one recipe's cells come
    from more than one version of its code or were reused from other code (reuse_stale); [] when no cell
    records its code."""
    by_recipe, commits = {}, set()
    for cell, m in results.items():
        code = m.get("code") or {}
        if not code:
            continue
        by_recipe.setdefault(cell.recipe, {}).setdefault(code.get("source", "?"), []).append(f"{cell.method}/{cell.seed}")
        git = code.get("git") or {}
        if git.get("commit"):
            commits.add(str(git["commit"])[:10] + (" (dirty)" if git.get("dirty") else ""))
    stale = sorted(f"{c.method}/{c.seed}" for c, m in results.items() if m.get("stale_cell") or m.get("stale_artefacts"))
    mixed = {recipe: versions for recipe, versions in by_recipe.items() if len(versions) > 1}
    lines = []
    if by_recipe and not mixed:
        codes = "; ".join(f"{recipe} {next(iter(v))}" for recipe, v in sorted(by_recipe.items()))
        lines.append(f"Every cell below was built by one version of its recipe's code ({codes}), run at "
                     f"commit{'s' if len(commits) > 1 else ''} {', '.join(sorted(commits)) or '?'}.")
    elif mixed:
        lines.append("**Warning: cells below come from different versions of their recipe's code**: " + "; ".join(
            f"{recipe} {v}: {', '.join(sorted(c))}" for recipe, versions in sorted(mixed.items())
            for v, c in sorted(versions.items())) + ".")
    if stale:
        lines.append(f"**Reused from other code (reuse_stale), not rebuilt: {', '.join(stale)}.**")
    return lines + ([""] if lines else [])


def write_report(task, results: dict, *, seeds, latency: dict | None, report: Path, figures: Path, command: str,
                 cell_dirs: dict | None = None, analysis: Path | None = None) -> Path:
    """Writes the Markdown report (and its pictures) from whatever cells have finished."""
    grouped = by_method(results)
    figures.mkdir(parents=True, exist_ok=True)
    n_seeds = len(list(seeds))
    episodes = sorted({int(m["n_episodes"]) for m in results.values() if "n_episodes" in m})
    lines = ["# Results", "",
             f"Written by `{command}` on {datetime.date.today().isoformat()} from the benchmark's finished cells "
             f"(one method at one seed each: distillation seed and evaluation seed, {'/'.join(map(str, episodes)) or '?'} "
             "rollouts; one teacher and "
             "one concept encoder, seed 0, for every method; identical data, trunk, K = 8, LoRA settings and "
             "step budgets). Rerun the command to fill missing cells; finished ones are cached under "
             "`cache/benchmark/cells` and reused. The paper's figures (its hardware and human data, "
             "as printed in the paper) stand in their own columns: they are not ours.", "",
             f"## {task.title}: success and task entropy", "", *code_note(results),
             "| method | success | task entropy | execution | seeds | paper success | paper entropy |",
             "|---|---|---|---|---|---|---|"]
    for m in MAIN:
        rows = grouped.get(m, [])
        paper = task.paper_figures.get(m)
        lines.append(f"| {label(m)} | {fmt(mean_std(rows, 'success_rate'))} | {fmt(mean_std(rows, 'task_entropy'))} | "
                     f"{scheme(rows)} | {len(rows)}/{n_seeds} | {paper[0] if paper else '—'} | "
                     f"{paper[1] if paper else '—'} |")
    lines += [""] + comparisons(grouped)
    for title, methods in (("Like for like (each policy at its own default scheme and at the other's)", LIKE_FOR_LIKE),
                           ("Without warm starts (the same teacher and CoRDE models, every plan from noise)", FRESH)):
        lines += [f"## {title}", "", "| method | success | task entropy | execution | seeds |", "|---|---|---|---|---|"]
        for m in methods:
            rows = grouped.get(m, [])
            lines.append(f"| {label(m)} | {fmt(mean_std(rows, 'success_rate'))} | "
                         f"{fmt(mean_std(rows, 'task_entropy'))} | {scheme(rows)} | {len(rows)}/{n_seeds} |")
        lines.append("")
    bars = plot_bars(grouped, MAIN + ABLATIONS[1:], figures / "benchmark_bars.png")
    lines += ["", f"![success and entropy per method]({bars.name})", "", "## Inference latency", ""]
    lines += latency_section(latency)
    lines += ["## Ablations (routing diagnostics from 4096 training windows of each distilled model)", "",
              "| variant | success | task entropy | H_route | H_post | PPL | smallest expert | I(c;z)/H(c) | "
              "NMI(expert, phase) | seeds | paper PPL |",
              "|---|---|---|---|---|---|---|---|---|---|---|"]
    for m in ABLATIONS + ("vdd",):
        rows = grouped.get(m, [])
        lines.append(f"| {label(m)} | {fmt(mean_std(rows, 'success_rate'))} | {fmt(mean_std(rows, 'task_entropy'))} | "
                     f"{fmt(mean_std(rows, 'h_route'), 2)} | {fmt(mean_std(rows, 'h_post'), 2)} | "
                     f"{fmt(mean_std(rows, 'ppl'), 2)} | {fmt(mean_std(rows, 'usage_min'), 3)} | "
                     f"{fmt(mean_std(rows, 'mapping_information'), 2)} | "
                     f"{fmt(nested_stat(rows, 'rollout_routing', 'stage_nmi'), 2)} | {len(rows)}/{n_seeds} | "
                     f"{PAPER_PPL.get(m, '—')} |")
    lines += ["", "Execution: every variant at its own preset's scheme (`distill.eval`: 1 DDIM call per plan, a plan "
              "per step, warm start 0.2; the paper's configuration: the teacher's, 64 ancestral calls, a plan per 4 "
              "steps, warm start 0.3). H in nats (log 8 = 2.079); PPL = exp(H(mean router usage)); "
              "I(c;z)/H(c): how much of the concept P_CE passes to the expert prior (1: an assignment, 0: the same "
              "prior for every concept); NMI(expert, phase): the active expert against the demonstrator's phase "
              "along the first seed's rollouts (analysis only). For VDD the gate is the router and "
              "q(z|a,s) on the demonstration actions the posterior.", "", "## Parameters", "",
              "| method | trainable | total at inference |", "|---|---|---|"]
    for m in MAIN:
        rows = grouped.get(m)
        if rows:
            r = rows[0]
            trainable = r.get("params_trainable", r.get("params_trunk"))
            total = r.get("params_total", r.get("params_trunk"))
            lines.append(f"| {label(m)} | {trainable:,} | {total:,} |")
    rollout_files = {m: Path(d) / "rollouts.npz" for m, d in (cell_dirs or {}).items()
                     if (Path(d) / "rollouts.npz").exists()}
    grid = plot_rollout_grid(task, rollout_files, figures / "benchmark_rollouts.png")
    if grid is not None:
        lines += ["", "## Rollouts per method (first seed)", "", f"![rollouts per method]({grid.name})"]
    if analysis is not None and Path(analysis).exists():  # hand-written reading of the tables, kept beside them
        lines += ["", "## Analysis", "", f"(from {Path(analysis).name}, written by hand for the run it names)", "",
                  Path(analysis).read_text().strip()]
    missing = [f"{m} seed {s}" for m in sorted(set(LABELS) | set(grouped)) for s in seeds
               if s not in [r["_cell_seed"] for r in grouped.get(m, [])]]
    lines += ["", "## Cells not run yet", "", ", ".join(missing) if missing else "none", ""]
    return write_section(report, task.name, "\n".join(lines))


def write_section(report: Path, name: str, text: str) -> Path:
    """Puts ``text`` into ``report`` between this name's markers, keeping every other section; a
    report without any markers (written before sections existed) is replaced whole."""
    begin, end = f"<!-- section: {name} -->", f"<!-- end of section: {name} -->"
    block = f"{begin}\n{text.rstrip()}\n{end}\n"
    old = report.read_text() if report.exists() else ""
    if begin in old and end in old:
        rest = old[old.index(end) + len(end):].lstrip("\n")
        new = old[: old.index(begin)] + block + ("\n" + rest if rest else "")
    elif "<!-- section: " in old:
        new = old.rstrip("\n") + "\n\n" + block
    else:
        new = block
    report.parent.mkdir(parents=True, exist_ok=True)
    report.write_text(new)
    return report
