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
    assert [p.name for p in tmp_path.iterdir()] == ["metrics.json"]  # no temporary file left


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


def test_user_error_found_behind_hydra_instantiate(capsys):
    """Hydra's instantiate re-raises a constructor's error as InstantiationException ``from`` it:
    still a known user error, reported as one line."""
    import hydra

    from src.utils.errors import UserError, find_user_error, report_user_errors

    @report_user_errors
    def main():
        hydra.utils.instantiate({"_target_": "src.formats.processed.check_size", "size": [33, 32]})

    with pytest.raises(SystemExit) as info:
        main()
    assert info.value.code == 2
    err = capsys.readouterr().err.splitlines()
    assert len(err) == 1 and err[0].startswith("error: resolution=[33, 32]: width and height must")
    try:
        raise RuntimeError("wrapper") from KeyError("a bug")
    except RuntimeError as e:
        assert find_user_error(e) is None
    assert isinstance(find_user_error(UserError("x")), UserError)


def test_task_wrapper_logs_a_user_error_without_traceback(tmp_path, caplog):
    from src.utils.errors import UserError

    @task_wrapper
    def bad(cfg):
        raise UserError("data.root=/nope: processed folder does not exist")

    @task_wrapper
    def bug(cfg):
        raise KeyError("a bug")

    cfg = OmegaConf.create({"paths": {"output_dir": str(tmp_path)}})
    with caplog.at_level("ERROR"), pytest.raises(UserError):
        bad(cfg)
    failed = [r for r in caplog.records if r.levelname == "ERROR"]
    assert [r.getMessage() for r in failed] == [
        "Task failed: data.root=/nope: processed folder does not exist"
    ]
    assert failed[0].exc_info is None
    caplog.clear()
    with caplog.at_level("ERROR"), pytest.raises(KeyError):
        bug(cfg)
    assert [r.exc_info is not None for r in caplog.records if r.levelname == "ERROR"] == [True]


def test_hydra_ddp_patches_only_the_function_it_knows(caplog):
    import types

    from lightning.fabric.strategies.launchers import subprocess_script as fabric_launcher

    from src.utils import hydra_ddp

    assert hydra_ddp.install() is True  # the installed Lightning: patched
    assert fabric_launcher._hydra_subprocess_cmd is hydra_ddp.hydra_job_command
    gone = types.ModuleType("launcher_without_it")
    changed = types.ModuleType("launcher_changed")
    changed._hydra_subprocess_cmd = lambda local_rank, world: None
    for module, why in ((gone, "has no _hydra_subprocess_cmd"), (changed, "takes ['local_rank'")):
        with caplog.at_level("WARNING"):
            assert hydra_ddp.install([fabric_launcher, module]) is False
        assert why in caplog.text and "DDP inside a Hydra multirun is not supported" in caplog.text
        caplog.clear()
    assert not hasattr(gone, "_hydra_subprocess_cmd")  # nothing patched
    assert changed._hydra_subprocess_cmd is not hydra_ddp.hydra_job_command


def test_a_misspelled_option_names_the_closest(tmp_path):
    """Hydra's hint for a key not in the config is `+key=value`; a misspelled key given so is an
    error naming the config key and the closest options, not a TypeError inside Lightning."""
    from src.utils import instantiate
    from src.utils.errors import UserError
    from tests.conftest import compose_config

    def compose(overrides):
        return compose_config("train", overrides, output_dir=tmp_path)

    cfg = compose(["trainer.gradient_clip_val=1.0", "+trainer.gradient_clip=1"])
    assert cfg.trainer.gradient_clip_val == 1.0  # an option of the config: no `+` needed
    with pytest.raises(UserError, match=r"^trainer\.gradient_clip: .*Trainer takes no option") as e:
        instantiate(cfg.trainer, logger=False)
    assert "did you mean trainer.gradient_clip_val" in str(e.value)
    cfg = compose(["+model.net.lstm_forgetbias=2"])
    with pytest.raises(UserError, match=r"did you mean model\.net\.lstm_forget_bias\?"):
        instantiate(cfg.model)
    with pytest.raises(UserError, match=r"model\.net\.zzz: .* it takes: backbone, "):
        instantiate(compose(["+model.net.zzz=1"]).model)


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
