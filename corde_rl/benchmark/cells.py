"""Benchmark cells: one method at one seed, run as its recipe in a subprocess, cached on disk.

A cell's directory is keyed by a hash of everything that shapes it (recipe, overrides, seed and,
given a ``fingerprint``, the recipe's whole composed config, so a changed default is a new cell);
it is finished when its ``metrics.json`` exists (the recipes write it last), so an interrupted
cell is simply run again, its builds continuing from their checkpoints, and a rerun of the benchmark fills only
what is missing.
"""
import hashlib
import json
import os
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass, field
from pathlib import Path

from tqdm.auto import tqdm

from corde_rl.utils.cache import config_hash

# how each recipe is told its seed: the teacher and the concept encoder stay those of `seed`
SEED_OVERRIDES = {
    "train_teacher": lambda s: [f"eval.seeds=[{s}]"],
    "distill_corde": lambda s: [f"distill.seed={s}", f"eval.seeds=[{s}]", "eval_teacher=false"],
    "distill_vdd": lambda s: [f"vdd.seed={s}", f"eval.seeds=[{s}]"],
    "distill_incremental": lambda s: [f"distill.seed={s}", f"eval.seeds=[{s}]"],
}


@dataclass(frozen=True, kw_only=True)
class Cell:
    method: str
    recipe: str
    seed: int
    overrides: tuple[str, ...] = field(default=())
    config_key: str = ""
    code_key: str = ""  # the recipe's code identity: a cell of other code is another cell

    def command(self, root: Path, run_dir: Path, cache_dir: Path) -> list[str]:
        # resume=true: a cell run again after an interruption continues its builds from their last checkpoints
        # (bit-identical; hours of a LIBERO distillation), where resume=false would start them over
        return [sys.executable, str(root / "recipes" / f"{self.recipe}.py"), *self.overrides,
                *SEED_OVERRIDES[self.recipe](self.seed), f"cache_dir={cache_dir}", f"hydra.run.dir={run_dir}",
                "progress=false", "resume=true"]

    def directory(self, cells_dir: Path) -> Path:
        return Path(cells_dir) / self.method / f"seed{self.seed}_{self.key()}"

    def key(self, with_code: bool = True) -> str:
        parts = (self.recipe, self.overrides, self.seed, self.config_key)
        return config_hash(*parts, self.code_key) if with_code and self.code_key else config_hash(*parts)


def without_nulls(tree):
    """``tree`` with every null leaf dropped: a setting left null is the same as one absent (so a new
    option whose null default keeps the old behaviour does not make every cell new)."""
    if isinstance(tree, dict):
        return {k: without_nulls(v) for k, v in tree.items() if v is not None}
    return tree


def recipe_code_key(recipe: str, root: Path, task: str | None = None) -> str:
    """The code identity of a cell: its recipe and what the recipe imports, with the module of ``task`` (its
    env, success check and demonstrator: imported by name at run time, so not among the recipe's imports)."""
    from corde_rl.tasks import task_module
    from corde_rl.utils.source_hash import code_identity, script_identity

    key = script_identity(Path(root) / "recipes" / f"{recipe}.py")["source"]
    module = None if task is None else task_module(task)
    if module is None:
        return key
    return hashlib.sha256(f"{key}\0{code_identity((module,))['source']}".encode()).hexdigest()[:12]


def make_cells(methods: dict, seeds, *, common: list[str] = (), fingerprint=None, code=None) -> list[Cell]:
    """Every method (name -> {recipe, overrides}) at every seed, seeds outermost (a partial run
    then covers every method at the first seeds). ``fingerprint(recipe, overrides)`` -> str, if
    given, keys each cell by its full config as well; ``code(recipe)`` -> str, by its code identity."""
    cells = []
    for seed in seeds:
        for name, spec in methods.items():
            if spec["recipe"] not in SEED_OVERRIDES:
                raise ValueError(f"method '{name}': recipe must be one of {sorted(SEED_OVERRIDES)}, got '{spec['recipe']}'")
            overrides = tuple(common) + tuple(spec.get("overrides") or ())
            key = fingerprint(spec["recipe"], [*overrides, *SEED_OVERRIDES[spec["recipe"]](int(seed))]) if fingerprint else ""
            cells.append(Cell(method=name, recipe=spec["recipe"], seed=int(seed), overrides=overrides, config_key=key,
                              code_key=code(spec["recipe"]) if code else ""))
    return cells


STALE_KEY = "stale_cell"  # set in a cell's metrics when reuse_stale took it from other code


def stale_match(cell: Cell, cells_dir: Path) -> Path | None:
    """A finished directory of the same cell (recipe, overrides, seed, config) built by other code, if any."""
    want = cell.key(with_code=False)
    for d in sorted((Path(cells_dir) / cell.method).glob(f"seed{cell.seed}_*")):
        try:
            record = json.loads((d / "cell.json").read_text())
        except (OSError, ValueError):
            continue
        if record.get("config_key") == want and (d / "metrics.json").exists() and d != cell.directory(cells_dir):
            return d
    return None


def read_cell(cell: Cell, cells_dir: Path, reuse_stale: bool = False) -> dict | None:
    """The cell's metrics, or None when it has not finished, or when its metrics.json is damaged (named on
    stderr and moved aside, so the cell is run again and nothing is deleted). ``reuse_stale``: a finished
    cell of other code stands in, its metrics marked ``stale_cell``."""
    path = cell.directory(cells_dir) / "metrics.json"
    if not path.exists() and reuse_stale and (other := stale_match(cell, cells_dir)) is not None:
        metrics = json.loads((other / "metrics.json").read_text())
        return metrics | {STALE_KEY: str(other)}
    if not path.exists():
        return None
    try:
        metrics = json.loads(path.read_text())
        if not isinstance(metrics, dict):
            raise ValueError(f"holds a {type(metrics).__name__}, not an object")
        return metrics
    except ValueError as err:
        aside = path.with_name("metrics.json.damaged")
        path.replace(aside)
        print(f"benchmark cell {cell.method} seed {cell.seed}: {path} is damaged ({err}); moved to {aside}, "
              "the cell runs again", file=sys.stderr)
        return None


def run_cell(cell: Cell, cells_dir: Path, *, root: Path, cache_dir: Path, threads: int | None = None) -> dict:
    """Runs one cell (its stdout / stderr kept in its directory); raises with the log's tail if it fails."""
    run_dir = cell.directory(cells_dir)
    run_dir.mkdir(parents=True, exist_ok=True)
    (run_dir / "cell.json").write_text(json.dumps({"method": cell.method, "recipe": cell.recipe, "seed": cell.seed,
                                                   "overrides": list(cell.overrides), "config_key": cell.key(False),
                                                   "code_key": cell.code_key}, indent=2))
    env = dict(os.environ) | ({"OMP_NUM_THREADS": str(threads)} if threads else {})
    command = cell.command(root, run_dir, Path(cache_dir).resolve())
    with open(run_dir / "log.txt", "w") as log:
        log.write(" ".join(command) + "\n")
        log.flush()
        proc = subprocess.run(command, cwd=root, stdout=log, stderr=subprocess.STDOUT, env=env)
    if proc.returncode != 0:
        tail = (run_dir / "log.txt").read_text()[-2000:]
        raise RuntimeError(f"benchmark cell {cell.method} seed {cell.seed} failed (log: {run_dir / 'log.txt'}):\n{tail}")
    return read_cell(cell, cells_dir)


def run_missing(cells: list[Cell], cells_dir: Path, *, root: Path, cache_dir: Path, jobs: int = 1,
                progress: bool = True, max_cells: int | None = None, reuse_stale: bool = False) -> dict:
    """Runs the cells without a finished result (at most ``max_cells``), ``jobs`` at a time (each then on
    one thread). Returns {cell: metrics} for every finished cell; a failing cell is reported, not fatal."""
    missing = [c for c in cells if read_cell(c, cells_dir, reuse_stale) is None][:max_cells]
    threads = 1 if jobs > 1 else None
    failures = []
    with ThreadPoolExecutor(max(jobs, 1)) as pool, tqdm(total=len(missing), desc="cells", disable=not progress) as bar:
        futures = {pool.submit(run_cell, c, cells_dir, root=root, cache_dir=cache_dir, threads=threads): c
                   for c in missing}
        for future in as_completed(futures):
            try:
                future.result()
            except RuntimeError as error:
                failures.append(str(error))
            bar.update()
    for message in failures:
        print(message, file=sys.stderr)
    return {c: m for c in cells if (m := read_cell(c, cells_dir, reuse_stale)) is not None}
