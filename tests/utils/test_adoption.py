"""Adopting an earlier commit's artefacts: only entries that commit built, only where this checkout's code for
their kind hashes alike, copied (never moved) under this checkout's fingerprint."""
import json
from pathlib import Path

from corde_rl.utils import adoption
from corde_rl.utils.cache import MANIFEST, damage, file_checksums, fingerprint_of

OLD = {"source": "aaaaaaaaaaaa", "files": 3, "versions": {"torch": "x"}}
NEW = {"source": "bbbbbbbbbbbb", "files": 3, "versions": {"torch": "x"}}


def entry(cache: Path, kind: str, code: dict, config: dict) -> Path:
    fp = fingerprint_of(kind, config, {"demos": "content:123"}, code)
    path = cache / kind / fp
    path.mkdir(parents=True)
    (path / "weights.pt").write_bytes(b"weights" + json.dumps(config).encode())
    (path / MANIFEST).write_text(json.dumps({"kind": kind, "fingerprint": fp, "config": config,
                                             "upstream": {"demos": "content:123"}, "code": code,
                                             "files": file_checksums(path)}))
    return path


def test_an_entry_the_commit_built_is_copied_under_this_checkouts_key_when_its_code_hashes_alike(tmp_path):
    built = entry(tmp_path, "teacher", OLD, {"steps": 1})
    other = entry(tmp_path, "teacher", {**OLD, "source": "cccccccccccc"}, {"steps": 2})  # another commit's
    concepts = entry(tmp_path, "concepts", OLD, {"k": 1})
    then = {"teacher": {"built": OLD, "now": NEW}, "concepts": {"built": OLD, "now": NEW}}
    now = {"teacher": NEW, "concepts": {**NEW, "source": "dddddddddddd"}}  # the concepts' code moved since
    found = {a.source: a for a in adoption.plan(tmp_path, then, now)}
    assert other not in found
    assert found[concepts].status == "this checkout's code for it differs" and not found[concepts].target
    teacher = found[built]
    assert teacher.status == "adopt" and teacher.target == fingerprint_of("teacher", {"steps": 1},
                                                                           {"demos": "content:123"}, NEW)
    before = (built / MANIFEST).read_text()
    copy = adoption.file_copy(teacher, "abc1234", NEW)
    record = json.loads((copy / MANIFEST).read_text())
    assert record["fingerprint"] == teacher.target and record["code"] == NEW
    assert record["adopted"] == {"from": built.name, "built_at": "abc1234", "built_code": OLD}
    assert damage(copy) is None and (copy / "weights.pt").read_bytes() == (built / "weights.pt").read_bytes()
    assert (built / MANIFEST).read_text() == before and damage(built) is None  # the original stands
    assert {a.source: a.status for a in adoption.plan(tmp_path, then, now)}[built] == "present"


def test_a_manifest_that_does_not_reproduce_its_fingerprint_is_not_adopted(tmp_path):
    built = entry(tmp_path, "teacher", OLD, {"steps": 1})
    record = json.loads((built / MANIFEST).read_text())
    (built / MANIFEST).write_text(json.dumps(record | {"config": {"steps": 9}}))
    [found] = adoption.plan(tmp_path, {"teacher": {"built": OLD, "now": NEW}}, {"teacher": NEW})
    assert found.status == "its manifest does not reproduce its fingerprint"


def test_the_identities_of_a_checkout_computed_apart_match_the_builders_own():
    """The subprocess that reads another checkout, run on this one, gives each kind the identity ``Builder.code``
    gives it here (old and current hasher are the same file)."""
    from corde_rl.builders import Builder, KIND_SOURCES

    then = adoption.code_identities(adoption.REPO, ["avoiding"])
    now = adoption.current_identities(Builder, then)
    assert set(then) == {k for k in KIND_SOURCES if k != "demos"} | {"demos:avoiding"}
    for name, identity in then.items():
        assert identity["built"] == identity["now"] == now[name], name
