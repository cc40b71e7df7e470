"""`train(cfg)` end to end: every experiment config on tiny data, DDP = one process, bad folders,
and the quick start (slow)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from omegaconf import open_dict

from src.data.processed import ProcessedFormatError
from src.models.checkpoints import safe_load_checkpoint
from src.train import train
from tests.conftest import CONF_DIR, ROOT, compose_config, run_app
from tests.models.tiny_data import write_tiny

# the training experiments (the group also holds evaluation ones, e.g. generalization_whu)
EXPERIMENTS = sorted(
    p.stem
    for p in (CONF_DIR / "experiment").glob("*.yaml")
    if p.stem == "quickstart" or p.stem.startswith("paper_")
)


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    return write_tiny(tmp_path_factory.mktemp("tiny_train"))


def _free_port() -> str:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return str(s.getsockname()[1])


def _config(tmp_path: Path, overrides: list[str]):
    cfg = compose_config("train", overrides, output_dir=tmp_path / "run")
    with open_dict(cfg):
        del cfg["hydra"]  # as in a real Hydra run: the task config has no hydra node
    return cfg


def _tiny_overrides(experiment: str, root: Path) -> list[str]:
    out = [
        f"experiment={experiment}",
        f"data.root={root}",
        "data.num_workers=0",
        "data.batch_size=2",
        "data.eval_batch_size=32",  # one test batch holds every test frame (fast_dev_run)
        "logger=csv",
        "extras.print_config=false",
        "trainer.accelerator=cpu",
    ]
    if experiment != "paper_rsdepthnet":
        out += ["model.backbone_weights=null", "model.log_images=0"]
    if experiment not in ("paper_rsposenet", "paper_rsdepthnet"):  # ResNet-34 once is enough
        out += ["model.backbone=resnet18"]
    if experiment == "quickstart":  # the simulated module: its sequences are the tiny ones
        out += ["data.sim.seqs=[1,2,7]"]
    return out


def test_the_default_experiment_is_the_quick_start(tmp_path):
    cfg = _config(tmp_path, [])
    assert "quickstart" in cfg.tags
    assert cfg.data._target_.endswith("SimTumRsDataModule")
    assert cfg.model.net.backbone == "resnet18"
    assert [p.loss for p in cfg.model.phases] == ["pose", "epe"]
    assert cfg.trainer.max_epochs == 30  # 20 + 10, derived from the phases


def test_max_epochs_follows_the_phases(tmp_path):
    phases = "model.phases=[{loss: pose, epochs: 3, lr: 1e-3}, {loss: epe, epochs: 4, lr: 1e-4}]"
    assert _config(tmp_path, [phases]).trainer.max_epochs == 7
    assert _config(tmp_path, ["model.phases.0.epochs=5"]).trainer.max_epochs == 15
    assert _config(tmp_path, ["experiment=paper_smarsc"]).trainer.max_epochs == 100
    depth = _config(tmp_path, ["experiment=paper_rsdepthnet"])
    assert depth.trainer.max_epochs == 100  # no phases: typed in the experiment
    assert _config(tmp_path, [phases, "trainer.max_epochs=2"]).trainer.max_epochs == 2


@pytest.mark.parametrize("experiment", EXPERIMENTS)
def test_every_experiment_fast_dev_run(tiny_root, tmp_path, experiment):
    overrides = [*_tiny_overrides(experiment, tiny_root), "++trainer.fast_dev_run=true"]
    cfg = _config(tmp_path, overrides)
    _, objects = train(cfg)
    written = json.loads((tmp_path / "run" / "metrics.json").read_text())
    if experiment == "paper_rsdepthnet":
        assert {"test/loss", "test/abs_rel"} <= set(written)
        return
    test_seqs = list(cfg.data.test_seqs)
    keys = {"test/epe", "test/epe_input", "test/ratio"}
    keys |= {f"test/seq{s:02d}/{k}" for s in test_seqs for k in ("epe", "epe_input", "ratio")}
    assert keys <= set(written)
    assert written["test/epe_input"] > 0
    assert objects["model"].net.sensors == cfg.model.sensors
    # the sensors setting reaches the data: IMU width of the batches
    sample = objects["datamodule"].splits["test"][0]
    assert sample["imu"].shape[-1] == {"none": 0, "acc": 3, "gyr": 3, "full": 6}[cfg.model.sensors]


def test_paper_settings_are_one_override_away(tmp_path):
    cfg = _config(tmp_path, ["experiment=paper_rsposenet"])
    assert cfg.model.net.backbone == "resnet34" and cfg.model.sensors == "full"
    assert [(p.loss, p.epochs, p.lr) for p in cfg.model.phases] == [
        ("pose", 50, 1e-3),
        ("epe", 50, 1e-4),
    ]
    assert cfg.trainer.max_epochs == 100 and cfg.data.batch_size == 32  # derived: 50 + 50
    assert list(cfg.data.test_seqs) == [2, 7] and list(cfg.data.val_range) == [0.45, 0.55]
    cfg = _config(tmp_path, ["experiment=paper_ablation_gyr", "data.batch_size=8"])
    assert (
        cfg.model.sensors == "gyr" and cfg.model.net.sensors == "gyr" and cfg.data.sensors == "gyr"
    )
    assert cfg.data.batch_size == 8
    assert cfg.callbacks.model_checkpoint.monitor == "val/epe"


def test_ddp_two_processes_match_one(tmp_path):
    # 7 test frames: 4 + 3 over two ranks, batches of 3 -> uneven batches, no frame counted twice
    root = write_tiny(tmp_path / "data", seqs=(1, 2), n_frames=7)
    base = [
        *_tiny_overrides("paper_rsposenet", root),
        "data.test_seqs=[2]",
        "train=false",
        "model.net.backbone=resnet18",
    ]
    base += ["data.batch_size=3", "callbacks=none", "logger=[]"]
    one, _ = train(_config(tmp_path / "one", [*base, "trainer.devices=1"]))
    os.environ["MASTER_PORT"] = _free_port()
    two, _ = train(_config(tmp_path / "two", [*base, "trainer=ddp_sim", "trainer.accelerator=cpu"]))
    for key in ("test/epe", "test/epe_input", "test/ratio", "test/seq02/epe", "test/pose_loss"):
        assert float(two[key]) == pytest.approx(float(one[key]), rel=1e-5), key


def test_bad_folder_is_one_clear_error(tmp_path):
    cfg = _config(
        tmp_path,
        [
            "experiment=paper_rsposenet",
            f"data.root={tmp_path / 'nowhere'}",
            "logger=csv",
            "model.backbone_weights=random",  # ImageNet is not reachable offline
        ],
    )
    with pytest.raises(ProcessedFormatError, match="processed folder does not exist") as err:
        train(cfg)
    assert "python -m src.prepare raw_dir=" in str(err.value)


def test_a_mistyped_data_root_is_an_error_not_a_fresh_simulation(tmp_path):
    """With the default (simulated) data, a data.root outside the simulated-data folder that does
    not exist is refused by name; nothing is recorded."""
    import hydra

    data_dir = tmp_path / "data"
    typo = tmp_path / "datasets" / "tumrs_procesed"
    cfg = _config(tmp_path, [f"paths.data_dir={data_dir}", f"data.root={typo}"])
    dm = hydra.utils.instantiate(cfg.data)
    with pytest.raises(ProcessedFormatError, match=rf"data.root={typo} does not exist") as err:
        dm.prepare_data()
    assert f"made only inside {data_dir}/sim_tumrs" in str(err.value)
    assert not data_dir.exists() and not typo.exists()


def test_an_evaluation_experiment_is_refused(tmp_path, monkeypatch, capsys):
    """experiment=generalization_whu trains nothing: src.train refuses it and names src.eval."""
    from src.utils.errors import USER_ERROR_EXIT, UserError

    cfg = _config(tmp_path, ["experiment=generalization_whu"])
    with pytest.raises(UserError, match=r"evaluation experiment.*python -m src\.eval"):
        train(cfg)
    run_dir = tmp_path / "cli"
    args = ["experiment=generalization_whu", f"hydra.run.dir={run_dir}"]
    assert run_app("train", args, monkeypatch) == USER_ERROR_EXIT
    # one `error:` line (earlier tests' logging handlers may write to this stream too)
    (err,) = [ln for ln in capsys.readouterr().err.splitlines() if ln.startswith("error: ")]
    assert err.startswith("error: experiment=generalization_whu is an evaluation experiment")
    assert "python -m src.eval experiment=generalization_whu pose_ckpt=" in err
    assert not (run_dir / "checkpoints").exists()


@pytest.mark.slow
def test_quick_start_end_to_end(tmp_path):
    """`python -m src.train` from a cold start: data made, two phases, test EPE <= 50% of input."""
    start = time.time()
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "src.train",
            f"paths.data_dir={tmp_path / 'data'}",
            f"paths.log_dir={tmp_path / 'logs'}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=1800,
    )
    assert out.returncode == 0, out.stderr[-4000:]
    elapsed = time.time() - start
    (metrics_file,) = (tmp_path / "logs").rglob("metrics.json")
    metrics = json.loads(metrics_file.read_text())
    assert metrics["test/epe"] <= 0.5 * metrics["test/epe_input"], metrics
    assert any(k.startswith("test/seq") for k in metrics)
    epe, epe_in = metrics["test/epe"], metrics["test/epe_input"]
    print(f"quick start: {elapsed:.0f} s, test EPE {epe:.3f} px, input EPE {epe_in:.3f} px")


def test_a_checkpoint_is_tested_on_whu_without_training(tiny_root, tmp_path, monkeypatch):
    """``train=false ckpt_path=<ckpt> data=whu``: the checkpoint's weights, tested on WHU-style
    sequences (converted on the fly) with the training entry point."""
    import torch

    from src.sim import record_dataset

    overrides = _tiny_overrides("quickstart", tiny_root)
    overrides += ["trainer.max_epochs=1", "++trainer.limit_train_batches=2", "test=false"]
    _, objects = train(_config(tmp_path / "fit", overrides))
    ckpt = objects["trainer"].checkpoint_callback.best_model_path
    assert ckpt and Path(ckpt).name == "best.ckpt" and Path(ckpt).is_file()
    # the best checkpoint holds the weights only; last.ckpt can resume (optimiser state)
    last = Path(ckpt).with_name("last.ckpt")
    best_data = safe_load_checkpoint(ckpt)
    last_data = safe_load_checkpoint(last)
    assert "optimizer_states" not in best_data and best_data["rs_phases"]["best_state"] is None
    assert "optimizer_states" in last_data and last_data["optimizer_states"][0]["state"]
    assert Path(ckpt).stat().st_size < 0.5 * last.stat().st_size
    # ... and the one checkpoint reader tells them apart with weights_only=True
    from src.models.checkpoints import read_checkpoint

    assert read_checkpoint(last).resumable and not read_checkpoint(ckpt).resumable
    assert read_checkpoint(last).kind == read_checkpoint(ckpt).kind == "pose"
    # training cannot resume from weights only: refused by name before anything is built
    from src.utils.errors import UserError

    with pytest.raises(UserError, match=r"holds weights only .* Resume from .*last\.ckpt"):
        train(_config(tmp_path / "resume", [*overrides, f"ckpt_path={ckpt}"]))
    record_dataset(
        tmp_path / "whu", seqs=(1,), frames=4, raw_resolution=(160, 128), fmt="whu", progress=False
    )
    whu = [o for o in overrides if not o.startswith(("data.", "trainer.", "++trainer", "test="))]
    whu += [
        "data=whu",
        f"data.raw_dir={tmp_path / 'whu'}",
        f"data.root={tmp_path / 'whu_processed'}",
        "data.size=[64,64]",
        "data.num_workers=0",
        "train=false",
        f"ckpt_path={ckpt}",
    ]
    _, objects = train(_config(tmp_path / "test", whu))
    state = safe_load_checkpoint(ckpt)["state_dict"]
    for name, value in objects["model"].state_dict().items():
        torch.testing.assert_close(value, state[name], rtol=0, atol=0, msg=name)
    written = json.loads((tmp_path / "test" / "run" / "metrics.json").read_text())
    # the simulated WHU recording has exact flow: the EPE metrics exist
    assert written["test/seq01/epe_input"] > 0 and written["test/seq01/epe"] > 0
    # the same from the command line (no training metric to return to a sweeper)
    cli = [o for o in whu if not o.startswith(("logger=", "extras."))]
    run_dir = tmp_path / "cli"
    # main(), Hydra's command line included, in this process (a fresh one imports torch first)
    assert run_app("train", [*cli, "logger=csv", f"hydra.run.dir={run_dir}"], monkeypatch) == 0
    again = json.loads((run_dir / "metrics.json").read_text())
    assert again["test/seq01/epe"] == pytest.approx(written["test/seq01/epe"], rel=1e-5)
