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
    git(ROOT, "branch", branch, "HEAD")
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
