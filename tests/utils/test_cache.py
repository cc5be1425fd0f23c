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


def test_a_changed_source_invalidates_the_artefact_and_everything_downstream(tmp_path):
    teacher_code = {"source": "aaa"}
    teacher = cached(tmp_path, "teacher", config={}, code=teacher_code, build=writer("t", []))
    corde = cached(tmp_path, "corde", config={}, upstream={"teacher": teacher}, code={"source": "ccc"},
                   build=writer("c", []))
    assert not cached(tmp_path, "corde", config={}, upstream={"teacher": teacher}, code={"source": "ccc"},
                      build=writer("x", [])).built
    new_teacher = cached(tmp_path, "teacher", config={}, code={"source": "bbb"}, build=writer("t2", []))
    assert new_teacher.built and new_teacher.fingerprint != teacher.fingerprint
    calls = []
    downstream = cached(tmp_path, "corde", config={}, upstream={"teacher": new_teacher}, code={"source": "ccc"},
                        build=writer("c2", calls))
    assert calls and downstream.fingerprint != corde.fingerprint  # rebuilt on the new teacher


def test_the_source_hash_follows_imports_and_ignores_the_rest(tmp_path, monkeypatch):
    import sys

    from corde_rl.utils import source_hash

    pkg = tmp_path / "corde_envs_probe"
    monkeypatch.setattr(source_hash, "PROJECT_PACKAGES", ("corde_envs_probe",))
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("from corde_envs_probe import b\n")
    (pkg / "b.py").write_text("def f():\n    from corde_envs_probe.c import g\n")
    (pkg / "c.py").write_text("X = 1\n")
    (pkg / "unrelated.py").write_text("Y = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("corde_envs_probe", None)

    def identity():
        source_hash.closure.cache_clear()
        source_hash.module_file.cache_clear()
        source_hash.file_bytes.cache_clear()  # as a new process would read the files
        return source_hash.code_identity(["corde_envs_probe.a"])["source"]

    base = identity()
    (pkg / "unrelated.py").write_text("Y = 2\n")
    assert identity() == base
    (pkg / "c.py").write_text("X = 2\n")  # reached through an import inside a function
    assert identity() != base


def test_a_pruned_shallow_builder_keys_each_kind_by_the_code_its_entry_reaches(tmp_path, monkeypatch):
    """Editing how one kind is built (a method, or a module-level helper only its entry reaches) re-keys that
    kind, not the others; a shared helper, constant or ``__init__`` re-keys all. Imports, docstrings, unused
    module-level code and the ``neutral`` registries re-key none (adding a kind must not retrain every teacher)."""
    import sys

    from corde_rl.utils import source_hash

    pkg = tmp_path / "corde_envs_probe"
    monkeypatch.setattr(source_hash, "PROJECT_PACKAGES", ("corde_envs_probe",))
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    body = {"init": "1", "shared": "2", "teacher": "3", "concepts": "4", "top": "5", "only_teacher": "6",
            "unused": "7", "registry": "8", "docs": "d", "imports": "os"}
    template = ('"""module {docs}"""\nimport {imports}\n\nTOP = {top}\nUNUSED = {unused}\nREGISTRY = [{registry}]\n\n\n'
                "def helper():\n    return {only_teacher}\n\n\n"
                "class B:\n    '''class {docs}'''\n\n"
                "    def __init__(self):\n        self.x = {init} + len(REGISTRY)\n\n"
                "    def shared(self):\n        return TOP + {shared}\n\n"
                "    def teacher(self):\n        return self.shared() + helper() + {teacher}\n\n"
                "    @staticmethod\n    def unused():\n        return 0\n\n"
                "    def concepts(self):\n        return self.shared() * {concepts}\n")

    def write():
        (pkg / "b.py").write_text(template.format(**body))

    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("corde_envs_probe", None)

    def identities():
        source_hash.closure.cache_clear()
        source_hash.module_file.cache_clear()
        source_hash.file_bytes.cache_clear()
        return tuple(source_hash.code_identity([], shallow=(("corde_envs_probe.b", "B", (entry,), ("REGISTRY",)),))
                     ["source"] for entry in ("teacher", "concepts"))

    write()
    base = identities()
    assert base[0] != base[1]
    for part, changed in (("concepts", (False, True)), ("teacher", (True, False)), ("shared", (True, True)),
                          ("init", (True, True)), ("top", (True, True)), ("only_teacher", (True, False)),
                          ("unused", (False, False)), ("registry", (False, False)), ("docs", (False, False)),
                          ("imports", (False, False))):
        before = identities()
        body[part] = "sys" if part == "imports" else body[part] + "0"
        write()
        after = identities()
        assert tuple(a != b for a, b in zip(after, before)) == changed, part
    with pytest.raises(ValueError, match="no method 'student'"):
        source_hash.code_identity([], shallow=(("corde_envs_probe.b", "B", ("student",)),))


def test_the_builders_key_each_kind_without_the_other_kinds_methods():
    """The teacher's key leaves out how the concept encoder and CoRDE are built; CoRDE's covers its teacher's."""
    import ast

    from corde_rl.builders import KIND_BUILDERS
    from corde_rl.utils.source_hash import file_bytes, module_file, reached_methods

    tree = ast.parse(file_bytes(module_file("corde_rl.builders")).decode())
    builder = next(n for n in tree.body if isinstance(n, ast.ClassDef) and n.name == "Builder")
    teacher, corde = reached_methods(builder, KIND_BUILDERS["teacher"]), reached_methods(builder, KIND_BUILDERS["corde"])
    assert {"teacher", "make_teacher", "demos", "replay_buffer"} <= teacher
    assert not {"concept_encoder", "corde", "corde_policy", "vdd", "evaluate"} & teacher
    assert teacher | {"concept_encoder", "corde_policy", "grown_corde"} <= corde
    from corde_rl.builders import KEY_NEUTRAL
    from corde_rl.utils.source_hash import pruned_text

    text = pruned_text("corde_rl.builders", "Builder", KIND_BUILDERS["teacher"], KEY_NEUTRAL).decode()
    assert "def teacher(" in text and "def data_key(" in text  # a module-level helper the teacher's key uses
    assert "KIND_SOURCES = " not in text and "GROWTH_CONCERNS" not in text and "def corde(" not in text


def test_a_run_keys_by_the_code_it_loaded_and_records_a_checkout_that_moved(tmp_path, monkeypatch):
    """Files are read once per process (``warm`` at the start): a file changed later in the run leaves the
    identity of what the run builds as it was; a new process sees the change. metrics.json's record names the
    commit at the start and, where the checkout moved, the commit at the write."""
    import sys

    from corde_rl.utils import run_record, source_hash

    pkg = tmp_path / "corde_envs_probe"
    monkeypatch.setattr(source_hash, "PROJECT_PACKAGES", ("corde_envs_probe",))
    pkg.mkdir()
    (pkg / "__init__.py").write_text("")
    (pkg / "a.py").write_text("X = 1\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    sys.modules.pop("corde_envs_probe", None)
    source_hash.closure.cache_clear()
    source_hash.module_file.cache_clear()
    assert source_hash.warm(("corde_envs_probe",)) == 2
    start = source_hash.code_identity(["corde_envs_probe.a"])["source"]
    (pkg / "a.py").write_text("X = 2\n")  # the checkout changes during the run
    source_hash.closure.cache_clear()
    assert source_hash.code_identity(["corde_envs_probe.a"])["source"] == start
    source_hash.file_bytes.cache_clear()  # a new process
    assert source_hash.code_identity(["corde_envs_probe.a"])["source"] != start

    monkeypatch.setattr(run_record, "_GIT_AT_START", {"commit": "a" * 40, "dirty": False})
    monkeypatch.setattr(run_record, "git_commit", lambda root=None: {"commit": "a" * 40, "dirty": False})
    assert run_record.moved_checkout() == {}
    monkeypatch.setattr(run_record, "git_commit", lambda root=None: {"commit": "b" * 40, "dirty": False})
    assert run_record.moved_checkout() == {"git_at_write": {"commit": "b" * 40, "dirty": False}}
    record = run_record.run_record()
    assert record["code"]["git"]["commit"] == "a" * 40 and record["code"]["git_at_write"]["commit"] == "b" * 40


def test_the_source_hash_is_the_same_wherever_the_code_is_checked_out(tmp_path, monkeypatch):
    """Two checkouts of one package (a worktree beside the install, a package mapped from another folder
    name) give one identity; a changed file gives another."""
    import sys

    from corde_rl.utils import source_hash

    monkeypatch.setattr(source_hash, "PROJECT_PACKAGES", ("corde_envs_probe",))
    identities = []
    for where, text in (("one/deep/checkout", "X = 1\n"), ("two", "X = 1\n"), ("three", "X = 2\n")):
        pkg = tmp_path / where / "corde_envs_probe"
        pkg.mkdir(parents=True)
        (pkg / "__init__.py").write_text("")
        (pkg / "a.py").write_text("from corde_envs_probe import c\n")
        (pkg / "c.py").write_text(text)
        monkeypatch.syspath_prepend(str(tmp_path / where))
        for name in [m for m in sys.modules if m.startswith("corde_envs_probe")]:
            sys.modules.pop(name)
        source_hash.closure.cache_clear()
        source_hash.module_file.cache_clear()
        assert source_hash.module_file("corde_envs_probe.a").is_relative_to(tmp_path / where)
        identities.append(source_hash.code_identity(["corde_envs_probe.a"])["source"])
    assert identities[0] == identities[1] != identities[2]


def test_two_processes_asking_for_one_artefact_build_it_once(tmp_path):
    import subprocess
    import sys

    script = (
        "import sys, time\n"
        "from pathlib import Path\n"
        "from corde_rl.utils.cache import cached\n"
        "def build(path, resume):\n"
        "    with open(sys.argv[2], 'a') as log: log.write('built\\n')\n"
        "    time.sleep(1.5)\n"
        "    (path / 'out.txt').write_text('x')\n"
        "a = cached(sys.argv[1], 'demos', config={'n': 1}, build=build)\n"
        "print(a.built)\n")
    log = tmp_path / "builds.log"
    procs = [subprocess.Popen([sys.executable, "-c", script, str(tmp_path / "cache"), str(log)],
                              stdout=subprocess.PIPE, text=True) for _ in range(2)]
    outs = sorted(p.communicate(timeout=120)[0].strip() for p in procs)
    assert outs == ["False", "True"]
    assert log.read_text().count("built") == 1


@pytest.mark.parametrize("damage", ["changed", "missing", "manifest"])
def test_a_damaged_entry_is_set_aside_named_and_rebuilt(tmp_path, damage):
    first = cached(tmp_path, "teacher", config={}, build=writer("good", []))
    if damage == "changed":
        (first.path / "out.txt").write_text("bad!")
    elif damage == "missing":
        (first.path / "out.txt").unlink()
    else:
        (first.path / "artefact.json").write_text("{not json")
    calls = []
    with pytest.warns(UserWarning, match="is damaged"):
        again = cached(tmp_path, "teacher", config={}, build=writer("rebuilt", calls))
    assert calls and (again.path / "out.txt").read_text() == "rebuilt"
    assert [p.name for p in (tmp_path / "teacher").glob("*.corrupt-*")]  # set aside, not deleted


def test_reuse_stale_takes_an_entry_of_other_code_and_flags_it(tmp_path):
    old = cached(tmp_path, "vdd", config={"k": 1}, code={"source": "old"}, build=writer("old", []))
    calls = []
    with pytest.warns(UserWarning, match="reuse_stale"):
        stale = cached(tmp_path, "vdd", config={"k": 1}, code={"source": "new"}, build=writer("new", calls),
                       reuse_stale=True)
    assert not calls and stale.stale and stale.path == old.path and stale.summary()["stale"]
    fresh = cached(tmp_path, "vdd", config={"k": 1}, code={"source": "new"}, build=writer("new", calls))
    assert calls and not fresh.stale


def test_reuse_stale_prefers_an_entry_built_on_the_same_upstream_bytes_and_names_one_that_is_not(tmp_path):
    """Of two stale teachers of one config, the one built on this run's demonstrations is taken even when the other
    is newer; with neither, the newest is taken and the warning names the upstream that differs."""
    import os

    demos_a = cached(tmp_path, "demos", config={}, code={"source": "aaa"}, build=writer("d1", []))
    teacher_a = cached(tmp_path, "teacher", config={}, upstream={"demos": demos_a}, code={"source": "t-old"},
                       build=writer("ta", []))
    demos_b = cached(tmp_path, "demos", config={}, code={"source": "bbb"}, build=writer("d2", []))
    teacher_b = cached(tmp_path, "teacher", config={}, upstream={"demos": demos_b}, code={"source": "t-old"},
                       build=writer("tb", []))
    os.utime(teacher_a.path / cache.MANIFEST, (1, 1))  # teacher_b is the newer
    with pytest.warns(UserWarning, match="reuse_stale") as caught:
        found = cached(tmp_path, "teacher", config={}, upstream={"demos": demos_a}, code={"source": "t-new"},
                       build=writer("t", []), reuse_stale=True)
    assert found.stale and found.path == teacher_a.path and "other demos" not in str(caught[0].message)
    demos_c = cached(tmp_path, "demos", config={}, code={"source": "ccc"}, build=writer("d3", []))
    with pytest.warns(UserWarning, match=f"on other demos \\(content:{demos_b.content}, this run's "
                                         f"content:{demos_c.content}\\)"):
        found = cached(tmp_path, "teacher", config={}, upstream={"demos": demos_c}, code={"source": "t-new"},
                       build=writer("t", []), reuse_stale=True)
    assert found.stale and found.path == teacher_b.path


def test_an_upstream_rebuilt_with_other_bytes_rekeys_what_was_built_on_it(tmp_path):
    teacher = cached(tmp_path, "teacher", config={}, build=writer("t", []))
    corde = cached(tmp_path, "corde", config={}, upstream={"teacher": teacher}, build=writer("c", []))
    (teacher.path / "out.txt").write_text("another teacher")  # replaced behind the cache's back
    with pytest.warns(UserWarning, match="is damaged"):
        rebuilt = cached(tmp_path, "teacher", config={}, build=writer("t, trained again", []))
    assert rebuilt.fingerprint == teacher.fingerprint and rebuilt.content != teacher.content
    calls = []
    again = cached(tmp_path, "corde", config={}, upstream={"teacher": rebuilt}, build=writer("c2", calls))
    assert calls and again.fingerprint != corde.fingerprint


def test_an_upstream_rebuilt_by_other_code_into_the_same_bytes_keeps_what_was_built_on_it(tmp_path):
    demos = cached(tmp_path, "demos", config={}, code={"source": "aaa"}, build=writer("d", []))
    teacher = cached(tmp_path, "teacher", config={}, upstream={"demos": demos}, build=writer("t", []))
    same_bytes = cached(tmp_path, "demos", config={}, code={"source": "bbb"}, build=writer("d", []))
    assert same_bytes.built and same_bytes.fingerprint != demos.fingerprint
    calls = []
    again = cached(tmp_path, "teacher", config={}, upstream={"demos": same_bytes}, build=writer("t2", calls))
    assert not calls and again.fingerprint == teacher.fingerprint
    other_bytes = cached(tmp_path, "demos", config={}, code={"source": "ccc"}, build=writer("d, other", []))
    rebuilt = cached(tmp_path, "teacher", config={}, upstream={"demos": other_bytes}, build=writer("t3", calls))
    assert calls and rebuilt.fingerprint != teacher.fingerprint


def test_each_kinds_code_identity_covers_what_shapes_it_and_not_what_only_the_students_use():
    """A teacher's weights do not depend on the LoRA experts or the router: editing them must not retrain every
    teacher (a LIBERO one takes hours); CoRDE's identity covers them. Demos cover the task's demonstrator."""
    from corde_rl.builders import KIND_SOURCES
    from corde_rl.utils.source_hash import closure

    teacher, _ = closure(KIND_SOURCES["teacher"])
    corde, _ = closure(KIND_SOURCES["corde"])
    demos, _ = closure(KIND_SOURCES["demos"] + ("corde_rl.tasks.libero",))
    students = {"corde_rl.nets.lora", "corde_rl.nets.lora_experts", "corde_rl.nets.router", "corde_rl.policies.corde"}
    assert not students & set(teacher) and students <= set(corde)
    assert {"corde_rl.nets.denoisers", "corde_rl.training.teacher", "corde_rl.objectives.diffusion"} <= set(teacher)
    assert "corde_rl.tasks.libero.demonstrator" in demos and not {"corde_rl.policies.diffusion"} & set(demos)


def test_a_teachers_training_runs_none_of_the_modules_its_identity_leaves_out(monkeypatch):
    """``NOT_RUN_BY``: the sampling modules a teacher's code imports (and what only they import) do not key its
    artefact, so its training must not run a line of them: a sampler's change then leaves its weights alone."""
    import sys

    from corde_rl.builders import KIND_SOURCES
    from corde_rl.data.replay import make_replay_buffer
    from corde_rl.training.teacher import train_diffusion_policy
    from corde_rl.utils import source_hash
    from tests.training.runner import episodes, teacher_net

    roots = tuple(sorted(KIND_SOURCES["teacher"]))
    kept = set(source_hash.closure(roots)[0])
    source_hash.closure.cache_clear()
    monkeypatch.setattr(source_hash, "NOT_RUN_BY", {})
    everything = set(source_hash.closure(roots)[0])
    source_hash.closure.cache_clear()
    left_out = {str(source_hash.module_file(m)) for m in everything - kept}
    assert {str(source_hash.module_file("corde_rl.diffusion.samplers"))} <= left_out
    data = episodes()
    teacher = teacher_net()
    teacher.set_normalizers(data["observation"], data["action"])
    buffer = make_replay_buffer(data, n_obs_steps=2, horizon=8, batch_size=8)
    ran = set()

    def watch(frame, event, arg):
        if event == "call" and frame.f_code.co_filename in left_out:
            ran.add(f"{frame.f_code.co_filename}:{frame.f_code.co_name}")

    def watched(fn):
        sys.setprofile(watch)
        try:
            return fn()
        finally:
            sys.setprofile(None)

    watched(lambda: train_diffusion_policy(teacher, buffer, steps=3, warmup=1, progress=False))
    assert not ran, sorted(ran)
    watched(lambda: teacher.sample_chunk(data["observation"][:2].reshape(1, 2, -1), nfe=2, sampler="ddim"))
    assert ran  # the watch does see a sampler run
