"""LIBERO across its four suites, in the paper's layout: one column per suite and their macro mean, a row per
method, the paper's figures in their own labelled columns. Each suite's table run (``python recipes/benchmark.py
task=libero_object`` ...) leaves a record of its finished cells; this section is rebuilt from the records there are."""
import json
from pathlib import Path

import numpy as np

from corde_rl.benchmark.report import fmt, label, mean_std, scheme

SUITES = {"libero_spatial": "L-Spatial", "libero_object": "L-Object", "libero_goal": "L-Goal", "libero_10": "L-Long"}
METHODS = ("diffusion_policy", "evidence_only", "vdd", "corde")
# the paper's "LIBERO Mean Success" (its ablation table: full CoRDE with the AutoCGP encoder, and evidence-only
# Distill-MoE); its per-suite figure has no image in the source, so no per-suite figure is quoted
PAPER_MEAN = {"corde": 0.87, "evidence_only": 0.79}
ROW_KEYS = ("success_rate", "success_rate_per_task", "nfe", "calls_per_plan", "sampler", "n_action_steps",
            "warm_start", "noise_persistence", "n_episodes")


def suite_record(results: dict, code: list[str]) -> dict:
    """What the cross-suite table needs of one suite's finished cells ({Cell: metrics}): per method, each seed's
    success (macro over the suite's tasks) and execution scheme; ``code``: the suite section's note on the code
    that built them."""
    methods = {}
    for cell, metrics in sorted(results.items(), key=lambda item: (item[0].method, item[0].seed)):
        row = {k: metrics[k] for k in ROW_KEYS if k in metrics} | {"seed": cell.seed}
        methods.setdefault(cell.method, []).append(row)
    return {"methods": methods, "code": list(code)}


def save_suite_record(directory: Path, suite: str, record: dict) -> Path:
    if suite not in SUITES:
        raise ValueError(f"not a LIBERO suite: '{suite}' (one of {sorted(SUITES)})")
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{suite}.json"
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(record, indent=1))
    tmp.replace(path)
    return path


def load_suite_records(directory: Path) -> dict:
    """{suite: record} of the suites whose table has run (in the paper's order)."""
    return {s: json.loads((directory / f"{s}.json").read_text()) for s in SUITES if (directory / f"{s}.json").exists()}


def macro_over_suites(records: dict, method: str):
    """The mean over the four suites, per seed that every suite has for ``method``, then mean ± std over those
    seeds; None unless all four suites have a seed in common."""
    if set(records) != set(SUITES):
        return None
    by_suite = [{r["seed"]: r["success_rate"] for r in records[s]["methods"].get(method, [])} for s in SUITES]
    seeds = sorted(set.intersection(*(set(d) for d in by_suite)))
    if not seeds:
        return None
    return mean_std([{"v": float(np.mean([d[s] for d in by_suite]))} for s in seeds], "v")


def libero_section(records: dict, *, n_seeds: int) -> str:
    """The section "LIBERO" of docs/results.md from the suites' records."""
    lines = ["# LIBERO: the four suites", "",
             "Macro success over each suite's ten tasks (LIBERO's own check, LIBERO's 50 fixed initial states per "
             "task), mean ± std over the seeds a method has in that suite (each seed one distillation and one "
             "evaluation seed), from each suite's own section below, rebuilt whenever one suite's table runs. The "
             "mean over the four suites is taken per seed that all four have; '—' where a suite has not run. The "
             "paper's figures (its hardware and LIBERO's human demonstrations) are in their own column: they are not "
             "ours.", ""]
    lines += ["| method | " + " | ".join(SUITES.values()) + " | mean (4 suites) | paper: mean |",
              "|---|" + "---|" * (len(SUITES) + 2)]
    for m in METHODS:
        cells = []
        for suite in SUITES:
            rows = records.get(suite, {}).get("methods", {}).get(m, [])
            stat = mean_std(rows, "success_rate")
            cells.append(f"{fmt(stat)} ({len(rows)}/{n_seeds})" if stat is not None else "—")
        paper = PAPER_MEAN.get(m)
        lines.append(f"| {label(m)} | " + " | ".join(cells) + f" | {fmt(macro_over_suites(records, m))} | "
                     f"{paper if paper is not None else '—'} |")
    lines += ["", "Execution scheme per method and suite (calls per fresh plan, actions per plan, warm start):", ""]
    for suite, record in records.items():
        schemes = [f"{label(m)}: {scheme(record['methods'][m])}" for m in METHODS if record["methods"].get(m)]
        lines.append(f"- {SUITES[suite]}: " + ("; ".join(schemes) if schemes else "no finished cell"))
    notes = [f"- {SUITES[suite]}: {line}" for suite, record in records.items() for line in record.get("code", [])
             if line.strip()]
    if notes:
        lines += ["", "Code of the cells:", "", *notes]
    missing = [SUITES[s] for s in SUITES if s not in records]
    lines += ["", "Suites not run yet: " + (", ".join(missing) if missing else "none"), ""]
    return "\n".join(lines)
