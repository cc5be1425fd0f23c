"""Benchmark cells: order, keys and when a cell counts as finished."""
import json

import pytest

from corde_rl.benchmark.cells import make_cells, read_cell, without_nulls

METHODS = {"dp": {"recipe": "train_teacher"}, "corde": {"recipe": "distill_corde", "overrides": ["distill=corde"]}}


def test_cells_run_seed_by_seed_and_carry_their_seed_overrides(tmp_path):
    cells = make_cells(METHODS, [0, 1], ["budget=smoke"])
    assert [(c.method, c.seed) for c in cells] == [("dp", 0), ("corde", 0), ("dp", 1), ("corde", 1)]
    command = cells[3].command(tmp_path, tmp_path / "run", tmp_path / "cache")
    assert "distill.seed=1" in command and "eval.seeds=[1]" in command and "budget=smoke" in command
    assert len({c.directory(tmp_path) for c in cells}) == 4


def test_a_changed_config_is_a_new_cell_and_a_cell_is_done_only_with_its_metrics(tmp_path):
    plain = make_cells(METHODS, [0], [], fingerprint=lambda recipe, overrides: "v1")
    changed = make_cells(METHODS, [0], [], fingerprint=lambda recipe, overrides: "v2")
    assert plain[1].directory(tmp_path) != changed[1].directory(tmp_path)
    run_dir = plain[1].directory(tmp_path)
    run_dir.mkdir(parents=True)
    (run_dir / "log.txt").write_text("interrupted")
    assert read_cell(plain[1], tmp_path) is None  # an interrupted cell is not finished
    (run_dir / "metrics.json").write_text(json.dumps({"success_rate": 0.5}))
    assert read_cell(plain[1], tmp_path) == {"success_rate": 0.5}


def test_an_unknown_recipe_is_refused():
    with pytest.raises(ValueError, match="recipe must be one of"):
        make_cells({"x": {"recipe": "train_everything"}}, [0], [])


def test_null_settings_do_not_change_a_config_key():
    from corde_rl.utils.cache import config_hash

    old = {"eval": {"nfe": 1, "warm_start": 0.2}, "seeds": [0, None]}
    new = {"eval": {"nfe": 1, "warm_start": 0.2, "noise_persistence": None}, "seeds": [0, None]}
    assert without_nulls(new) == old and config_hash(without_nulls(new)) == config_hash(without_nulls(old))
    assert without_nulls({"eval": {"noise_persistence": 0.8}}) != without_nulls({"eval": {}})
