import json
from pathlib import Path

import pytest

from corde_rl.utils.logging import HeaderCSVLogger, log_config, log_metrics, make_logger

CONFIG = {"nfe": 4, "warm_start": True, "sampler": "ddim", "tau": 0.1, "missing": None,
          "experts": {"n_experts": 8, "rank": 4}, "seeds": [0, 1, 2]}


def scalar_lines(tmp_path: Path, experiment: str, name: str) -> list[str]:
    return (tmp_path / "logs" / experiment / "scalars" / f"{name}.csv").read_text().splitlines()


def test_csv_scalar_file_has_header_then_step_value_rows(tmp_path):
    logger = make_logger("csv", tmp_path, experiment="exp")
    assert isinstance(logger, HeaderCSVLogger)
    for step, value in [(0, 1.5), (10, 0.25), (20, -3.0)]:
        log_metrics(logger, {"loss": value, "note": "not a scalar"}, step)
    assert scalar_lines(tmp_path, "exp", "loss") == ["step,loss", "0,1.5", "10,0.25", "20,-3.0"]
    assert not (tmp_path / "logs" / "exp" / "scalars" / "note.csv").exists()
    logger.log_scalar("loss_ints", 2, step=None)  # torchrl's default step: the count so far
    logger.log_scalar("loss_ints", 3, step=None)
    assert scalar_lines(tmp_path, "exp", "loss_ints") == ["step,loss_ints", "0,2.0", "1,3.0"]


def test_csv_nested_names_make_subfolders_with_headers(tmp_path):
    logger = make_logger("csv", tmp_path, experiment="exp")
    log_metrics(logger, {"train/loss": 0.5, "eval/success/rate": 1}, 3)
    log_metrics(logger, {"train/loss": 0.125}, 4)
    assert scalar_lines(tmp_path, "exp", "train/loss") == ["step,train/loss", "3,0.5", "4,0.125"]
    assert scalar_lines(tmp_path, "exp", "eval/success/rate") == ["step,eval/success/rate", "3,1.0"]


def test_csv_reopened_file_gets_no_second_header(tmp_path):
    log_metrics(make_logger("csv", tmp_path, experiment="exp"), {"train/loss": 1.0}, 0)
    log_metrics(make_logger("csv", tmp_path, experiment="exp"), {"train/loss": 2.0}, 1)  # a resumed run
    assert scalar_lines(tmp_path, "exp", "train/loss") == ["step,train/loss", "0,1.0", "1,2.0"]


def test_csv_config_written_and_read_back(tmp_path):
    logger = make_logger("csv", tmp_path, experiment="exp", config=CONFIG)
    path = tmp_path / "logs" / "exp" / "config.json"
    assert logger.config_path == path
    assert json.loads(path.read_text()) == CONFIG
    assert not (tmp_path / "logs" / "exp" / "scalars" / "nfe.csv").exists()  # not a scalar
    log_config(logger, {"nfe": 1, "eval": {"episodes": 10}})  # later calls update it
    assert json.loads(path.read_text()) == {**CONFIG, "nfe": 1, "eval": {"episodes": 10}}


def test_csv_config_from_omegaconf(tmp_path):
    omegaconf = pytest.importorskip("omegaconf")
    cfg = omegaconf.OmegaConf.create({"nfe": 2, "eval": {"nfe": "${nfe}"}})
    logger = make_logger("csv", tmp_path, experiment="exp")
    log_config(logger, cfg)
    assert json.loads(logger.config_path.read_text()) == {"nfe": 2, "eval": {"nfe": 2}}


def test_unknown_backend_rejected(tmp_path):
    with pytest.raises(ValueError, match="logger.backend"):
        make_logger("nope", tmp_path, experiment="exp")


def test_wandb_offline_records_config(tmp_path, monkeypatch):
    pytest.importorskip("wandb")
    monkeypatch.setenv("WANDB_MODE", "offline")
    monkeypatch.setenv("WANDB_DIR", str(tmp_path))
    monkeypatch.setenv("WANDB_SILENT", "true")
    logger = make_logger("wandb", tmp_path, experiment="exp", project="corde_rl_test", wandb_mode="offline",
                         config=CONFIG)
    run = logger.experiment
    try:
        assert run.offline and run.project == "corde_rl_test"
        config = dict(run.config)
        for key, value in CONFIG.items():
            assert config[key] == value, key
        log_metrics(logger, {"train/loss": 0.5}, 0)
        log_config(logger, {"nfe": 1})
        assert run.config["nfe"] == 1
    finally:
        run.finish()
    # the offline run's transaction log (what ``wandb sync`` uploads) carries the config items
    (record,) = tmp_path.glob("wandb/offline-run-*/run-*.wandb")
    data = record.read_bytes()
    assert b"warm_start" in data and b"n_experts" in data
