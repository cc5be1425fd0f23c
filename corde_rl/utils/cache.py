"""One train-once-then-reuse helper for every artefact (demos, teacher, concept encoder, CoRDE, VDD).

An artefact's directory is named by its fingerprint: a hash of its kind, the kind's code/format
version, the config that shapes it and the fingerprints of the artefacts it was built from (a
CoRDE by its teacher's and its encoder's), so a changed upstream artefact or a version bump
builds a new one. It is built in a temporary directory and renamed into place only when
finished, so an interrupted build never shadows a good one and a failed rebuild loses nothing.
"""
import hashlib
import json
import os
import shutil
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

# bump a kind's version when the code that builds it changes what it builds
ARTEFACT_VERSIONS = {"demos": 2, "teacher": 2, "concepts": 2, "corde": 2, "vdd": 2}
MANIFEST = "artefact.json"


def config_hash(*parts) -> str:
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Artefact:
    kind: str
    fingerprint: str
    path: Path  # the artefact's directory
    built: bool  # built by this call (False: reused from the cache)


def fingerprint_of(kind: str, config, upstream: dict | None = None) -> str:
    if kind not in ARTEFACT_VERSIONS:
        raise ValueError(f"unknown artefact kind '{kind}'; known: {sorted(ARTEFACT_VERSIONS)}")
    return config_hash({"kind": kind, "version": ARTEFACT_VERSIONS[kind], "config": config,
                        "upstream": dict(sorted((upstream or {}).items()))})


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def remove_abandoned(kind_dir: Path, fingerprint: str) -> None:
    """Deletes half-built directories of ``fingerprint`` whose builder process is gone (a killed run)."""
    for stale in kind_dir.glob(f"{fingerprint}.tmp-*"):
        pid = stale.name.rsplit("-", 1)[-1]
        if pid.isdigit() and not _alive(int(pid)):
            shutil.rmtree(stale, ignore_errors=True)


def cached(cache_dir: str | Path, kind: str, *, config, build: Callable[[Path], None], upstream: dict | None = None,
           rebuild: bool = False) -> Artefact:
    """The artefact ``kind`` for ``config`` and ``upstream`` ({name: fingerprint}): reused when a finished
    one exists (and ``rebuild`` is false), else ``build(directory)`` writes it into a fresh directory."""
    fingerprint = fingerprint_of(kind, config, upstream)
    final = Path(cache_dir) / kind / fingerprint
    if (final / MANIFEST).exists() and not rebuild:
        return Artefact(kind, fingerprint, final, False)
    remove_abandoned(final.parent, fingerprint)
    tmp = final.with_name(f"{fingerprint}.tmp-{os.getpid()}")
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        build(tmp)
        manifest = {"kind": kind, "version": ARTEFACT_VERSIONS[kind], "config": config, "upstream": upstream or {},
                    "created": time.strftime("%Y-%m-%d %H:%M:%S")}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, default=str))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        raise
    old = final.with_name(f"{fingerprint}.old-{os.getpid()}")
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    return Artefact(kind, fingerprint, final, True)
