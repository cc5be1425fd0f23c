"""scripts/cache_snapshot.sh: the artefact store through a branch's own history and back, as a clone of that
branch alone sees it, without locks or half-builds, and with the branch's files untouched."""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = Path("scripts") / "cache_snapshot.sh"


def run(repo: Path, *args, cache: Path, skip: str = "") -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(repo / SCRIPT), *args], capture_output=True, text=True, cwd=repo,
                          env={**os.environ, "CACHE_DIR": str(cache), "SNAPSHOT_SKIP": skip}, timeout=120)


def git(repo: Path, *args) -> str:
    return subprocess.run(["git", "-C", str(repo), *args], capture_output=True, text=True, check=True).stdout.strip()


def branch_without_history(name: str) -> None:
    """A branch at a root commit of HEAD's tree: no snapshot of main's history comes into the test."""
    root = subprocess.run(["git", "-C", str(ROOT), "commit-tree", "HEAD^{tree}", "-m", "test root"],
                          capture_output=True, text=True, check=True,
                          env={**os.environ, "GIT_AUTHOR_NAME": "t", "GIT_AUTHOR_EMAIL": "t@localhost",
                               "GIT_COMMITTER_NAME": "t", "GIT_COMMITTER_EMAIL": "t@localhost"}).stdout.strip()
    git(ROOT, "branch", name, root)


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs the git checkout")
def test_a_snapshot_rides_in_the_branch_history_and_a_clone_of_that_branch_alone_restores_it(tmp_path):
    """Locks, half-built directories, checkpoints' previous copies and the kinds SNAPSHOT_SKIP names stay out."""
    cache, back, branch = tmp_path / "cache", tmp_path / "back", f"test-snapshot-{os.getpid()}"
    (cache / "teacher" / "abc").mkdir(parents=True)
    (cache / "teacher" / "abc" / "teacher.pt").write_bytes(bytes(range(256)) * 4)
    (cache / "teacher" / "def.resume").mkdir()
    (cache / "teacher" / "def.resume" / "teacher_state.pt").write_bytes(b"state")
    (cache / "teacher" / "def.resume" / "teacher_state.prev.pt").write_bytes(b"older state")
    (cache / "demos" / "ghi").mkdir(parents=True)
    (cache / "demos" / "ghi" / "data.npz").write_bytes(b"demos")
    (cache / "teacher" / "abc.lock").write_text("")
    (cache / "teacher" / "def.tmp-123").mkdir()
    (cache / "teacher" / "def.tmp-123" / "partial").write_text("half")
    branch_without_history(branch)
    try:
        tip = git(ROOT, "rev-parse", branch)
        saved = run(ROOT, "save", branch, cache=cache, skip="demos")
        assert saved.returncode == 0, saved.stderr
        joined = git(ROOT, "rev-parse", branch)
        assert git(ROOT, "rev-parse", f"{joined}^1") == tip
        assert git(ROOT, "rev-parse", f"{joined}^{{tree}}") == git(ROOT, "rev-parse", f"{tip}^{{tree}}")
        clone = tmp_path / "clone"
        git(tmp_path, "clone", "--quiet", "--single-branch", "--branch", branch, f"file://{ROOT}", str(clone))
        shutil.copy(ROOT / SCRIPT, clone / SCRIPT)  # this checkout's script, maybe not yet committed
        restored = run(clone, "restore", cache=back)
        assert restored.returncode == 0, restored.stderr
        files = sorted(str(p.relative_to(back)) for p in back.rglob("*") if p.is_file())
        assert files == ["teacher/abc/teacher.pt", "teacher/def.resume/teacher_state.pt"]
        assert (back / "teacher" / "abc" / "teacher.pt").read_bytes() == bytes(range(256)) * 4
    finally:
        subprocess.run(["git", "-C", str(ROOT), "branch", "-D", branch], capture_output=True)
    missing = run(ROOT, "restore", branch, cache=back)
    assert missing.returncode == 1 and f"no branch {branch}" in missing.stderr


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs the git checkout")
def test_a_later_snapshot_is_the_child_of_the_last_and_carries_only_what_changed(tmp_path):
    """The second snapshot's diff holds the new artefact alone; its tree keeps the first one's files that cache/
    no longer has; one that would add more than SNAPSHOT_MAX_MB is refused and the branch stays where it was."""
    cache, back, branch = tmp_path / "cache", tmp_path / "back", f"test-snapshot-inc-{os.getpid()}"
    (cache / "demos" / "a").mkdir(parents=True)
    (cache / "demos" / "a" / "data.bin").write_bytes(b"d" * 4096)
    branch_without_history(branch)
    try:
        assert run(ROOT, "save", branch, cache=cache).returncode == 0
        first = git(ROOT, "rev-parse", f"{branch}^2")
        shutil.rmtree(cache / "demos")
        (cache / "teacher" / "b").mkdir(parents=True)
        (cache / "teacher" / "b" / "teacher.pt").write_bytes(b"t" * 1024)
        saved = run(ROOT, "save", branch, cache=cache)
        assert saved.returncode == 0, saved.stderr
        second = git(ROOT, "rev-parse", f"{branch}^2")
        assert git(ROOT, "rev-parse", f"{second}^") == first
        assert git(ROOT, "diff-tree", "-r", "--name-status", first, second).split() == ["A", "teacher/b/teacher.pt"]
        before = git(ROOT, "rev-parse", branch)
        (cache / "teacher" / "c").mkdir()
        (cache / "teacher" / "c" / "big.pt").write_bytes(os.urandom(3 << 20))
        refused = subprocess.run(["bash", str(ROOT / SCRIPT), "save", branch], capture_output=True, text=True,
                                 cwd=ROOT, env={**os.environ, "CACHE_DIR": str(cache), "SNAPSHOT_MAX_MB": "2"})
        assert refused.returncode == 3 and "would add 3 MiB" in refused.stderr
        assert git(ROOT, "rev-parse", branch) == before
        assert run(ROOT, "restore", branch, cache=back).returncode == 0
        files = sorted(str(p.relative_to(back)) for p in back.rglob("*") if p.is_file())
        assert files == ["demos/a/data.bin", "teacher/b/teacher.pt"]
    finally:
        subprocess.run(["git", "-C", str(ROOT), "branch", "-D", branch], capture_output=True)
