"""scripts/summarise_runs.py: runs grouped by name, mean ± std as the report prints, mixed schemes refused."""
import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

SCRIPT = Path(__file__).resolve().parents[2] / "scripts" / "summarise_runs.py"
spec = importlib.util.spec_from_file_location("summarise_runs", SCRIPT)
summarise_runs = importlib.util.module_from_spec(spec)
spec.loader.exec_module(summarise_runs)


def _run(root: Path, name: str, success: float, entropy: float, **scheme) -> Path:
    d = root / name
    d.mkdir()
    (d / "metrics.json").write_text(json.dumps({"success_rate": success, "task_entropy": entropy, "nfe": 2,
                                                "sampler": "ddim"} | scheme))
    return d


def test_groups_by_name_and_takes_the_spread_over_runs(tmp_path):
    runs = [_run(tmp_path, f"seed{i}_ddim", s, e) for i, (s, e) in enumerate([(0.4, 0.9), (0.5, 0.8), (0.6, 0.85)])]
    runs.append(_run(tmp_path, "seed0_ancestral", 0.7, 0.95, sampler="ancestral"))
    out = summarise_runs.summarise(runs)
    assert out["ddim"]["runs"] == 3 and out["ancestral"]["runs"] == 1
    assert out["ddim"]["success_rate"][:2] == pytest.approx((0.5, np.std([0.4, 0.5, 0.6])))
    assert out["ancestral"]["scheme"]["sampler"] == "ancestral"


def test_refuses_a_group_of_different_schemes_and_a_missing_run(tmp_path):
    runs = [_run(tmp_path, "seed0_x", 0.4, 0.9), _run(tmp_path, "seed1_x", 0.5, 0.9, nfe=1)]
    with pytest.raises(ValueError, match="'x' used different schemes"):
        summarise_runs.summarise(runs)
    with pytest.raises(FileNotFoundError, match="no metrics.json"):
        summarise_runs.summarise([tmp_path / "absent_run"])
