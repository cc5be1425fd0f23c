"""Checks on the public API of corde_rl as a whole (fast: imports and reads files, builds nothing).

* public constructors and functions with more than four parameters take keywords only: at most
  their first two parameters (the principal objects) may be passed by position;
* every name in a subpackage's ``__all__`` imports, and the task registry knows the shipped tasks;
* the library outside ``corde_rl/tasks/`` is task-agnostic: it never names a task ("avoiding");
* README.md and docs/ link and cite only paths inside the repository.
"""
from __future__ import annotations

import dataclasses
import importlib
import inspect
import os
import pkgutil
import re
from pathlib import Path

import pytest

import corde_rl

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "corde_rl"

MAX_PARAMETERS = 4  # more than this many parameters: keywords only ...
MAX_POSITIONAL = 2  # ... past the first two (the principal objects)


def _modules() -> list:
    modules = [corde_rl]
    for info in pkgutil.walk_packages(corde_rl.__path__, "corde_rl."):
        modules.append(importlib.import_module(info.name))
    return modules


MODULES = _modules()


def _positional_overflow(func, *, bound: bool) -> inspect.Signature | None:
    """``func``'s signature if it breaks the keyword-only rule, else None."""
    try:
        signature = inspect.signature(func)
    except (TypeError, ValueError):  # builtins without a signature
        return None
    params = list(signature.parameters.values())
    if bound and params and params[0].name in ("self", "cls"):
        params = params[1:]
    named = [p for p in params if p.kind not in (p.VAR_POSITIONAL, p.VAR_KEYWORD)]
    positional = [p for p in named if p.kind in (p.POSITIONAL_ONLY, p.POSITIONAL_OR_KEYWORD)]
    has_varargs = any(p.kind == p.VAR_POSITIONAL for p in params)
    if len(named) > MAX_PARAMETERS and (len(positional) > MAX_POSITIONAL or has_varargs):
        return signature
    return None


def _public_callables():
    """(qualified name, callable, bound) for every public class constructor and function that a
    corde_rl module defines (re-exports are checked where they are defined)."""
    for module in MODULES:
        for name, obj in sorted(vars(module).items()):
            if name.startswith("_") or getattr(obj, "__module__", None) != module.__name__:
                continue
            qualified = f"{module.__name__}.{name}"
            if inspect.isclass(obj):
                if dataclasses.is_dataclass(obj) or "__init__" in vars(obj):
                    yield qualified, obj.__init__, True
            elif inspect.isfunction(obj):
                yield qualified, obj, False


def test_public_constructors_and_functions_with_many_parameters_take_keywords():
    offenders = [f"{name}{signature}" for name, func, bound in _public_callables()
                 if (signature := _positional_overflow(func, bound=bound)) is not None]
    assert not offenders, (
        f"public constructors / functions with more than {MAX_PARAMETERS} parameters must make every parameter "
        f"after the first {MAX_POSITIONAL} keyword-only ('*', or @dataclass(kw_only=True)):\n  "
        + "\n  ".join(offenders))


def test_the_keyword_rule_sees_the_main_constructors():
    """The walk above reaches the classes and functions the rule is about (guards the test itself)."""
    names = {name for name, _, _ in _public_callables()}
    for expected in ("corde_rl.policies.diffusion.DiffusionPolicy", "corde_rl.nets.lora_experts.LoRAExperts",
                     "corde_rl.modules.concept_prior.ConceptPriorNet", "corde_rl.evaluation.rollouts.RolloutResult",
                     "corde_rl.data.replay.make_replay_buffer", "corde_rl.diffusion.samplers.sample",
                     "corde_rl.tasks.reach.ReachEnv", "corde_rl.benchmark.cells.Cell"):
        assert expected in names, expected


SUBPACKAGES = [m for m in MODULES if hasattr(m, "__path__")]


@pytest.mark.parametrize("package", [m for m in SUBPACKAGES if hasattr(m, "__all__")], ids=lambda m: m.__name__)
def test_every_exported_name_imports(package):
    assert len(set(package.__all__)) == len(package.__all__), f"{package.__name__}.__all__ repeats a name"
    missing = [name for name in package.__all__ if getattr(package, name, None) is None]
    assert not missing, f"{package.__name__}.__all__ names what it does not provide: {missing}"
    namespace: dict = {}
    exec(f"from {package.__name__} import *", namespace)  # noqa: S102
    assert set(package.__all__) <= set(namespace)


def test_the_subpackages_export_their_api():
    exported = {m.__name__ for m in SUBPACKAGES if getattr(m, "__all__", None)}
    for name in ("concepts", "config", "corde", "data", "diffusion", "envs", "evaluation", "metrics", "modules",
                 "nets", "objectives", "policies", "tasks", "training"):
        assert f"corde_rl.{name}" in exported, f"corde_rl.{name} has no __all__"


def test_the_shipped_tasks_are_registered():
    from corde_rl.tasks import task_names

    assert {"avoiding", "reach"} <= set(task_names())


def _text_files(folder: Path):
    for path in sorted(folder.rglob("*")):
        if path.is_file() and "__pycache__" not in path.parts:
            try:
                yield path, path.read_text(encoding="utf-8")
            except UnicodeDecodeError:  # binary
                continue


def test_the_library_outside_the_tasks_is_task_agnostic():
    tasks = PACKAGE / "tasks"
    hits = []
    for path, text in _text_files(PACKAGE):
        if tasks in path.parents:
            continue
        for number, line in enumerate(text.splitlines(), 1):
            if re.search("avoiding", line, re.IGNORECASE):
                hits.append(f"{path.relative_to(ROOT)}:{number}: {line.strip()}")
    assert not hits, ("only corde_rl/tasks/ may name a task; reword these to be task-agnostic:\n  "
                      + "\n  ".join(hits))


# --------------------------------------------------------------------------------------------------
# Docs cite only the repository
# --------------------------------------------------------------------------------------------------

DOC_FILES = [ROOT / "README.md", *sorted((ROOT / "docs").rglob("*.md"))]
LINK = re.compile(r"!?\[[^\]]*\]\(\s*<?([^)\s>]+)>?(?:\s+\"[^\"]*\")?\s*\)")
URL = re.compile(r"^[a-zA-Z][a-zA-Z0-9+.-]*:")  # http:, https:, mailto:, ...
PARENT_PATH = re.compile(r"(?<![\w.])((?:\.\./)+[\w./-]*)")
HOST_PATH = re.compile(r"(?<![\w.~/-])(/(?:work|home|root|Users|mnt)/[^\s)`'\"\]]*)")
OUTSIDE_NAME = re.compile(r"(?<![\w./-])(shared/[^\s)`'\"\]]*|file://[^\s)`'\"\]]*)")


def _inside(path: Path) -> bool:
    return os.path.commonpath([ROOT, os.path.normpath(path)]) == str(ROOT)


def _outside_citations(doc: Path, text: str) -> list[str]:
    found = []
    for number, line in enumerate(text.splitlines(), 1):
        where = f"{doc.relative_to(ROOT)}:{number}"
        for target in LINK.findall(line):
            if target.startswith("#") or (URL.match(target) and not target.startswith("file:")):
                continue
            local = target.split("#")[0]
            if not local:
                continue
            resolved = Path(local) if local.startswith("/") else doc.parent / local
            if not _inside(resolved):
                found.append(f"{where}: link to {target} (outside the repository)")
            elif not resolved.exists():
                found.append(f"{where}: link to {target} (no such file in the repository)")
        for cited in PARENT_PATH.findall(line):
            if not _inside(doc.parent / cited):
                found.append(f"{where}: cites {cited} (outside the repository)")
        for pattern in (HOST_PATH, OUTSIDE_NAME):
            found += [f"{where}: cites {cited} (outside the repository)" for cited in pattern.findall(line)]
    if "REFERENCE.md" in text and not any(ROOT.rglob("REFERENCE.md")):
        found += [f"{doc.relative_to(ROOT)}:{n}: cites REFERENCE.md (not in the repository)"
                  for n, line in enumerate(text.splitlines(), 1) if "REFERENCE.md" in line]
    return sorted(set(found))


def test_the_docs_cite_only_paths_inside_the_repository():
    found = [hit for doc in DOC_FILES if doc.exists() for hit in _outside_citations(doc, doc.read_text())]
    assert not found, "README.md / docs/ must not link or cite paths outside the repository:\n  " + "\n  ".join(found)


@pytest.mark.parametrize("line, bad", [
    ("see [the notes](../shared/REFERENCE.md)", True),
    ("as in `../../shared/paper.pdf`", True),
    ("the reference at shared/REFERENCE.md", True),
    ("copied from /home/someone/x.py", True),
    ("[home](file:///tmp/x.md)", True),
    ("[composing](composing.md), [results](results.md#table)", False),
    ("[readme](../README.md) and <run>/config.json, p/ab", False),
    ("[torchrl](https://pytorch.org/rl/) and [top](#top)", False),
])
def test_the_docs_check_flags_outside_paths(line, bad):
    doc = ROOT / "docs" / "example.md"
    assert bool(_outside_citations(doc, line)) == bad, _outside_citations(doc, line)
