"""The one train-or-reuse helper: reuse, fingerprints over config / upstream / version, atomic builds."""
import pytest

from corde_rl.utils import cache
from corde_rl.utils.cache import cached, fingerprint_of


def entries(kind_dir):
    """The kind's directories and files but its lock files (which stay, empty, by design)."""
    return sorted(p.name for p in kind_dir.iterdir() if not p.name.endswith(".lock"))


def writer(text, calls):
    def build(path, resume=None):
        calls.append(path)
        (path / "out.txt").write_text(text)
    return build


def test_built_once_then_reused(tmp_path):
    calls = []
    first = cached(tmp_path, "teacher", config={"lr": 1}, upstream={"demos": "abc"}, build=writer("a", calls))
    again = cached(tmp_path, "teacher", config={"lr": 1}, upstream={"demos": "abc"}, build=writer("b", calls))
    assert first.built and not again.built and len(calls) == 1
    assert again.path == first.path and (again.path / "out.txt").read_text() == "a"


def test_fingerprint_covers_config_upstream_and_code_version(tmp_path, monkeypatch):
    base = fingerprint_of("corde", {"k": 8}, {"teacher": "t1", "concepts": "c1"})
    assert base != fingerprint_of("corde", {"k": 4}, {"teacher": "t1", "concepts": "c1"})
    assert base != fingerprint_of("corde", {"k": 8}, {"teacher": "t2", "concepts": "c1"})  # a retrained teacher
    assert base == fingerprint_of("corde", {"k": 8}, {"concepts": "c1", "teacher": "t1"})  # order does not matter
    monkeypatch.setitem(cache.ARTEFACT_VERSIONS, "corde", cache.ARTEFACT_VERSIONS["corde"] + 1)
    assert base != fingerprint_of("corde", {"k": 8}, {"teacher": "t1", "concepts": "c1"})  # changed code
    with pytest.raises(ValueError, match="unknown artefact kind 'nope'"):
        fingerprint_of("nope", {})


def test_a_failed_rebuild_keeps_the_finished_artefact_and_leaves_no_partial_directory(tmp_path):
    good = cached(tmp_path, "vdd", config={}, build=writer("good", []))

    def broken(path, resume=None):
        (path / "out.txt").write_text("half")
        raise RuntimeError("interrupted")

    with pytest.raises(RuntimeError, match="interrupted"):
        cached(tmp_path, "vdd", config={}, build=broken, rebuild=True)
    assert (good.path / "out.txt").read_text() == "good"
    assert entries(tmp_path / "vdd") == [good.fingerprint]
    with pytest.raises(RuntimeError):
        cached(tmp_path, "vdd", config={"other": 1}, build=broken)  # nothing finished: nothing appears
    assert entries(tmp_path / "vdd") == [good.fingerprint]


def test_a_killed_builders_directory_is_cleared_and_a_live_ones_kept(tmp_path):
    import os

    fp = fingerprint_of("demos", {"n": 1})
    dead = tmp_path / "demos" / f"{fp}.tmp-999999999"
    live = tmp_path / "demos" / f"{fp}.tmp-{os.getppid()}"
    for d in (dead, live):
        d.mkdir(parents=True)
    cached(tmp_path, "demos", config={"n": 1}, build=writer("x", []))
    assert not dead.exists() and live.exists()
