"""Bad input fails fast, before any training, with a message naming the key, file or value; damaged
files are named or rebuilt and nothing already saved is lost (the issue's probes, one test each)."""
import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
import torch

ROOT = Path(__file__).resolve().parents[1]
ENV = {**os.environ, "OMP_NUM_THREADS": "1"}


def recipe(name: str, *overrides: str, cache=None, out=None) -> subprocess.CompletedProcess:
    extra = [f"cache_dir={cache}"] if cache else []
    extra += [f"hydra.run.dir={out}"] if out else []
    return subprocess.run([sys.executable, str(ROOT / "recipes" / f"{name}.py"), "budget=smoke", "progress=false",
                           *extra, *overrides], capture_output=True, text=True, cwd=ROOT, timeout=600, env=ENV)


def fails_fast(proc: subprocess.CompletedProcess, *needles: str, cache: Path | None = None) -> str:
    """The run failed, said each of ``needles``, and built nothing (no teacher, encoder or CoRDE)."""
    text = proc.stdout + proc.stderr
    assert proc.returncode != 0, text[-2000:]
    for needle in needles:
        assert needle in text, f"{needle!r} not in:\n{text[-2000:]}"
    assert "Traceback" not in text or "HYDRA_FULL_ERROR" in text, text[-2000:]
    if cache is not None:
        for kind in ("teacher", "concepts", "corde", "vdd"):
            assert not [p for p in (cache / kind).glob("*") if not p.name.endswith(".lock")], kind
    return text


@pytest.fixture(scope="module")
def smoke(tmp_path_factory):
    """A smoke teacher and CoRDE (Avoiding) to misuse."""
    base = tmp_path_factory.mktemp("bad_input")
    proc = recipe("distill_corde", "eval_teacher=false", "eval.n_episodes=2", cache=base / "cache", out=base / "run")
    assert proc.returncode == 0, proc.stderr[-3000:]
    teacher = next((base / "cache" / "teacher").glob("*/teacher.pt"))
    encoder = next((base / "cache" / "concepts").glob("*/encoder.pt"))
    return base, teacher, base / "run" / "corde.pt", encoder


BAD_SETTINGS = [
    (["env.action_limit=-0.02"], ["env.action_limit=-0.02", "must be > 0"]),
    (["env.max_steps=0"], ["env.max_steps=0", "integer >= 1"]),
    (["env.max_steps=abc"], ["env.max_steps='abc'", "integer >= 1"]),
    (["+retrian=true"], ["retrian", "did you mean retrain"]),
    (["retrain=[techer]"], ["retrain=[techer]", "must list artefact kinds"]),
    (["task=mt1", "env.env_names=push-v3"], ["env.env_names='push-v3'", "env.env_names=[push-v3]"]),
    (["task=mt1", "env.env_names=[psh-v3]"], ["'psh-v3' is not a Meta-World v3 env (did you mean push-v3?)"]),
    (["task=mt10", "distill.tasks=[psh-v3]"], ["distill.tasks", "psh-v3"]),
    (["checkpoint_every=-1"], ["checkpoint_every"]),
]


@pytest.mark.parametrize("overrides,needles", BAD_SETTINGS[:1] + BAD_SETTINGS[3:4])
def test_a_bad_setting_stops_the_recipe_before_anything_is_built(tmp_path, overrides, needles):
    fails_fast(recipe("distill_corde", *overrides, cache=tmp_path / "cache", out=tmp_path / "run"), *needles,
               cache=tmp_path / "cache")


@pytest.mark.parametrize("overrides,needles", BAD_SETTINGS)
def test_a_bad_setting_is_refused_by_the_recipe_opening(overrides, needles):
    """What ``start_run`` and the Builder's constructor check (before any artefact), in this process."""
    from hydra import compose, initialize_config_dir

    from corde_rl.builders import Builder, check_top_level_keys, yaml_keys
    from corde_rl.config import validate_config

    if any(o.startswith("task=mt") for o in overrides):
        pytest.importorskip("metaworld")
    config = ROOT / "recipes" / "config"
    with initialize_config_dir(config_dir=str(config), version_base="1.3"):
        cfg = compose(config_name="distill_corde", overrides=["budget=smoke", *overrides])
    with pytest.raises(ValueError) as err:
        check_top_level_keys(cfg, yaml_keys(config / "distill_corde.yaml"))
        validate_config(cfg)
        Builder(cfg)
    for needle in needles:
        assert needle in str(err.value), f"{needle!r} not in {err.value}"


def test_evaluate_names_a_checkpoint_of_the_wrong_kind_task_or_shape(smoke, tmp_path):
    base, teacher, corde, encoder = smoke
    fails_fast(recipe("evaluate", f"checkpoint={encoder}"), "'autocgp' checkpoint", "'diffusion_policy' or 'corde'")
    fails_fast(recipe("evaluate", f"checkpoint={teacher}", "task=reach"), "trained on task 'avoiding', not 'reach'")
    fails_fast(recipe("evaluate", f"checkpoint={corde}", "eval.nfe=100"), "eval.nfe=100", "fresh_start=0.8")
    damaged = tmp_path / "teacher.pt"
    damaged.write_bytes(teacher.read_bytes()[:1000])
    fails_fast(recipe("evaluate", f"checkpoint={damaged}"), str(damaged), "damaged")


def test_latency_refuses_a_corde_passed_as_the_teacher(smoke):
    base, teacher, corde, _ = smoke
    fails_fast(recipe("benchmark", "part=latency", f"checkpoint={corde}", "latency.quality=false",
                      "latency.rollouts=false"), "is a 'corde' checkpoint", "'diffusion_policy'")


def test_a_truncated_cached_memmap_is_rebuilt_not_trusted(smoke):
    base, *_ = smoke
    demos = next(p for p in (base / "cache" / "demos").iterdir() if p.is_dir() and "." not in p.name)
    victim = max((p for p in (demos / "data").rglob("*") if p.is_file()), key=lambda p: p.stat().st_size)
    size = victim.stat().st_size
    with open(victim, "r+b") as f:
        f.truncate(size // 2)
    proc = recipe("make_demos", cache=base / "cache", out=base / "demos_again")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "is damaged" in proc.stderr and "rebuilding" in proc.stderr
    assert victim.stat().st_size == size  # rebuilt whole
    assert list((base / "cache" / "demos").glob("*.corrupt-*"))  # the damaged copy set aside, not deleted


def test_a_replaced_cached_teacher_is_set_aside_and_rebuilt_before_anything_uses_it(smoke):
    """The CoRDE on it is kept only because the rebuilt teacher is byte-identical to the one it was distilled
    from (a teacher rebuilt with other bytes re-keys everything on it: tests/utils/test_cache.py)."""
    base, teacher, *_ = smoke
    original = teacher.read_bytes()
    payload = torch.load(teacher, weights_only=False)
    for value in payload["state_dict"].values():
        if value.is_floating_point():
            value.add_(1.0)
            break
    torch.save(payload, teacher)  # another teacher under the same name
    corde_before = {p.name for p in (base / "cache" / "corde").iterdir() if p.is_dir()}
    proc = recipe("distill_corde", "eval_teacher=false", "eval.n_episodes=2", cache=base / "cache",
                  out=base / "run_again")
    assert proc.returncode == 0, proc.stderr[-2000:]
    assert "teacher" in proc.stderr and "is damaged" in proc.stderr
    assert teacher.read_bytes() == original  # retrained, deterministically, to the same bytes
    assert list((base / "cache" / "teacher").glob("*.corrupt-*/teacher.pt"))  # the impostor kept aside
    metrics = json.loads((base / "run_again" / "metrics.json").read_text())
    assert metrics["artefacts"]["corde"]["fingerprint"] in corde_before


def test_resume_is_a_real_setting():
    from corde_rl.config.schema import RunConfig

    assert RunConfig.from_mapping({"resume": True}, "").resume is True
    with pytest.raises(ValueError, match="resume"):
        RunConfig.from_mapping({"resume": "maybe"}, "")
