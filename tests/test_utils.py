"""The shared helpers of the entry points."""

from __future__ import annotations

import json
import math

import pytest
import torch
from omegaconf import OmegaConf

from src.bench import flatten
from src.utils import get_metric_value, task_wrapper, write_metrics_json


def test_write_metrics_json(tmp_path):
    path = write_metrics_json(
        {"test/epe": torch.tensor(1.25), "n": 3, "bad": float("nan"), "vec": torch.ones(2)},
        tmp_path,
    )
    assert path == tmp_path / "metrics.json"
    data = json.loads(path.read_text())
    assert data == {"bad": None, "n": 3.0, "test/epe": 1.25}
    assert not list(tmp_path.glob("*.tmp"))


def test_get_metric_value():
    assert math.isclose(get_metric_value({"val/epe": torch.tensor(0.5)}, "val/epe"), 0.5)
    assert get_metric_value({}, None) is None
    with pytest.raises(KeyError, match=r"val/epe.*logged metrics: \['val/loss'\]"):
        get_metric_value({"val/loss": 1.0}, "val/epe")


def test_task_wrapper_reraises_and_closes_wandb(tmp_path, monkeypatch):
    import wandb

    monkeypatch.setenv("WANDB_MODE", "offline")

    @task_wrapper
    def failing(cfg):
        wandb.init(dir=str(tmp_path), mode="offline", project="t")
        assert wandb.run is not None
        raise RuntimeError("boom")

    cfg = OmegaConf.create({"paths": {"output_dir": str(tmp_path)}})
    with pytest.raises(RuntimeError, match="boom"):
        failing(cfg)
    assert wandb.run is None


def test_flatten():
    assert flatten({"a": {"b": 1, "c": {"d": 2.0}}, "e": "x"}) == {"a/b": 1, "a/c/d": 2.0, "e": "x"}


def test_report_user_errors_prints_one_line_and_exits_2(capsys):
    from src.utils.errors import USER_ERROR_EXIT, UserError, report_user_errors

    @report_user_errors
    def bad():
        raise UserError("data/x.yaml:3: row_delay_s must be > 0")

    with pytest.raises(SystemExit) as info:
        bad()
    assert info.value.code == USER_ERROR_EXIT == 2
    err = capsys.readouterr().err
    assert err == "error: data/x.yaml:3: row_delay_s must be > 0\n"

    @report_user_errors
    def bug():
        raise KeyError("not a user error")

    with pytest.raises(KeyError):  # a bug keeps its traceback
        bug()


def test_run_info_records_the_code_machine_and_times(tmp_path, monkeypatch):
    import subprocess

    from src.utils import utils

    utils.code_version.cache_clear()
    head = subprocess.run(
        ["git", "rev-parse", "HEAD"], cwd=utils.PROJECT_ROOT, capture_output=True, text=True
    ).stdout.strip()
    first = utils.code_version()
    # the version is read once: a later change of the checkout does not alter what a job records
    monkeypatch.setattr(utils, "_git", lambda *a: "0" * 40)
    path = utils.write_run_info(tmp_path, 100.0, 160.5)
    info = json.loads(path.read_text())
    assert info["git_commit"] == first["git_commit"] == head and len(head) == 40
    assert isinstance(info["git_dirty"], bool)
    assert info["wall_s"] == 60.5 and info["machine"]["cores"] >= 1
    assert info["machine"]["torch"] == torch.__version__
    utils.code_version.cache_clear()
