"""``python recipes/benchmark.py part=scale``: training throughput with 1 and 2 processes, evaluation
env-steps/s against worker processes, peak memory of distillation against K and batch size, and the
cost of checkpoints and resume; each printed, kept in ``cache/benchmark/scale.json`` and written as the
"Scaling" section of docs/results.md. Every ratio compares runs of one invocation on one machine."""
from __future__ import annotations

import datetime
import json
import os
import subprocess
import sys
import tempfile

from corde_rl.utils.run_record import git_commit


def probe(args: list[str], world: int = 1) -> dict:
    """One ``scale_probe`` run (under torchrun for ``world`` > 1), each process on one thread."""
    launcher = [sys.executable] if world == 1 else [sys.executable, "-m", "torch.distributed.run", "--standalone",
                                                     "--nproc_per_node", str(world)]
    cmd = [*launcher, "-m", "corde_rl.benchmark.scale_probe", *args]
    proc = subprocess.run(cmd, capture_output=True, text=True, env=dict(os.environ, OMP_NUM_THREADS="1"), timeout=1800)
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed:\n{proc.stderr[-3000:]}")
    return json.loads(proc.stdout.strip().splitlines()[-1])


def run_scale(s) -> dict:
    """Every measurement of ``s`` (the benchmark config's ``scale`` group)."""
    out = {"date": datetime.date.today().isoformat(), "git": git_commit(), "cpus": os.cpu_count(),
           "train": [], "memory": [], "resume": [], "eval": []}
    for kind in s.train_kinds:
        for world in s.train_processes:
            row = probe(["train", "--kind", kind, "--steps", str(s.train_steps), "--batch", str(s.train_batch)], world)
            out["train"].append(row)
            print(f"train {kind}: {world} process(es), batch {s.train_batch}: {row['samples_per_s']:.0f} samples/s")
    for k in s.memory_experts:
        for batch in s.memory_batches:
            row = probe(["train", "--kind", "corde", "--steps", str(s.memory_steps), "--batch", str(batch),
                         "--experts", str(k)])
            out["memory"].append(row)
            print(f"memory: K {k}, batch {batch}: {row['saved_activations_mb']:.0f} MB saved for backward; peak RSS "
                  f"{row['peak_rss_mb']:.0f} MB (+{row['peak_rss_mb'] - row['baseline_rss_mb']:.0f} over the built models)")
    with tempfile.TemporaryDirectory() as scratch:
        for kind in s.train_kinds:
            row = probe(["resume", "--kind", kind, "--steps", str(s.resume_steps), "--batch", str(s.train_batch),
                         "--scratch", scratch])
            out["resume"].append(row)
            print(f"resume {kind}: {row['ms_per_checkpoint']:.1f} ms per checkpoint ({row['checkpoint_mb']:.1f} MB), "
                  f"{row['ms_per_step']:.1f} ms per step, overhead at every 500 steps {100 * row['overhead_at_500']:.3f} %")
    for spec in s.eval_tasks:
        for workers in s.eval_workers:
            env = json.dumps(dict(spec.get("env") or {}))
            row = probe(["eval", "--task", str(spec.task), "--env", env, "--workers", str(workers),
                         "--episodes", str(spec.n_episodes), "--nfe", str(s.eval_nfe)])
            out["eval"].append(row)
            print(f"eval {spec.task}: {workers} worker(s): {row['steps_per_s']:.0f} env-steps/s "
                  f"({row['steps_per_s_with_start']:.0f} with start-up)")
    return out


def ratio_rows(rows: list[dict], group: str, *, count: str, value: str, columns: list[str]) -> list[str]:
    """Table rows of ``columns`` and ``value`` over its value at ``count`` = 1 in the same ``group``."""
    one = {r[group]: r[value] for r in rows if r[count] == 1}
    cell = lambda v: f"{v:.0f}" if isinstance(v, float) else str(v)  # noqa: E731
    return [f"| {' | '.join(cell(r[c]) for c in columns)} | " + ("" if value in columns else f"{r[value]:.0f} | ")
            + f"{r[value] / one[r[group]]:.2f} |" for r in rows]


def scale_section(record: dict, command: str) -> str:
    git = record.get("git") or {}
    head = (f"`{command}` on {record['date']} (commit {str(git.get('commit', '?'))[:10]}"
            f"{', uncommitted changes' if git.get('dirty') else ''}; {record['cpus']} CPU cores, each process one "
            "thread; the default task's models, as the recipe composes them, on synthetic episodes of its shapes).")
    lines = ["# Scaling", "", head, "", "## Training throughput (same global batch)", "",
             "| model | processes | samples/s | x one process |", "|---|---|---|---|"]
    lines += ratio_rows(record["train"], "kind", count="world_size", value="samples_per_s", columns=["kind", "world_size"])
    lines += ["", "## Evaluation env-steps/s against worker processes (MultiSyncCollector)", "",
              "| task | episodes | workers | env-steps/s (collection) | with start-up | x one worker |", "|---|---|---|---|---|---|"]
    lines += ratio_rows(record["eval"], "task", count="workers", value="steps_per_s",
                        columns=["task", "n_episodes", "workers", "steps_per_s", "steps_per_s_with_start"])
    lines += ["", "## Memory of distillation (CoRDE, one process)", "",
              "Saved for backward: the bytes autograd keeps per step (distinct storages, the largest step), exact "
              "and repeatable. Peak RSS: the process's high-water mark, which also holds freed memory the "
              "allocator keeps; it moves by hundreds of MB between identical runs.", "",
              "| K | batch | saved for backward MB | peak RSS MB | RSS over the built models MB |", "|---|---|---|---|---|"]
    for r in record["memory"]:
        lines.append(f"| {r['experts']} | {r['batch']} | {r['saved_activations_mb']:.0f} | {r['peak_rss_mb']:.0f} | "
                     f"{r['peak_rss_mb'] - r['baseline_rss_mb']:.0f} |")
    lines += ["", "## Checkpoints and resume", "",
              "| model | ms per step | ms per checkpoint | checkpoint MB | ms to load (resume) | overhead at checkpoint_every=500 |",
              "|---|---|---|---|---|---|"]
    for r in record["resume"]:
        lines.append(f"| {r['kind']} | {r['ms_per_step']:.1f} | {r['ms_per_checkpoint']:.1f} | {r['checkpoint_mb']:.2f} | "
                     f"{r['ms_to_load']:.1f} | {100 * r['overhead_at_500']:.3f} % |")
    return "\n".join(lines) + "\n"
