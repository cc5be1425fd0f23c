"""Mean ± std over runs (e.g. one evaluation per distillation seed) of their metrics.json, as the benchmark
report prints its cells (std over the runs, each run's own figure the mean over its evaluation seeds):

    python scripts/summarise_runs.py outputs/sde_sweep/seed*_ddim outputs/sde_sweep/seed*_ancestral

Run directories are grouped by their name after the first '_' (``seed0_ddim`` -> ``ddim``).
"""
import argparse
import json
from pathlib import Path

from corde_rl.benchmark.report import fmt, mean_std

KEYS = ("success_rate", "task_entropy")
SCHEME = ("nfe", "sampler", "warm_start", "refine_start", "fresh_start", "n_action_steps")


def summarise(run_dirs: list[Path]) -> dict[str, dict]:
    groups: dict[str, list[dict]] = {}
    for d in run_dirs:
        path = Path(d) / "metrics.json"
        if not path.exists():
            raise FileNotFoundError(f"{path}: no metrics.json (an unfinished run?)")
        name = Path(d).name.partition("_")[2] or Path(d).name
        groups.setdefault(name, []).append(json.loads(path.read_text()))
    out = {}
    for name, rows in groups.items():
        schemes = {json.dumps({k: r.get(k) for k in SCHEME}) for r in rows}
        if len(schemes) > 1:
            raise ValueError(f"runs grouped as '{name}' used different schemes: {sorted(schemes)}")
        out[name] = {"runs": len(rows), "scheme": json.loads(schemes.pop())} | {k: mean_std(rows, k) for k in KEYS}
    return out


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("runs", nargs="+", type=Path)
    for name, s in summarise(p.parse_args().runs).items():
        print(f"{name:14s} runs {s['runs']}  success {fmt(s['success_rate'])}  task entropy {fmt(s['task_entropy'])}"
              f"  {s['scheme']}")


if __name__ == "__main__":
    main()
