"""Packaging checks for the whole distribution (corde_rl + corde_envs).

* the static import graph of the repo's own modules has no cycles;
* every module imports on its own, starting from an interpreter that holds no repo module;
* the wheel carries every package and every module the recipes import.

The packages and their folders come from ``[tool.setuptools] package-dir`` in pyproject.toml
(``corde_envs`` lives in ``envs/``), so a new top-level mapping is covered without editing this file.
"""
from __future__ import annotations

import ast
import json
import os
import shutil
import subprocess
import sys
import textwrap
import zipfile
from collections import deque
from dataclasses import dataclass
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
DEFAULT_PACKAGE_DIR = {"corde_rl": "corde_rl", "corde_envs": "envs"}


# --------------------------------------------------------------------------------------------------
# The repo's modules
# --------------------------------------------------------------------------------------------------

def _package_dir() -> dict[str, Path]:
    """Top-level package -> folder, read from pyproject.toml (falls back to the known mapping)."""
    mapping = dict(DEFAULT_PACKAGE_DIR)
    try:
        import tomllib  # Python >= 3.11
    except ModuleNotFoundError:  # pragma: no cover - Python 3.10 without tomli
        try:
            import tomli as tomllib  # type: ignore[no-redef]
        except ModuleNotFoundError:
            tomllib = None
    if tomllib is not None:
        config = tomllib.loads((ROOT / "pyproject.toml").read_text())
        declared = config.get("tool", {}).get("setuptools", {}).get("package-dir")
        if declared:
            mapping = {name: folder for name, folder in declared.items() if name}
    return {name: ROOT / folder for name, folder in mapping.items()}


PACKAGE_DIR = _package_dir()


@dataclass(frozen=True)
class Module:
    name: str          # dotted name, e.g. corde_envs.avoiding.task
    path: Path         # the file on disk
    is_package: bool   # an __init__.py

    @property
    def rel(self) -> str:
        return self.path.relative_to(ROOT).as_posix()

    @property
    def wheel_path(self) -> str:
        """Where the file lies inside the wheel (corde_envs/... for envs/...)."""
        parts = self.name.split(".")
        return "/".join(parts + ["__init__.py"]) if self.is_package else "/".join(parts) + ".py"


def _importable(parts: tuple[str, ...]) -> bool:
    return all(p.isidentifier() for p in parts)


def repo_modules() -> dict[str, Module]:
    """Every .py file under the mapped package folders, by dotted module name."""
    modules: dict[str, Module] = {}
    for top, folder in PACKAGE_DIR.items():
        for path in sorted(folder.rglob("*.py")):
            rel = path.relative_to(folder).with_suffix("").parts
            if "__pycache__" in rel or not _importable(rel):
                continue
            is_package = rel[-1] == "__init__"
            parts = (top, *rel[:-1]) if is_package else (top, *rel)
            modules[".".join(parts)] = Module(".".join(parts), path, is_package)
    return modules


def package_folders() -> dict[str, Path]:
    """Package name -> folder, for every folder holding an __init__.py (regular packages)."""
    return {m.name: m.path.parent for m in repo_modules().values() if m.is_package}


# --------------------------------------------------------------------------------------------------
# Imports, found with ast (module level and inside functions; not under ``if TYPE_CHECKING:``)
# --------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class ImportSite:
    module: str | None   # absolute dotted target of the statement (None: could not be resolved)
    names: tuple[str, ...]  # for ``from X import a, b``; empty for ``import X``
    line: int
    scope: str | None    # enclosing function, None at module level
    source: str          # the statement, for messages


def _is_type_checking(test: ast.expr) -> bool:
    return (isinstance(test, ast.Name) and test.id == "TYPE_CHECKING") or (
        isinstance(test, ast.Attribute) and test.attr == "TYPE_CHECKING")


class _ImportCollector(ast.NodeVisitor):
    def __init__(self, package: str | None, lines: list[str]):
        self.package = package  # the package relative imports are resolved against
        self.lines = lines
        self.scopes: list[str] = []
        self.sites: list[ImportSite] = []

    def _source(self, node: ast.stmt) -> str:
        text = self.lines[node.lineno - 1].strip() if node.lineno <= len(self.lines) else ""
        return text if len(text) <= 110 else text[:107] + "..."

    def _scoped(self, node):
        self.scopes.append(node.name)
        self.generic_visit(node)
        self.scopes.pop()

    visit_FunctionDef = visit_AsyncFunctionDef = visit_ClassDef = _scoped

    def visit_If(self, node: ast.If):
        if _is_type_checking(node.test):  # never executed: not a runtime dependency
            for child in node.orelse:
                self.visit(child)
        else:
            self.generic_visit(node)

    def visit_Import(self, node: ast.Import):
        scope = ".".join(self.scopes) or None
        for alias in node.names:
            self.sites.append(ImportSite(alias.name, (), node.lineno, scope, self._source(node)))

    def visit_ImportFrom(self, node: ast.ImportFrom):
        target = node.module
        if node.level:  # level 1: the current package, 2: its parent, ...
            base = self.package.split(".") if self.package else []
            if node.level - 1 >= len(base):
                target = None  # beyond the top-level package (or a file outside any package)
            else:
                base = base[:len(base) - (node.level - 1)]
                target = ".".join(base + ([node.module] if node.module else []))
        names = tuple(a.name for a in node.names)
        self.sites.append(ImportSite(target, names, node.lineno, ".".join(self.scopes) or None,
                                     self._source(node)))


def import_sites(path: Path, module_name: str | None = None, is_package: bool = False) -> list[ImportSite]:
    text = path.read_text(encoding="utf-8")
    tree = ast.parse(text, filename=str(path))
    package = None
    if module_name is not None:
        package = module_name if is_package else module_name.rpartition(".")[0] or None
    collector = _ImportCollector(package, text.splitlines())
    collector.visit(tree)
    return collector.sites


def _is_repo_name(name: str) -> bool:
    return name.split(".")[0] in PACKAGE_DIR


# --------------------------------------------------------------------------------------------------
# (a) The import graph has no cycles
# --------------------------------------------------------------------------------------------------

@dataclass(frozen=True)
class Edge:
    source: str
    target: str
    site: ImportSite
    implicit: bool  # True: the target is a package whose __init__ runs because a submodule is imported


def import_graph(modules: dict[str, Module]) -> dict[str, dict[str, list[Edge]]]:
    """source module -> target module -> the import statements that make the edge.

    ``import a.b`` / ``from a.b import x`` depend on ``a.b`` (``from a import b`` on ``a.b`` when ``b`` is a
    submodule, else on ``a``); importing a submodule of another package also runs that package's
    ``__init__`` (an implicit edge). The importer's own ancestor packages are only counted when they are
    imported by name: they are already being imported when the importer runs.
    """
    graph: dict[str, dict[str, list[Edge]]] = {name: {} for name in modules}

    def add(src: str, dst: str, site: ImportSite, implicit: bool) -> None:
        graph[src].setdefault(dst, []).append(Edge(src, dst, site, implicit))

    def add_with_ancestors(src: str, dst: str, site: ImportSite) -> None:
        add(src, dst, site, implicit=False)
        parts = dst.split(".")
        for i in range(1, len(parts)):
            ancestor = ".".join(parts[:i])
            if ancestor in modules and not (src == ancestor or src.startswith(ancestor + ".")):
                add(src, ancestor, site, implicit=True)

    def nearest(name: str) -> str | None:
        """The module itself, else its closest existing ancestor (a dangling import still runs that)."""
        parts = name.split(".")
        while parts:
            candidate = ".".join(parts)
            if candidate in modules:
                return candidate
            parts.pop()
        return None

    for mod in modules.values():
        for site in import_sites(mod.path, mod.name, mod.is_package):
            if site.module is None or not _is_repo_name(site.module):
                continue
            if not site.names:  # import a.b.c
                target = nearest(site.module)
                if target is not None:
                    add_with_ancestors(mod.name, target, site)
                continue
            for name in site.names:  # from a.b import c
                sub = f"{site.module}.{name}"
                if name != "*" and sub in modules:
                    add_with_ancestors(mod.name, sub, site)
                else:
                    target = nearest(site.module)
                    if target is not None:
                        add_with_ancestors(mod.name, target, site)
    return graph


def strongly_connected_components(graph: dict[str, dict[str, list[Edge]]]) -> list[list[str]]:
    """Tarjan's algorithm, iterative; components in a stable order."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    on_stack: set[str] = set()
    stack: list[str] = []
    components: list[list[str]] = []
    counter = 0
    for root in sorted(graph):
        if root in index:
            continue
        work = [(root, iter(sorted(graph[root])))]
        index[root] = low[root] = counter
        counter += 1
        stack.append(root)
        on_stack.add(root)
        while work:
            node, children = work[-1]
            advanced = False
            for child in children:
                if child not in index:
                    index[child] = low[child] = counter
                    counter += 1
                    stack.append(child)
                    on_stack.add(child)
                    work.append((child, iter(sorted(graph[child]))))
                    advanced = True
                    break
                if child in on_stack:
                    low[node] = min(low[node], index[child])
            if advanced:
                continue
            work.pop()
            if work:
                low[work[-1][0]] = min(low[work[-1][0]], low[node])
            if low[node] == index[node]:
                component = []
                while True:
                    member = stack.pop()
                    on_stack.discard(member)
                    component.append(member)
                    if member == node:
                        break
                components.append(sorted(component))
    return sorted(components)


def _shortest_path(graph, start: str, goal: str, allowed: set[str]) -> list[str] | None:
    previous = {start: None}
    queue = deque([start])
    while queue:
        node = queue.popleft()
        if node == goal:
            path = [node]
            while previous[path[-1]] is not None:
                path.append(previous[path[-1]])
            return path[::-1]
        for child in sorted(graph[node]):
            if child in allowed and child not in previous:
                previous[child] = node
                queue.append(child)
    return None


def covering_cycles(graph, component: list[str]) -> list[list[str]]:
    """For every edge inside the component, the shortest cycle through it (deduplicated): each edge that
    takes part in a cycle shows up in at least one of them."""
    members = set(component)
    cycles: dict[tuple[str, ...], list[str]] = {}
    for src in component:
        for dst in sorted(graph[src]):
            if dst not in members:
                continue
            back = _shortest_path(graph, dst, src, members) if dst != src else [src]
            cycle = [src] + back if dst != src else [src, src]
            ring = cycle[:-1]
            k = ring.index(min(ring))
            key = tuple(ring[k:] + ring[:k])
            cycles.setdefault(key, list(key) + [key[0]])
    return sorted(cycles.values(), key=lambda c: (len(c), c))


def _edge_note(modules, graph, src: str, dst: str) -> str:
    notes = []
    for edge in graph[src][dst]:
        where = f"{modules[src].rel}:{edge.site.line}"
        if edge.site.scope:
            where += f" (in {edge.site.scope})"
        extra = f"  [runs {modules[dst].rel}]" if edge.implicit else ""
        notes.append(f"{where}: {edge.site.source}{extra}")
    return "; ".join(dict.fromkeys(notes))


def find_cycles() -> tuple[dict[str, Module], dict, list[list[str]]]:
    modules = repo_modules()
    graph = import_graph(modules)
    components = [c for c in strongly_connected_components(graph)
                  if len(c) > 1 or c[0] in graph[c[0]]]
    return modules, graph, components


def test_import_graph_is_acyclic():
    modules, graph, components = find_cycles()
    assert modules, f"no modules found under {sorted(map(str, PACKAGE_DIR.values()))}"
    if not components:
        return
    report = []
    n_cycles = 0
    for i, component in enumerate(components, 1):
        report.append(f"SCC {i} ({len(component)} module{'s' * (len(component) > 1)}): {', '.join(component)}")
        for cycle in covering_cycles(graph, component):
            n_cycles += 1
            report.append("  " + " -> ".join(cycle))
            for src, dst in zip(cycle, cycle[1:]):
                report.append(f"      {src} -> {dst}: {_edge_note(modules, graph, src, dst)}")
    pytest.fail(f"{len(components)} import cycle group(s), {n_cycles} cycle(s) among the repo's modules:\n"
                + "\n".join(report), pytrace=False)


# --------------------------------------------------------------------------------------------------
# (b) Every module imports alone
# --------------------------------------------------------------------------------------------------

# Third-party packages imported once by the driver before it forks a child per module; the child starts
# with no corde_rl / corde_envs module loaded, so import-order accidents inside the repo still show.
# Top-level packages only (no submodules such as matplotlib.pyplot, whose import has side effects).
PRELOAD = ("numpy", "torch", "tensordict", "torchrl")
WORKERS = 2
PER_MODULE_TIMEOUT_S = 120

_DRIVER = textwrap.dedent(r'''
    import importlib, json, os, sys, time, traceback, subprocess
    from concurrent.futures import ThreadPoolExecutor
    from pathlib import Path

    cfg = json.loads(sys.argv[1])
    names, roots, out, mode = cfg["modules"], cfg["roots"], Path(cfg["out"]), cfg["mode"]
    tops = tuple(roots)

    CHILD = (
        "import importlib, sys, traceback\n"
        "name, roots = sys.argv[1], sys.argv[2:]\n"
        "try:\n"
        "    mod = importlib.import_module(name)\n"
        "except BaseException:\n"
        "    traceback.print_exc(); sys.exit(1)\n"
        "f = getattr(mod, '__file__', None) or ''\n"
        "if not any(f.startswith(r) for r in roots):\n"
        "    print(f'{name} was imported from {f!r}, not from this checkout', file=sys.stderr); sys.exit(2)\n"
    )

    def loaded_repo_modules():
        return sorted(m for m in sys.modules if m.split(".")[0] in tops)

    def run_spawned(name):
        start = time.perf_counter()
        try:
            proc = subprocess.run([sys.executable, "-c", CHILD, name, *roots.values()],
                                  capture_output=True, text=True, timeout=cfg["timeout"])
            rc, text = proc.returncode, proc.stdout + proc.stderr
        except subprocess.TimeoutExpired as exc:
            rc, text = -9, f"timed out after {cfg['timeout']} s"
        return {"module": name, "rc": rc, "output": text, "seconds": time.perf_counter() - start}

    def fork_child(name, log):
        pid = os.fork()
        if pid:
            return pid
        code = 3  # child: report through the log file, never return into the driver
        try:
            fd = os.open(log, os.O_WRONLY | os.O_CREAT | os.O_TRUNC)
            os.dup2(fd, 1); os.dup2(fd, 2)
            sys.argv = [name, name, *roots.values()]
            try:
                exec(compile(CHILD, "<import-alone>", "exec"), {"__name__": "__main__"})
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else 1
        finally:
            try:
                sys.stdout.flush(); sys.stderr.flush()
            finally:
                os._exit(code)

    def run_all_forked(names):
        """At most cfg["workers"] children at a time, from this single-threaded process."""
        pending, running, results = list(names), {}, {}
        while pending or running:
            while pending and len(running) < cfg["workers"]:
                name = pending.pop(0)
                log = out / (name + ".log")
                running[fork_child(name, log)] = (name, log, time.perf_counter())
            pid, status = os.waitpid(-1, os.WNOHANG)
            now = time.perf_counter()
            if pid == 0:
                for child, (name, log, start) in list(running.items()):
                    if now - start > cfg["timeout"]:
                        os.kill(child, 9); os.waitpid(child, 0); del running[child]
                        results[name] = {"module": name, "rc": -9, "seconds": now - start,
                                         "output": f"timed out after {cfg['timeout']} s"}
                time.sleep(0.005)
                continue
            if pid not in running:
                continue
            name, log, start = running.pop(pid)
            results[name] = {"module": name, "rc": os.waitstatus_to_exitcode(status), "seconds": now - start,
                             "output": log.read_text(errors="replace") if log.exists() else ""}
        return [results[n] for n in names]

    if mode == "fork":
        for lib in cfg["preload"]:
            try:
                importlib.import_module(lib)
            except Exception:  # the child that needs it reports the failure
                pass
        leaked = loaded_repo_modules()
        if leaked:  # a preloaded library pulled in repo code: no isolation left, fall back
            mode = "spawn"
    if mode == "fork":
        results = run_all_forked(names)
    else:
        with ThreadPoolExecutor(cfg["workers"]) as pool:
            results = list(pool.map(run_spawned, names))
    print(json.dumps({"mode": mode, "results": results}))
''')


def _run_import_alone(names: list[str], tmp_path: Path, mode: str) -> dict:
    cfg = {
        "modules": names,
        "roots": {top: str(folder) + os.sep for top, folder in PACKAGE_DIR.items()},
        "out": str(tmp_path),
        "mode": mode,
        "preload": list(PRELOAD),
        "workers": WORKERS,
        "timeout": PER_MODULE_TIMEOUT_S,
    }
    env = {**os.environ, "OMP_NUM_THREADS": os.environ.get("OMP_NUM_THREADS", "1"),
           "MPLBACKEND": os.environ.get("MPLBACKEND", "Agg")}
    # cwd outside the checkout: the modules must come from the installed (editable) distribution,
    # not from the working directory on sys.path
    proc = subprocess.run([sys.executable, "-c", _DRIVER, json.dumps(cfg)], capture_output=True, text=True,
                          cwd=tmp_path, env=env, timeout=PER_MODULE_TIMEOUT_S * len(names) // WORKERS + 120)
    assert proc.returncode == 0, f"import driver failed:\n{proc.stderr[-4000:]}"
    return json.loads(proc.stdout.strip().splitlines()[-1])


def _tail(text: str, lines: int = 10) -> str:
    """The traceback's end, without importlib's own frames."""
    kept, skip_next = [], False
    for line in text.strip().splitlines():
        if skip_next and line.startswith("    "):
            continue
        skip_next = line.lstrip().startswith('File "<frozen importlib') or "importlib/__init__.py" in line
        if not skip_next:
            kept.append(line)
    return textwrap.indent("\n".join(kept[-lines:]), "      ")


def test_every_module_imports_alone(tmp_path):
    """Each module in an interpreter holding no repo module (one forked child per module from a driver
    that imported only the heavy third-party libraries; CORDE_IMPORT_ALONE=spawn: a fresh interpreter
    per module, slower)."""
    names = sorted(repo_modules())
    assert names
    mode = os.environ.get("CORDE_IMPORT_ALONE", "fork" if hasattr(os, "fork") else "spawn")
    outcome = _run_import_alone(names, tmp_path, mode)
    failures = [r for r in outcome["results"] if r["rc"] != 0]
    if failures:
        lines = [f"{len(failures)} of {len(names)} modules fail to import alone ({outcome['mode']} mode):"]
        for r in failures:
            lines.append(f"  {r['module']}  (exit {r['rc']})\n{_tail(r['output'])}")
        pytest.fail("\n".join(lines), pytrace=False)


# --------------------------------------------------------------------------------------------------
# (c) The wheel ships every package and every module the recipes import
# --------------------------------------------------------------------------------------------------

_COPY_IGNORE = shutil.ignore_patterns(".git", "build", "dist", "*.egg-info", "__pycache__", ".pytest_cache",
                                      "cache", "outputs", "multirun", "wandb", "*.pt", "*.whl")
_OFFLINE_HINTS = ("No module named 'setuptools'", "BackendUnavailable", "Could not find a version",
                  "No matching distribution", "Network is unreachable", "Temporary failure in name resolution")


def _build_wheel(tmp_path: Path) -> zipfile.ZipFile:
    try:
        import setuptools  # noqa: F401  (the build backend, used without build isolation)
    except ModuleNotFoundError:
        pytest.skip("setuptools is not installed: no wheel can be built offline with --no-build-isolation")
    # A copy of the checkout: the build neither writes build/ into the repo nor picks up a stale build/lib.
    src = tmp_path / "src"
    shutil.copytree(ROOT, src, ignore=_COPY_IGNORE)
    out = tmp_path / "wheel"
    env = {**os.environ, "PIP_DISABLE_PIP_VERSION_CHECK": "1", "PIP_NO_INPUT": "1"}
    proc = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "--no-build-isolation",
                           "--no-index", "-q", "-w", str(out), str(src)],
                          capture_output=True, text=True, env=env, timeout=600)
    log = proc.stdout + proc.stderr
    if proc.returncode != 0:
        if any(hint in log for hint in _OFFLINE_HINTS):
            pytest.skip(f"cannot build the wheel offline:\n{log[-1500:]}")
        pytest.fail(f"pip wheel failed (exit {proc.returncode}):\n{log[-4000:]}", pytrace=False)
    wheels = sorted(out.glob("*.whl"))
    assert len(wheels) == 1, f"expected one wheel in {out}, got {wheels}\n{log[-2000:]}"
    return zipfile.ZipFile(wheels[0])


def test_wheel_contains_every_subpackage_and_the_recipes_imports(tmp_path):
    wheel = _build_wheel(tmp_path)
    files = set(wheel.namelist())
    modules = repo_modules()
    problems: list[str] = []

    # every package folder with all its .py files
    by_folder: dict[str, list[Module]] = {}
    for mod in modules.values():
        by_folder.setdefault(mod.path.parent.relative_to(ROOT).as_posix(), []).append(mod)
    for folder, mods in sorted(by_folder.items()):
        missing = sorted(m.wheel_path for m in mods if m.wheel_path not in files)
        if missing:
            pkg = mods[0].name if mods[0].is_package else mods[0].name.rpartition(".")[0]
            problems.append(f"{folder}/ (package {pkg}) misses {len(missing)} of {len(mods)} files in the "
                            f"wheel: {', '.join(missing)}")
    for pkg, folder in sorted(package_folders().items()):
        if pkg.replace(".", "/") + "/__init__.py" not in files:
            problems.append(f"package {pkg} ({folder.relative_to(ROOT)}) is not in the wheel")

    # nothing but the mapped packages and the metadata at the top
    tops = {name.split("/")[0] for name in files}
    unexpected = sorted(t for t in tops if t not in PACKAGE_DIR and not t.endswith((".dist-info", ".data")))
    if unexpected:
        problems.append(f"unexpected top-level entries in the wheel: {unexpected}")

    # every corde_rl... / corde_envs... module a recipe imports
    def in_wheel(name: str) -> bool:
        base = name.replace(".", "/")
        return f"{base}.py" in files or f"{base}/__init__.py" in files

    recipes = sorted((ROOT / "recipes").rglob("*.py"))
    checked = 0
    for recipe in recipes:
        if "__pycache__" in recipe.parts:
            continue
        for site in import_sites(recipe):
            if site.module is None or not _is_repo_name(site.module):
                continue
            wanted = []
            if not site.names:
                wanted.append(site.module)
            else:
                for name in site.names:
                    sub = f"{site.module}.{name}"
                    # a submodule of the checkout (or one only the wheel has) must be in the wheel as such
                    wanted.append(sub if (sub in modules or in_wheel(sub)) else site.module)
            for name in dict.fromkeys(wanted):
                checked += 1
                if not in_wheel(name):
                    problems.append(f"{recipe.relative_to(ROOT)}:{site.line} imports {name}, which is not in "
                                    f"the wheel ({site.source})")
    assert recipes and checked, "found no corde_rl / corde_envs imports in recipes/*.py"
    if problems:
        pytest.fail(f"wheel {Path(wheel.filename).name}:\n  " + "\n  ".join(problems), pytrace=False)
