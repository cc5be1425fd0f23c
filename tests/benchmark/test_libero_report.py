"""The four LIBERO suites side by side: per-suite records of finished cells, the macro mean over suites per
common seed, the paper's figures in their own column."""
import json

import numpy as np
import pytest

from corde_rl.benchmark.cells import Cell
from corde_rl.benchmark.libero_report import (SUITES, libero_section, load_suite_records, macro_over_suites,
                                              save_suite_record, suite_record)
from corde_rl.benchmark.multitask_report import multitask_section


def results(**success):
    """{Cell: metrics} with ``method=[success per seed]``."""
    return {Cell(method=m, recipe="distill_corde", seed=s): {"success_rate": v, "n_episodes": 500, "nfe": 2,
                                                              "sampler": "ddim", "n_action_steps": 4, "warm_start": None}
            for m, values in success.items() for s, v in enumerate(values)}


def test_the_mean_over_suites_is_taken_per_common_seed_and_only_with_all_four(tmp_path):
    per_suite = {"libero_spatial": [0.8, 0.9, 1.0], "libero_object": [0.9, 0.9], "libero_goal": [0.6, 0.7, 0.8],
                 "libero_10": [0.5, 0.3, 0.4]}
    for i, (suite, values) in enumerate(per_suite.items()):
        if i == 3:
            assert macro_over_suites(load_suite_records(tmp_path), "corde") is None  # three suites: no mean yet
        save_suite_record(tmp_path, suite, suite_record(results(corde=values, diffusion_policy=[0.7]), [f"code {i}"]))
    records = load_suite_records(tmp_path)
    assert list(records) == list(SUITES)  # the paper's order, whatever order they ran in
    stat = macro_over_suites(records, "corde")
    seed_means = [np.mean([0.8, 0.9, 0.6, 0.5]), np.mean([0.9, 0.9, 0.7, 0.3])]  # seed 2: not in L-Object
    assert stat.n == 2 and stat.mean == pytest.approx(np.mean(seed_means)) and stat.std == pytest.approx(np.std(seed_means))
    text = libero_section(records, n_seeds=3)
    assert "| CoRDE | 0.900 ± 0.082 (3/3) | 0.900 ± 0.000 (2/3) | 0.700 ± 0.082 (3/3) | 0.400 ± 0.082 (3/3) |" in text
    assert f"| {stat.mean:.3f} ± {stat.std:.3f} | 0.87 |" in text  # ours, then the paper's mean in its own column
    assert "| Diffusion Policy (teacher) | 0.700 (1/3) | 0.700 (1/3) | 0.700 (1/3) | 0.700 (1/3) | 0.700 | — |" in text
    assert "| VDD | — | — | — | — | — | — |" in text and "Suites not run yet: none" in text
    assert "- L-Long: code 3" in text and "4 actions per plan" in text


def test_a_record_is_replaced_whole_and_only_suites_are_recorded(tmp_path):
    save_suite_record(tmp_path, "libero_goal", suite_record(results(corde=[0.1]), []))
    save_suite_record(tmp_path, "libero_goal", suite_record(results(corde=[0.2, 0.4]), []))
    record = json.loads((tmp_path / "libero_goal.json").read_text())
    assert [r["success_rate"] for r in record["methods"]["corde"]] == [0.2, 0.4]
    assert "Suites not run yet: L-Spatial, L-Object, L-Long" in libero_section(load_suite_records(tmp_path), n_seeds=3)
    with pytest.raises(ValueError, match="not a LIBERO suite: 'mt10'"):
        save_suite_record(tmp_path, "mt10", {})


def test_a_libero_suite_section_names_libero_s_check_and_starts(tmp_path):
    class Suite:
        name, title, groups = "libero_object", "LIBERO-Object", ["a", "b"]

    rows = {Cell(method="corde", recipe="distill_corde", seed=0): {
        "success_rate": 0.5, "success_rate_per_task": {"a": 1.0, "b": 0.0}, "n_episodes": 100}}
    text = multitask_section(Suite(), rows, seeds=[0], figures=tmp_path, command="cmd")
    assert "LIBERO's own check" in text and "50 fixed initial states" in text and "Meta-World" not in text
