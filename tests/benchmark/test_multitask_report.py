import pytest

from corde_rl.benchmark.cells import Cell
from corde_rl.benchmark.multitask_report import multitask_section
from corde_rl.benchmark.report import write_section


class ThreeTasks:
    name, title, groups = "toy3", "Toy three-task suite", ["a-v3", "b-v3", "c-v3"]


def cell(method, seed, per_task, **extra):
    metrics = {"success_rate": sum(per_task.values()) / 3, "success_rate_per_task": per_task, "n_episodes": 30,
               "sampler": "ddim", "nfe": 1, "n_action_steps": 1, "warm_start": 0.2} | extra
    return Cell(method=method, recipe="distill_corde", seed=seed), metrics


def test_section_lists_each_task_the_macro_mean_and_the_incremental_figures(tmp_path):
    results = dict([cell("corde", 0, {"a-v3": 1.0, "b-v3": 0.5, "c-v3": 0.0}, ppl=2.0, params_trainable=10),
                    cell("corde", 1, {"a-v3": 0.8, "b-v3": 0.5, "c-v3": 0.2}, ppl=3.0, params_trainable=10),
                    cell("diffusion_policy", 0, {"a-v3": 1.0, "b-v3": 1.0, "c-v3": 1.0}),
                    cell("incremental", 0, {"a-v3": 1.0, "b-v3": 1.0, "c-v3": 1.0}, old_tasks=["a-v3", "b-v3"],
                         new_tasks=["c-v3"], forgetting=0.02, new_over_retrain_all=0.95, time_over_retrain_all=0.3,
                         steps_over_retrain_all=0.3, params_added=100, params_base_experts=300,
                         base={"n_experts": 2, "old_tasks_success": 0.9, "new_tasks_success": 0.1, "success_rate": 0.6,
                               "train_seconds": 100.0, "train_steps": 20},
                         incremental={"n_experts": 3, "old_tasks_success": 0.88, "new_tasks_success": 0.8,
                                      "success_rate": 0.85, "train_seconds": 30.0, "train_steps": 6})])
    text = multitask_section(ThreeTasks(), results, seeds=[0, 1], figures=tmp_path, command="cmd")
    assert "| a-v3 | 1.000 | 0.900 ± 0.100 |" in text  # teacher (one seed: no spread), CoRDE: mean ± std over seeds
    assert "| **macro mean** | **1.000** | **0.500 ± 0.000** |" in text
    assert "| seeds | 1/1 | 2/2 |" not in text and "| seeds | 1/2 | 2/2 |" in text
    assert "| + K' experts grown, old experts frozen | 3 | 0.880 | 0.800 |" in text
    assert "forgetting (old-task success, base − after growth): 0.020" in text
    assert "diffusion_policy seed 1" in text and "corde seed 1" not in text.split("## Cells not run yet")[1]
    assert (tmp_path / "toy3_per_task.png").stat().st_size > 1000


def test_sections_replace_their_own_block_and_keep_the_others(tmp_path):
    report = tmp_path / "results.md"
    report.write_text("# Old results without markers\n")
    write_section(report, "one", "# One\nfirst")
    assert report.read_text().startswith("<!-- section: one -->") and "Old results" not in report.read_text()
    write_section(report, "two", "# Two\nsecond")
    write_section(report, "one", "# One\nrewritten")
    text = report.read_text()
    assert "rewritten" in text and "first" not in text and "second" in text
    assert text.index("# One") < text.index("# Two")  # the order is kept
    assert text.count("<!-- section: one -->") == 1


@pytest.mark.parametrize("name", ["avoiding", "mt10", "reach", "mt1"])
def test_every_task_has_a_benchmark_table(name):
    from hydra import compose, initialize_config_dir

    from tests.test_recipes import ROOT

    with initialize_config_dir(config_dir=str(ROOT / "recipes" / "config"), version_base="1.3"):
        cfg = compose(config_name="benchmark", overrides=[f"task={name}"])
    assert "corde" in cfg.table.methods and (name == "avoiding") == (f"task={name}" not in cfg.table.common)
