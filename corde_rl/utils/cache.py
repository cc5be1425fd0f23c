"""The artefact store: every artefact (demos, teacher, concept encoder, CoRDE, VDD, evaluation summaries) built once,
then reused.

An artefact's directory is named by its fingerprint: a hash of its kind, the config that shapes it,
the file contents of the artefacts it was built from (a CoRDE by its teacher's and its encoder's; an
upstream rebuilt into the same bytes by other code keeps everything downstream) and its code identity
(a hash of the source files that build it and the versions of torch, torchrl, tensordict, numpy, the
simulators; ``corde_rl.utils.source_hash``), so a changed config, upstream artefact or source file
builds a new one, and everything downstream whose inputs changed with it.

- Built in a temporary directory and renamed into place only when finished: an interrupted build
  never shadows a good one and a failed rebuild loses nothing. A build gets a resume directory of its
  own (``<fingerprint>.resume``) for the training loop's periodic checkpoints; it goes when the build
  finishes.
- Locked (``<fingerprint>.lock``, ``flock``): two processes asking for one artefact build it once;
  the second waits and reuses it.
- Verified: the manifest records every file's SHA-256, checked on each reuse; a damaged entry is moved
  aside (``<fingerprint>.corrupt-<time>``, nothing deleted), named, and rebuilt.
- ``reuse_stale``: with no entry for this code, an entry with the same config and upstream configs
  built by other code is reused and flagged (``Artefact.stale``) instead of rebuilt.
- Under data parallelism (``collective=True``) every rank runs ``build`` (the training needs them all)
  and rank 0 alone writes the entry; the others wait on a barrier, then load it.
"""
from __future__ import annotations

import contextlib
import fcntl
import hashlib
import json
import os
import shutil
import time
import warnings
from dataclasses import KW_ONLY, dataclass, field
from pathlib import Path
from typing import Callable

from corde_rl.utils import distributed

# bump a kind's version when what it stores changes shape (its code is hashed in any case)
ARTEFACT_VERSIONS = {"demos": 3, "teacher": 3, "concepts": 3, "corde": 3, "vdd": 3, "evaluations": 1,
                     "teacher_plans": 1}
MANIFEST = "artefact.json"


def config_hash(*parts) -> str:
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:12]


@dataclass(frozen=True)
class Artefact:
    kind: str
    fingerprint: str
    _: KW_ONLY
    path: Path  # the artefact's directory
    built: bool  # built by this call (False: reused from the cache)
    code: dict = field(default_factory=dict)  # the code identity recorded in its manifest
    stable_key: str = ""  # the fingerprint without code identities (what reuse_stale matches)
    stale: bool = False  # reused under reuse_stale from other code than this run's
    content: str = ""  # a hash of its files' checksums: a rebuilt upstream with other bytes re-keys downstream

    def summary(self) -> dict:
        return {"fingerprint": self.fingerprint, "source": self.code.get("source"), "stale": self.stale}


def _check_kind(kind: str) -> None:
    if kind not in ARTEFACT_VERSIONS:
        raise ValueError(f"unknown artefact kind '{kind}'; known: {sorted(ARTEFACT_VERSIONS)}")


def _upstream_keys(upstream) -> tuple[dict, dict]:
    """({name: fingerprint}, {name: stable key}) of upstream Artefacts or plain fingerprints."""
    fps, stable = {}, {}
    for name, up in sorted((upstream or {}).items()):
        # an upstream whose bytes are known is keyed by them alone: rebuilt by other code into the same
        # bytes (a demonstrator edit that leaves this task's demos unchanged), what was built on it stands
        fps[name] = (f"content:{up.content}" if up.content else up.fingerprint) if isinstance(up, Artefact) \
            else str(up)
        stable[name] = (up.stable_key or up.fingerprint) if isinstance(up, Artefact) else str(up)
    return fps, stable


def fingerprint_of(kind: str, config, upstream: dict | None = None, code: dict | None = None) -> str:
    _check_kind(kind)
    fps, _ = _upstream_keys(upstream)
    return config_hash({"kind": kind, "version": ARTEFACT_VERSIONS[kind], "config": config, "upstream": fps,
                        **({"code": code} if code else {})})


def stable_key_of(kind: str, config, upstream: dict | None = None) -> str:
    _check_kind(kind)
    _, stable = _upstream_keys(upstream)
    return config_hash({"kind": kind, "version": ARTEFACT_VERSIONS[kind], "config": config, "upstream": stable})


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


def file_checksums(directory: Path) -> dict[str, str]:
    out = {}
    for path in sorted(p for p in directory.rglob("*") if p.is_file() and p.name != MANIFEST):
        digest = hashlib.sha256()
        with open(path, "rb") as f:
            for block in iter(lambda: f.read(1 << 20), b""):
                digest.update(block)
        out[str(path.relative_to(directory))] = digest.hexdigest()
    return out


def damage(directory: Path) -> str | None:
    """What is wrong with a finished entry (unreadable manifest, a file missing, changed or added), or None."""
    try:
        manifest = json.loads((directory / MANIFEST).read_text())
    except (OSError, ValueError) as err:
        return f"its manifest is unreadable ({err})"
    recorded = manifest.get("files")
    if recorded is None:
        return "its manifest records no checksums (written by older code)"
    found = file_checksums(directory)
    for name, digest in recorded.items():
        if name not in found:
            return f"file {name} is missing"
        if found[name] != digest:
            return f"file {name} does not match its checksum"
    extra = sorted(set(found) - set(recorded))
    return f"it holds files the build did not write: {extra[:3]}" if extra else None


def read_manifest(directory: Path) -> dict:
    return json.loads((Path(directory) / MANIFEST).read_text())


@contextlib.contextmanager
def locked(path: Path, enabled: bool = True):
    """An exclusive ``flock`` on ``path`` for the block (released by the kernel if the holder dies)."""
    if not enabled:
        yield
        return
    path.parent.mkdir(parents=True, exist_ok=True)
    with open(path, "a") as handle:
        fcntl.flock(handle, fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(handle, fcntl.LOCK_UN)


def _from_manifest(final: Path, kind: str, fingerprint: str, built: bool, stale: bool = False) -> Artefact:
    manifest = read_manifest(final)
    return Artefact(kind, fingerprint, path=final, built=built, code=manifest.get("code", {}),
                    stable_key=manifest.get("stable_key", ""), stale=stale, content=config_hash(manifest.get("files", {})))


def _find_stale(kind_dir: Path, stable_key: str, upstream: dict) -> tuple[Path | None, dict]:
    """The newest intact entry of ``stable_key`` built on the same upstream bytes (``upstream``: the fingerprints
    this run's key holds), else the newest of any upstream; and {name: (its upstream, this run's)} where they differ."""
    matches = []
    for manifest in kind_dir.glob(f"*/{MANIFEST}"):
        try:
            recorded = json.loads(manifest.read_text())
            if recorded.get("stable_key") == stable_key and damage(manifest.parent) is None:
                built_on = recorded.get("upstream", {})
                differ = {k: (built_on.get(k), v) for k, v in upstream.items() if built_on.get(k) != v}
                matches.append((not differ, manifest.stat().st_mtime, manifest.parent, differ))
        except (OSError, ValueError):
            continue
    if not matches:
        return None, {}
    _, _, found, differ = max(matches, key=lambda m: m[:2])
    return found, differ


def cached(cache_dir: str | Path, kind: str, *, config, build: Callable[[Path, Path], None],
           upstream: dict | None = None, rebuild: bool = False, code: dict | None = None,
           reuse_stale: bool = False, collective: bool = False) -> Artefact:
    """The artefact ``kind`` for ``config``, ``upstream`` ({name: Artefact or fingerprint}) and ``code`` (its
    code identity): reused when a finished, intact one exists (and ``rebuild`` is false), else
    ``build(directory, resume_dir)`` writes it into a fresh directory."""
    strategy = distributed.current()
    fingerprint = fingerprint_of(kind, config, upstream, code)
    stable_key = stable_key_of(kind, config, upstream)
    kind_dir = Path(cache_dir) / kind
    final = kind_dir / fingerprint
    with locked(kind_dir / f"{fingerprint}.lock", enabled=strategy.is_main):
        decision, found = "build", None
        if strategy.is_main:
            decision, found = _decide(final, kind_dir, stable_key, rebuild, reuse_stale,
                                      _upstream_keys(upstream)[0])
        decision, found = strategy.broadcast_object((decision, found))
        if decision == "reuse":
            return _from_manifest(final, kind, fingerprint, False)
        if decision == "stale":
            return _from_manifest(Path(found), kind, Path(found).name, False, stale=True)
        if collective or strategy.is_main:
            _build(final, kind, fingerprint, stable_key, config, upstream, code, build, strategy)
    strategy.barrier()
    return _from_manifest(final, kind, fingerprint, True)


def _decide(final: Path, kind_dir: Path, stable_key: str, rebuild: bool, reuse_stale: bool, upstream: dict):
    if (final / MANIFEST).exists() and not rebuild:
        problem = damage(final)
        if problem is None:
            return "reuse", None
        aside = final.with_name(f"{final.name}.corrupt-{time.strftime('%Y%m%d-%H%M%S')}")
        final.rename(aside)
        warnings.warn(f"cache entry {final} is damaged ({problem}): moved to {aside}, rebuilding", stacklevel=3)
    if reuse_stale and not rebuild:
        found, differ = _find_stale(kind_dir, stable_key, upstream)
        if found is not None:
            other = "".join(f"; and on other {name} ({was}, this run's {now})" for name, (was, now) in differ.items())
            warnings.warn(f"reuse_stale: {found} was built by other code than this run's{other}; reused and flagged",
                          stacklevel=3)
            return "stale", str(found)
    return "build", None


def _build(final: Path, kind: str, fingerprint: str, stable_key: str, config, upstream, code, build,
           strategy) -> None:
    resume = final.with_name(f"{fingerprint}.resume")
    resume.mkdir(parents=True, exist_ok=True)
    tag = os.getpid() if strategy.is_main else f"rank{strategy.rank}-{os.getpid()}"
    tmp = final.with_name(f"{fingerprint}.tmp-{tag}")
    if strategy.is_main:
        remove_abandoned(final.parent, fingerprint)
    shutil.rmtree(tmp, ignore_errors=True)
    tmp.mkdir(parents=True)
    try:
        build(tmp, resume)
        if not strategy.is_main:
            return
        fps, _ = _upstream_keys(upstream)
        manifest = {"kind": kind, "version": ARTEFACT_VERSIONS[kind], "fingerprint": fingerprint,
                    "stable_key": stable_key, "config": config, "upstream": fps, "code": code or {},
                    "world_size": strategy.world_size, "created": time.strftime("%Y-%m-%d %H:%M:%S"),
                    "files": file_checksums(tmp)}
        (tmp / MANIFEST).write_text(json.dumps(manifest, indent=2, default=str))
    except BaseException:
        shutil.rmtree(tmp, ignore_errors=True)
        if strategy.is_main and resume.is_dir() and not any(resume.iterdir()):
            resume.rmdir()  # a training checkpoint in it is kept for resume=true
        raise
    finally:
        if not strategy.is_main:
            shutil.rmtree(tmp, ignore_errors=True)
    old = final.with_name(f"{fingerprint}.old-{os.getpid()}")
    if final.exists():
        final.rename(old)
    tmp.rename(final)
    shutil.rmtree(old, ignore_errors=True)
    shutil.rmtree(resume, ignore_errors=True)
