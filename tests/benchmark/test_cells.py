"""Benchmark cells: order, keys and when a cell counts as finished."""
import json

import pytest

from corde_rl.benchmark.cells import make_cells, read_cell, without_nulls

METHODS = {"dp": {"recipe": "train_teacher"}, "corde": {"recipe": "distill_corde", "overrides": ["distill=corde"]}}


def test_cells_run_seed_by_seed_and_carry_their_seed_overrides(tmp_path):
    cells = make_cells(METHODS, [0, 1], common=["budget=smoke"])
    assert [(c.method, c.seed) for c in cells] == [("dp", 0), ("corde", 0), ("dp", 1), ("corde", 1)]
    command = cells[3].command(tmp_path, tmp_path / "run", tmp_path / "cache")
    assert "distill.seed=1" in command and "eval.seeds=[1]" in command and "budget=smoke" in command
    assert command[-1] == "resume=true"  # an interrupted cell continues its builds from their checkpoints
    assert len({c.directory(tmp_path) for c in cells}) == 4


def test_a_changed_config_is_a_new_cell_and_a_cell_is_done_only_with_its_metrics(tmp_path):
    plain = make_cells(METHODS, [0], fingerprint=lambda recipe, overrides: "v1")
    changed = make_cells(METHODS, [0], fingerprint=lambda recipe, overrides: "v2")
    assert plain[1].directory(tmp_path) != changed[1].directory(tmp_path)
    run_dir = plain[1].directory(tmp_path)
    run_dir.mkdir(parents=True)
    (run_dir / "log.txt").write_text("interrupted")
    assert read_cell(plain[1], tmp_path) is None  # an interrupted cell is not finished
    (run_dir / "metrics.json").write_text(json.dumps({"success_rate": 0.5}))
    assert read_cell(plain[1], tmp_path) == {"success_rate": 0.5}


def test_an_unknown_recipe_is_refused():
    with pytest.raises(ValueError, match="recipe must be one of"):
        make_cells({"x": {"recipe": "train_everything"}}, [0])


def test_null_settings_do_not_change_a_config_key():
    from corde_rl.utils.cache import config_hash

    old = {"eval": {"nfe": 1, "warm_start": 0.2}, "seeds": [0, None]}
    new = {"eval": {"nfe": 1, "warm_start": 0.2, "noise_persistence": None}, "seeds": [0, None]}
    assert without_nulls(new) == old and config_hash(without_nulls(new)) == config_hash(without_nulls(old))
    assert without_nulls({"eval": {"noise_persistence": 0.8}}) != without_nulls({"eval": {}})


def finish(cell, cells_dir, metrics):
    d = cell.directory(cells_dir)
    d.mkdir(parents=True, exist_ok=True)
    (d / "cell.json").write_text(json.dumps({"config_key": cell.key(with_code=False), "code_key": cell.code_key}))
    (d / "metrics.json").write_text(json.dumps(metrics))


def test_a_cell_of_other_code_is_rerun_or_reused_flagged_with_reuse_stale(tmp_path):
    old = make_cells(METHODS, [0], code=lambda recipe: "code-a")[1]
    new = make_cells(METHODS, [0], code=lambda recipe: "code-b")[1]
    assert old.directory(tmp_path) != new.directory(tmp_path)
    finish(old, tmp_path, {"success_rate": 0.5})
    assert read_cell(new, tmp_path) is None  # other code: the cell runs again
    stale = read_cell(new, tmp_path, reuse_stale=True)
    assert stale["success_rate"] == 0.5 and stale["stale_cell"] == str(old.directory(tmp_path))


def test_a_damaged_cell_is_named_set_aside_and_run_again(tmp_path, capsys):
    cell = make_cells(METHODS, [0])[0]
    finish(cell, tmp_path, {})
    (cell.directory(tmp_path) / "metrics.json").write_text('{"success_rate": 0.')  # truncated
    assert read_cell(cell, tmp_path) is None
    assert "is damaged" in capsys.readouterr().err
    assert (cell.directory(tmp_path) / "metrics.json.damaged").exists()


def test_the_report_says_which_code_built_its_cells():
    """A recipe's code hash decides; commits are provenance (a dirty commit whose edits lie outside the
    recipe's code changes nothing), and recipes naturally differ from each other."""
    from corde_rl.benchmark.report import code_note

    cells = make_cells(METHODS, [0, 1])
    a, b = [c for c in cells if c.seed == 0][0], [c for c in cells if c.seed == 1][0]
    assert a.recipe == b.recipe
    same = {a: {"code": {"source": "s1", "git": {"commit": "abc"}}},
            b: {"code": {"source": "s1", "git": {"commit": "def", "dirty": True}}}}
    note = code_note(same)[0]
    assert note.startswith(f"Every cell below was built by one version of its recipe's code ({a.recipe} s1)")
    assert "commits abc, def (dirty)" in note
    mixed = {a: same[a], b: {"code": {"source": "s2", "git": {"commit": "def"}}, "stale_cell": "x"}}
    note = " ".join(code_note(mixed))
    assert "Warning: cells below come from different versions of their recipe's code" in note
    assert f"{a.recipe} s1: {a.method}/0" in note and f"{b.recipe} s2: {b.method}/1" in note
    assert f"Reused from other code (reuse_stale), not rebuilt: {b.method}/1" in note
    other = [c for c in cells if c.recipe != a.recipe]
    if other:  # two recipes, each one version: no warning
        assert code_note({a: same[a], other[0]: {"code": {"source": "t9"}}})[0].startswith("Every cell")


def test_a_verdict_says_beats_only_beyond_both_spreads():
    from corde_rl.benchmark.report import verdict

    assert verdict(0.014, 0.006, 0.010) == "beats it"
    assert verdict(0.014, 0.006, 0.017) == "within the spread"  # inside the wider spread
    assert verdict(-0.044, 0.017, 0.007) == "loses to it"
    assert verdict(0.0, 0.0, 0.0) == "within the spread"
