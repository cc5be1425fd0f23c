"""The code identity of an artefact: a hash of the source files that build it and of the package versions.

``source_hash(roots)`` follows the static imports (``import x`` / ``from x import y``, also those inside
functions) of the root modules through the project's own packages (``corde_rl``, ``corde_envs``) and
hashes the contents of every file reached. A package's ``__init__`` counts only when it is imported
itself (``from corde_rl.diffusion import ...``), not as the parent of a submodule, so an artefact does
not depend on every sibling a package re-exports. ``shallow`` roots count with their own text only
(the builders, whose imports reach evaluation and reports), or by the part of their text one kind's entry
methods reach (``pruned_text``: editing how CoRDE is built does not retrain every teacher). ``NOT_RUN_BY`` names modules a root imports but
never runs (the teacher's samplers): left out of that root's closure. Each file is read once per process
(``file_bytes``; ``warm()`` reads the project's files at once, as ``corde_rl.utils.run_record`` does when a recipe
imports it): a long run keys what it builds late by the code it loaded at its start, even when the checkout
changes under it.
"""
from __future__ import annotations

import ast
import functools
import hashlib
import importlib.metadata
import importlib.util
from pathlib import Path

PROJECT_PACKAGES = ("corde_rl", "corde_envs")
# modules a training root imports but never runs (sampling from the model it trains, for evaluation): their text
# does not key what that training builds, so a sampler's change does not retrain every teacher. Keyed by the
# root; tests/utils/test_cache.py trains a teacher with them disabled.
NOT_RUN_BY = {"corde_rl.training.teacher": ("corde_rl.modules.inference", "corde_rl.diffusion.samplers",
                                            "corde_rl.diffusion.plans")}
VERSIONED = ("torch", "torchrl", "tensordict", "numpy", "mujoco")
SIMULATORS = ("metaworld", "robosuite", "libero")  # versions recorded when the reached code imports them


@functools.lru_cache(maxsize=None)
def module_file(name: str) -> Path | None:
    try:
        spec = importlib.util.find_spec(name)
    except (ImportError, ValueError):
        return None
    if spec is None or not spec.origin or not spec.origin.endswith(".py"):
        return None
    return Path(spec.origin)


@functools.lru_cache(maxsize=None)
def file_bytes(path: Path) -> bytes:
    """A source file's contents, read once per process."""
    return Path(path).read_bytes()


def warm(packages=PROJECT_PACKAGES) -> int:
    """Reads every source file of ``packages`` into ``file_bytes`` now; returns how many."""
    count = 0
    for package in packages:
        try:
            spec = importlib.util.find_spec(package)
        except (ImportError, ValueError):
            continue
        for folder in (spec.submodule_search_locations or []) if spec is not None else []:
            for path in sorted(Path(folder).rglob("*.py")):
                file_bytes(path)
                count += 1
    return count


def _imports(path: Path, module: str) -> tuple[set[str], set[str]]:
    """(project modules, external top-level packages) that ``path`` imports."""
    tree = ast.parse(file_bytes(path).decode(), filename=str(path))
    package = module if path.name == "__init__.py" else module.rpartition(".")[0]
    project, external = set(), set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            names = [a.name for a in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")
                base = ".".join(parts[:len(parts) - node.level + 1] + ([base] if base else []))
            names = [base] + [f"{base}.{a.name}" for a in node.names]  # a name may be a submodule
        else:
            continue
        for name in names:
            top = name.split(".")[0]
            if top in PROJECT_PACKAGES:
                if module_file(name) is not None:
                    project.add(name)
            elif top:
                external.add(top)
    return project, external


@functools.lru_cache(maxsize=None)
def closure(roots: tuple[str, ...]) -> tuple[tuple[str, ...], tuple[str, ...]]:
    """(every project module the roots reach, sorted; the external packages they import, sorted), leaving out
    what ``NOT_RUN_BY`` says a root never runs."""
    skipped = {name for root in roots for name in NOT_RUN_BY.get(root, ())}
    seen, external, todo = set(), set(), [r for r in roots if r not in skipped]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        path = module_file(name)
        if path is None:
            raise ValueError(f"source_hash: no Python source for module '{name}'")
        seen.add(name)
        project, ext = _imports(path, name)
        external |= ext
        todo.extend(project - seen - skipped)
    return tuple(sorted(seen)), tuple(sorted(external))


def package_versions(external=()) -> dict[str, str]:
    names = list(VERSIONED) + [s for s in SIMULATORS if s in set(external)]
    out = {}
    for name in names:
        try:
            out[name] = importlib.metadata.version(name)
        except importlib.metadata.PackageNotFoundError:
            out[name] = "absent"
    return out


def reached_methods(cls: ast.ClassDef, entries, neutral=()) -> set[str]:
    """The methods of ``cls`` that ``entries`` (and ``__init__``) reach through ``self.<method>`` references, not
    following those named in ``neutral``."""
    methods = {f.name: f for f in cls.body if isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef))
               and f.name not in set(neutral)}
    seen, todo = set(), [name for name in ("__init__", *entries) if name in methods]
    while todo:
        name = todo.pop()
        if name in seen:
            continue
        seen.add(name)
        todo.extend(node.attr for node in ast.walk(methods[name]) if isinstance(node, ast.Attribute)
                    and isinstance(node.value, ast.Name) and node.value.id == "self" and node.attr in methods)
    return seen


def _loaded_names(nodes) -> set[str]:
    return {n.id for node in nodes for n in ast.walk(node) if isinstance(n, ast.Name)}


def _defined_names(stmt) -> set[str]:
    if isinstance(stmt, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
        return {stmt.name}
    targets = stmt.targets if isinstance(stmt, ast.Assign) else [getattr(stmt, "target", None)]
    return {n.id for t in targets if t is not None for n in ast.walk(t) if isinstance(n, ast.Name)}


def pruned_text(module: str, class_name: str, entries, neutral=()) -> bytes:
    """The part of ``module`` that shapes what ``class_name``'s ``entries`` methods build: those methods and the
    methods they reach, the class's other statements, and the module-level functions, classes and constants that
    kept code names (transitively). Imports, docstrings, the other kinds' methods and what only they use are left
    out, so a many-artefact builder's other kinds change freely. ``neutral``: methods and module-level names not
    followed: the keying itself, whose effect on a kind is already hashed (the modules its closure starts from)."""
    text = file_bytes(module_file(module)).decode()
    tree = ast.parse(text)
    cls = next((n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == class_name), None)
    if cls is None:
        raise ValueError(f"source_hash: module '{module}' has no class '{class_name}'")
    missing = [e for e in entries if not any(getattr(f, "name", None) == e for f in cls.body)]
    if missing:
        raise ValueError(f"source_hash: class '{class_name}' of '{module}' has no method {missing[0]!r}")
    kept = reached_methods(cls, entries, neutral)
    body = [f for f in cls.body if not (isinstance(f, ast.Expr) and isinstance(f.value, ast.Constant))
            and (not isinstance(f, (ast.FunctionDef, ast.AsyncFunctionDef)) or f.name in kept)]
    definitions = [s for s in tree.body if s is not cls and isinstance(
        s, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef, ast.Assign, ast.AnnAssign))]
    wanted, used = set(), _loaded_names(body + cls.decorator_list + cls.bases) - set(neutral)
    while used - wanted:
        wanted |= used
        used = wanted | {name for s in definitions if _defined_names(s) & wanted for name in _loaded_names([s])}
        used -= set(neutral)
    lines = text.splitlines(keepends=True)

    def segment(node) -> str:
        first = min([node.lineno] + [d.lineno for d in getattr(node, "decorator_list", [])]) - 1
        return "".join(lines[first:node.end_lineno])

    parts = [segment(s) for s in definitions if _defined_names(s) & wanted]
    header = "".join(lines[min([cls.lineno] + [d.lineno for d in cls.decorator_list]) - 1:cls.body[0].lineno - 1])
    return "".join(parts + [header] + [segment(f) for f in body]).encode()


def code_identity(roots, shallow=()) -> dict:
    """{"source": hash of the files reached, "files": how many, "versions": {package: version}}. A ``shallow``
    entry is a module counted by its own text only, or ``(module, class, entry methods[, neutral names])``: that text without the
    class's methods the entries do not reach (``pruned_text``)."""
    modules, external = closure(tuple(sorted(roots)))
    pruned = {entry[0]: entry for entry in shallow if not isinstance(entry, str)}  # (module, class, entries[, neutral])
    digest = hashlib.sha256()
    named = sorted(set(modules) | {e if isinstance(e, str) else e[0] for e in shallow})  # by module name: the
    for name in named:  # same code hashes alike wherever it is checked out
        text = pruned_text(*pruned[name]) if name in pruned and name not in modules else file_bytes(module_file(name))
        digest.update(name.encode() + b"\0" + text + b"\0")
    return {"source": digest.hexdigest()[:12], "files": len(named), "versions": package_versions(external)}


def script_identity(path) -> dict:
    """``code_identity`` of a script outside the packages (a recipe): its own text and the project modules
    it imports."""
    path = Path(path)
    project, _ = _imports(path, path.stem)
    ident = code_identity(sorted(project))
    digest = hashlib.sha256((ident["source"] + "\0").encode() + file_bytes(path))
    return ident | {"source": digest.hexdigest()[:12], "files": ident["files"] + 1}
