"""Adopting the artefacts an earlier commit built, where this checkout's code for their kind is the same.

An artefact is keyed by its code identity (``corde_rl.utils.source_hash``). When the identity changes but the
code that shapes a kind does not (the hasher itself changed, or another kind's code moved the builders' text),
an entry built by the earlier commit is exactly what this code would build. ``adopt(cache, commit)`` finds each
finished entry the commit built (its manifest's identity is the commit's own), checks that the current hasher
gives the commit's code of that kind the same identity as this checkout's, and files a copy (hard links, a new
manifest naming where it came from) under this checkout's fingerprint. Nothing is moved or deleted; an entry
whose code differs is left alone, named with the reason.
"""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import tarfile
import tempfile
from dataclasses import dataclass
from pathlib import Path

from corde_rl.utils import source_hash
from corde_rl.utils.cache import MANIFEST, damage, fingerprint_of

REPO = Path(__file__).resolve().parents[2]


@dataclass
class Adoption:
    kind: str
    source: Path  # the entry the commit built
    target: str  # its fingerprint under this checkout's code ("" when not adoptable)
    status: str  # "adopt", "adopted", "present" or why not


def code_identities(root: Path, tasks: list[str]) -> dict:
    """{kind or "demos:<task>": {"built": the identity root's own hasher gives, "now": the current hasher's}} of
    the checkout at ``root``, in a subprocess that imports root's package."""
    from corde_rl.builders import KEY_NEUTRAL

    script = Path(__file__).with_name("identities_at_checkout.py")
    env = dict(os.environ, PYTHONPATH=str(root), PYTHONWARNINGS="ignore")
    run = f"import runpy; runpy.run_path({str(script)!r}, run_name='__main__')"  # no script dir on sys.path
    done = subprocess.run([sys.executable, "-c", run, str(Path(source_hash.__file__)), str(root),
                           json.dumps(list(KEY_NEUTRAL)), json.dumps(sorted(tasks))],
                          cwd=root, env=env, capture_output=True, text=True)
    if done.returncode:
        raise RuntimeError(f"identities at {root} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def checkout(commit: str, into: Path, repo: Path = REPO) -> Path:
    """The tree of ``commit`` unpacked under ``into`` (no work tree is touched)."""
    archive = into / "tree.tar"
    with open(archive, "wb") as out:
        subprocess.run(["git", "-C", str(repo), "archive", "--format=tar", commit], stdout=out, check=True)
    root = into / "tree"
    with tarfile.open(archive) as tar:
        tar.extractall(root, filter="data")
    return root


def entries(cache_dir: Path):
    for manifest in sorted(Path(cache_dir).glob(f"*/*/{MANIFEST}")):
        try:
            yield manifest.parent, json.loads(manifest.read_text())
        except (OSError, ValueError):
            continue


def identity_name(record: dict) -> str:
    kind = record["kind"]
    return f"demos:{record['config'].get('task')}" if kind == "demos" else kind


def plan(cache_dir: Path, then: dict, now: dict) -> list[Adoption]:
    """What ``adopt`` would do with each entry, given the commit's identities (``then``) and this checkout's
    (``now``: {name: this checkout's code identity})."""
    out = []
    for path, record in entries(cache_dir):
        kind, name, code = record.get("kind"), identity_name(record), record.get("code", {})
        if name not in then or name not in now:
            continue
        if code.get("source") != then[name]["built"]["source"] or code != then[name]["built"]:
            continue  # built by other code than the commit's
        if fingerprint_of(kind, record["config"], record["upstream"], code) != record["fingerprint"]:
            out.append(Adoption(kind, path, "", "its manifest does not reproduce its fingerprint"))
        elif then[name]["now"] != now[name]:
            out.append(Adoption(kind, path, "", "this checkout's code for it differs"))
        elif damage(path) is not None:
            out.append(Adoption(kind, path, "", f"damaged: {damage(path)}"))
        else:
            target = fingerprint_of(kind, record["config"], record["upstream"], now[name])
            present = (path.parent / target / MANIFEST).exists()
            out.append(Adoption(kind, path, target, "present" if present else "adopt"))
    return out


def file_copy(adoption: Adoption, commit: str, code: dict) -> Path:
    """A hard-linked copy of the entry under its new fingerprint, its manifest naming the original."""
    final = adoption.source.parent / adoption.target
    tmp = final.with_name(f"{adoption.target}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    shutil.copytree(adoption.source, tmp, copy_function=os.link)
    record = json.loads((adoption.source / MANIFEST).read_text())
    (tmp / MANIFEST).unlink()  # a linked manifest would rewrite the original's
    record |= {"fingerprint": adoption.target, "code": code,
               "adopted": {"from": adoption.source.name, "built_at": commit, "built_code": record["code"]}}
    (tmp / MANIFEST).write_text(json.dumps(record, indent=2, default=str))
    tmp.rename(final)
    return final


def adopt(cache_dir: str | Path, commit: str, *, dry_run: bool = False, repo: Path = REPO) -> list[Adoption]:
    from corde_rl.builders import Builder

    cache_dir = Path(cache_dir)
    tasks = sorted({r["config"].get("task") for _, r in entries(cache_dir) if r.get("kind") == "demos"} - {None})
    with tempfile.TemporaryDirectory(prefix="corde-adopt-") as tmp:
        then = code_identities(checkout(commit, Path(tmp), repo), tasks)
    now = current_identities(Builder, then)
    found = plan(cache_dir, then, now)
    for adoption in found:
        if adoption.status == "adopt" and not dry_run:
            file_copy(adoption, commit, now[identity_name(json.loads((adoption.source / MANIFEST).read_text()))])
            adoption.status = "adopted"
    return found


def current_identities(builder_class, then: dict) -> dict:
    """This checkout's identity of each kind the commit knew, by ``Builder.code``."""
    import importlib
    import types

    from corde_rl.tasks.registry import task_module

    out = {}
    for name in then:
        kind, _, task = name.partition(":")
        if task and task_module(task) is None:
            continue
        module = task and (importlib.import_module(task_module(task)) and task_module(task))
        fake = types.SimpleNamespace(task=types.new_class("Task", exec_body=lambda ns: ns.update(
            __module__=module))() if module else None)
        try:
            out[name] = builder_class.code(fake, kind)
        except KeyError:
            continue  # a kind this checkout no longer has
    return out
