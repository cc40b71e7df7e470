"""``src.eval``: checkpoints of the training LightningModules -> tables, images, metrics.

The checkpoints are real Lightning checkpoints of one training step on a tiny synthetic set, in
run folders laid out as ``src.train`` leaves them (``.hydra/config.yaml`` beside
``checkpoints/``).
"""

from __future__ import annotations

import json
from pathlib import Path

import hydra
import lightning as L
import numpy as np
import pytest
import yaml
from omegaconf import OmegaConf, open_dict

from src.evaluation.runner import EvalError
from src.models.checkpoints import CheckpointError, safe_load_checkpoint
from src.utils.errors import InputNotFoundError
from tests.conftest import CONF_DIR, compose_config
from tests.models.tiny_data import write_tiny


def _without_default_experiment() -> list[str]:
    """``~experiment`` when train.yaml selects an experiment by default (these runs set their own
    model and data)."""
    defaults = yaml.safe_load((CONF_DIR / "train.yaml").read_text())["defaults"]
    chosen = next(
        (d["experiment"] for d in defaults if isinstance(d, dict) and "experiment" in d), None
    )
    return ["~experiment"] if chosen else []


def _train_run(root: Path, data_root: Path, model: str, extra: list[str]) -> Path:
    """One training step of ``model`` on ``data_root``; returns the checkpoint path."""
    run = root / model
    overrides = [
        *_without_default_experiment(),
        "data=tumrs",
        f"data.root={data_root}",
        "data.test_seqs=[2]",
        "data.num_workers=0",
        "data.batch_size=4",
        f"model={model}",
        *extra,
    ]
    cfg = compose_config("train", overrides, output_dir=run)
    (run / ".hydra").mkdir(parents=True, exist_ok=True)
    OmegaConf.save(cfg, run / ".hydra" / "config.yaml")
    L.seed_everything(0)
    module = hydra.utils.instantiate(cfg.model)
    dm = hydra.utils.instantiate(cfg.data)
    trainer = L.Trainer(
        default_root_dir=run,
        max_epochs=1,
        limit_train_batches=1,
        limit_val_batches=1,
        accelerator="cpu",
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        enable_checkpointing=False,
        num_sanity_val_steps=0,
    )
    trainer.fit(module, datamodule=dm)
    ckpt = run / "checkpoints" / "last.ckpt"
    trainer.save_checkpoint(ckpt)
    # the best checkpoint of a training run holds the weights only (conf/callbacks/default.yaml)
    trainer.save_checkpoint(run / "checkpoints" / "best.ckpt", weights_only=True)
    return ckpt


def trained_runs(base: Path, **tiny) -> dict[str, Path]:
    """A tiny processed set in ``base`` (``write_tiny(**tiny)``) and one-step RsPoseNet
    (ResNet-18, gyroscope) and RsDepthNet runs on it: their ``last.ckpt`` files."""
    data = write_tiny(base / "tiny", **tiny)
    pose = _train_run(
        base,
        data,
        "rsposenet",
        ["model.backbone=resnet18", "model.backbone_weights=null", "model.sensors=gyr"],
    )
    depth = _train_run(base, data, "rsdepthnet", [])
    return {"data": data, "pose": pose, "depth": depth, "base": base}


@pytest.fixture
def runs(tiny_trained_runs):
    return tiny_trained_runs


def _eval_cfg(runs, tmp_path, extra=()):
    from src.eval import evaluate  # noqa: F401  (the entry point imports cleanly)

    cfg = compose_config(
        "eval",
        [
            "data=tumrs",
            f"data.root={runs['data']}",
            "data.test_seqs=[2]",
            "data.num_workers=0",
            f"pose_ckpt={runs['pose']}",
            f"depth_ckpt={runs['depth']}",
            "odometry.enabled=false",
            "batch_size=4",
            *extra,
        ],
        output_dir=tmp_path / "eval",
    )
    return cfg


def test_eval_writes_table_metrics_images(runs, tmp_path):
    from src.eval import evaluate

    cfg = _eval_cfg(runs, tmp_path, [f"+compare.again={runs['pose']}"])
    metrics, _ = evaluate(cfg)
    out = Path(cfg.paths.output_dir)
    md = (out / "results.md").read_text()
    assert (
        "| Seq. | | Input | RsPoseNet (Gyr.) | again: RsPoseNet (Gyr.) | Gyro integration "
        "| Oracle poses |" in md
    )
    # the same checkpoint twice: the same numbers
    assert metrics["test/seq02/again/epe"] == pytest.approx(metrics["test/seq02/epe"])
    assert "| 02 | EPE |" in md and "| depth_net |" in md and "| correction |" in md
    saved = json.loads((out / "metrics.json").read_text())
    for key in (
        "test/seq02/epe",
        "test/seq02/ratio",
        "test/seq02/epe_input",
        "test/seq02/gyro/epe",
        "test/seq02/oracle/epe",
        "fps/model/pipeline",
        "fps/correction",
        "quality/seq02/psnr",
    ):
        assert saved[key] is not None and np.isfinite(saved[key]), key
    assert saved["test/seq02/epe"] == pytest.approx(metrics["test/seq02/epe"])
    csv = (out / "results.csv").read_text().splitlines()
    assert csv[0] == "seq,metric,input,model,again,gyro,oracle"
    pngs = sorted((out / "corrected" / "seq02" / "model").glob("*.png"))
    assert len(pngs) == 10
    # named as the processed frames they correct (images/<frame>.png)
    frames = {p.name for p in (runs["data"] / "seq02" / "cam1" / "images").glob("*.png")}
    assert {p.name for p in pngs} == frames


def test_eval_loads_weights_only_best_checkpoints(runs, tmp_path):
    """checkpoints/best.ckpt (weights and hyper-parameters, no optimiser state) evaluates as the
    full checkpoint of the same weights does."""

    from src.eval import evaluate

    best = {k: runs[k].with_name("best.ckpt") for k in ("pose", "depth")}
    for path in best.values():
        assert "optimizer_states" not in safe_load_checkpoint(path)
    extra = ["references=[]", "save_images=none"]
    full, _ = evaluate(_eval_cfg(runs, tmp_path / "full", extra))
    ckpts = [f"pose_ckpt={best['pose']}", f"depth_ckpt={best['depth']}"]
    light, _ = evaluate(_eval_cfg(runs, tmp_path / "best", [*extra, *ckpts]))
    assert light["test/seq02/epe"] == pytest.approx(full["test/seq02/epe"], rel=1e-6)
    assert light["test/seq02/epe_input"] == pytest.approx(full["test/seq02/epe_input"], rel=1e-6)


def test_eval_gt_depth_matches_training_metric(runs, tmp_path):
    """depth=gt isolates the pose network: its EPE equals the LightningModule's own test EPE."""
    from src.eval import evaluate

    cfg = _eval_cfg(runs, tmp_path, ["depth=gt", "references=[]"])
    metrics, objects = evaluate(cfg)
    module = objects["pose"]["model"].module
    train_cfg = OmegaConf.load(runs["pose"].parents[1] / ".hydra" / "config.yaml")
    with open_dict(train_cfg):
        train_cfg.data.sensors = "gyr"
    dm = hydra.utils.instantiate(train_cfg.data)
    trainer = L.Trainer(
        accelerator="cpu",
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        default_root_dir=tmp_path,
    )
    res = trainer.test(module, datamodule=dm, verbose=False)[0]
    assert metrics["test/seq02/epe"] == pytest.approx(res["test/seq02/epe"], rel=1e-4)
    assert metrics["test/seq02/epe_input"] == pytest.approx(res["test/seq02/epe_input"], rel=1e-5)
    assert metrics["test/seq02/ratio"] == pytest.approx(res["test/seq02/ratio"])


def test_bad_checkpoints_and_sequences(runs, tmp_path):
    from src.eval import evaluate

    with pytest.raises(
        CheckpointError,
        match=r"pose_ckpt=.* is a src\.models\.depth_module\.RsDepthLitModule checkpoint "
        r"\(a depth checkpoint: give it as depth_ckpt",
    ):
        evaluate(_eval_cfg(runs, tmp_path, [f"pose_ckpt={runs['depth']}"]))
    with pytest.raises(
        CheckpointError, match=r"trained with sensors='gyr'.*asks for sensors='full'"
    ):
        evaluate(_eval_cfg(runs, tmp_path, ["sensors=full"]))
    with pytest.raises(EvalError, match=r"test sequence\(s\) \[5\] not in"):
        evaluate(_eval_cfg(runs, tmp_path, ["seqs=[5]"]))
    with pytest.raises(
        InputNotFoundError, match=r"depth_ckpt=.*nope\.ckpt: checkpoint file does not exist"
    ):
        evaluate(_eval_cfg(runs, tmp_path, [f"depth_ckpt={tmp_path}/nope.ckpt"]))
    no_gyro = write_tiny(tmp_path / "no_gyro", seqs=(2,))
    imu_path = no_gyro / "seq02" / "cam1" / "imu_cam1_v1.npy"
    imu = np.load(imu_path)
    imu[..., :3] = 0.0  # a recording without gyroscope
    np.save(imu_path, imu)
    with pytest.raises(
        EvalError,
        match=r"imu_cam1_v1\.npy: model .* sensors='gyr' \(channels \['gx', 'gy', 'gz'\]\), "
        r"but they hold only zeros",
    ):
        evaluate(_eval_cfg(runs, tmp_path, [f"data.root={no_gyro}"]))
    wide = write_tiny(tmp_path / "wide", size=(96, 64), seqs=(2,))
    with pytest.raises(CheckpointError, match=r"trained on 64x64 images .* eval data has 96x64"):
        evaluate(_eval_cfg(runs, tmp_path, [f"data.root={wide}"]))


def test_generalization_whu_with_checkpoints(runs, tmp_path):
    """experiment=generalization_whu: the checkpoints' training size (64x64) is used."""
    from src.eval import evaluate

    cfg = compose_config(
        "eval",
        [
            "experiment=generalization_whu",
            f"pose_ckpt={runs['pose']}",
            f"depth_ckpt={runs['depth']}",
            "whu.frames=6",
            "whu.raw_resolution=[320,256]",
            f"whu.processed_dir={tmp_path / 'processed'}",
            f"whu.groups.rotation.root={tmp_path / 'rotation'}",
            f"whu.groups.translation.root={tmp_path / 'translation'}",
            "batch_size=4",
        ],
        output_dir=tmp_path / "run",
    )
    metrics, _ = evaluate(cfg)
    md = (tmp_path / "run" / "results.md").read_text()
    assert "images 64x64" in md
    assert "| Seq. | | Input | RsPoseNet (Gyr.) | Gyro integration | Oracle poses |" in md
    for group in ("rotation", "translation"):
        for key in ("epe", "epe_input", "oracle/epe", "quality/psnr", "quality/ssim"):
            assert np.isfinite(metrics[f"whu/{group}/{key}"]), (group, key)
    with pytest.raises(EvalError, match=r"trained on 64x64 images but whu\.resolution=\[96, 64\]"):
        evaluate(
            compose_config(
                "eval",
                [*cfg.hydra.overrides.task, "whu.resolution=[96,64]"],
                output_dir=tmp_path / "run2",
            )
        )
