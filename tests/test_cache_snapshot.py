"""scripts/cache_snapshot.sh: the artefact store through a git branch and back, without locks or half-builds."""
import os
import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
SCRIPT = ROOT / "scripts" / "cache_snapshot.sh"


def run(*args, cache: Path) -> subprocess.CompletedProcess:
    return subprocess.run(["bash", str(SCRIPT), *args], capture_output=True, text=True,
                          env={**os.environ, "CACHE_DIR": str(cache)}, timeout=120)


@pytest.mark.skipif(shutil.which("git") is None or not (ROOT / ".git").exists(), reason="needs the git checkout")
def test_a_snapshot_restores_the_store_and_leaves_out_locks_and_half_built_directories(tmp_path):
    cache, back, branch = tmp_path / "cache", tmp_path / "back", f"test-snapshot-{os.getpid()}"
    (cache / "teacher" / "abc").mkdir(parents=True)
    (cache / "teacher" / "abc" / "teacher.pt").write_bytes(bytes(range(256)) * 4)
    (cache / "teacher" / "def.resume").mkdir()
    (cache / "teacher" / "def.resume" / "teacher_state.pt").write_bytes(b"state")
    (cache / "teacher" / "abc.lock").write_text("")
    (cache / "teacher" / "def.tmp-123").mkdir()
    (cache / "teacher" / "def.tmp-123" / "partial").write_text("half")
    try:
        saved = run("save", branch, cache=cache)
        assert saved.returncode == 0, saved.stderr
        restored = run("restore", branch, cache=back)
        assert restored.returncode == 0, restored.stderr
        files = sorted(str(p.relative_to(back)) for p in back.rglob("*") if p.is_file())
        assert files == ["teacher/abc/teacher.pt", "teacher/def.resume/teacher_state.pt"]
        assert (back / "teacher" / "abc" / "teacher.pt").read_bytes() == bytes(range(256)) * 4
    finally:
        subprocess.run(["git", "-C", str(ROOT), "branch", "-D", branch], capture_output=True)
    missing = run("restore", branch, cache=back)
    assert missing.returncode == 1 and f"no branch {branch}" in missing.stderr
