"""Self-contained checkpoints: a ``.ckpt`` rebuilds its model with no ``.hydra`` folder.

The checkpoints are real Lightning checkpoints (``Trainer.save_checkpoint`` after one training
step on a tiny synthetic processed set); older checkpoints (no model spec) keep loading through
their run's ``.hydra/config.yaml``.
"""

from __future__ import annotations

import logging
import shutil

import numpy as np
import pytest
import torch

from src.data.processed import open_processed_sequence
from src.models.checkpoints import (
    CheckpointError,
    load_checkpoint_model,
    safe_load_checkpoint,
    save_checkpoint,
)
from src.models.spec import SPEC_KEY
from src.utils.errors import InputNotFoundError


@pytest.fixture
def trained(tiny_trained_runs):
    return tiny_trained_runs  # tests/conftest.py: the runs test_eval.py evaluates


def _outputs(module: torch.nn.Module, kind: str) -> torch.Tensor:
    torch.manual_seed(1)
    image = torch.rand(2, 1, 64, 64)
    with torch.inference_mode():
        if kind == "pose":
            return module(image, torch.randn(2, 64, 3))
        return module(image)


def test_spec_in_lightning_checkpoint(trained):
    data = safe_load_checkpoint(trained["pose"])
    spec = data["hyper_parameters"][SPEC_KEY]
    seq = open_processed_sequence(trained["data"] / "seq01", require=())
    assert spec["module"] == "src.models.pose_module.RsPoseLitModule"
    assert spec["net"]["_target_"] == "src.models.components.rsposenet.RsPoseNet"
    assert spec["net"]["backbone"] == "resnet18" and spec["net"]["sensors"] == "gyr"
    assert spec["net"]["filters"] == [512, 256, 128, 64, 32]
    assert spec["input"]["width"] == 64 and spec["input"]["height"] == 64
    np.testing.assert_allclose(spec["input"]["intrinsics"], seq.intrinsics, rtol=1e-12)
    depth = safe_load_checkpoint(trained["depth"])
    assert depth["hyper_parameters"][SPEC_KEY]["net"] == {
        "_target_": "src.models.components.rsdepthnet.RsDepthNet",
        "in_channels": 1,
    }


def test_checkpoint_loads_without_hydra_folder(trained, tmp_path, caplog, monkeypatch):
    from src.models.components import backbone

    monkeypatch.setattr(backbone, "_SAID", set())  # the once-per-process messages all unsaid
    reference = {
        kind: load_checkpoint_model(trained[kind], kind, f"{kind}_ckpt")
        for kind in ("pose", "depth")
    }
    for kind in ("pose", "depth"):
        alone = tmp_path / kind / "model.ckpt"  # no .hydra anywhere above
        alone.parent.mkdir(parents=True)
        shutil.copy(trained[kind], alone)
        with caplog.at_level(logging.INFO):
            loaded = load_checkpoint_model(alone, kind, f"{kind}_ckpt")
        assert loaded.source == "spec"
        assert loaded.source == "spec" and loaded.run_dir is None
        assert loaded.train_size == (64, 64)
        assert loaded.camera["width"] == 64
        torch.testing.assert_close(
            _outputs(loaded.module, kind), _outputs(reference[kind].module, kind), rtol=0, atol=0
        )
    assert loaded.label == "RsDepthNet"
    # the network is built without initial weights, and nothing says "random initialisation"
    assert not any("random initialisation" in r.getMessage() for r in caplog.records)
    pose = load_checkpoint_model(tmp_path / "pose" / "model.ckpt", "pose", "pose_ckpt")
    assert pose.sensors == "gyr" and pose.label == "Gyr."
    with pytest.raises(CheckpointError, match=r"pose_ckpt=.*model\.ckpt is a .*RsPoseLitModule"):
        load_checkpoint_model(tmp_path / "pose" / "model.ckpt", "depth", "pose_ckpt")
    with pytest.raises(
        CheckpointError, match=r"trained with sensors='gyr'.*asks for sensors='full'"
    ):
        load_checkpoint_model(tmp_path / "pose" / "model.ckpt", "pose", "pose_ckpt", "full")


def test_old_checkpoint_without_spec_loads_from_run_config(trained, tmp_path):
    """A checkpoint of the layout before the spec: rebuilt from .hydra, camera from its data."""
    data = safe_load_checkpoint(trained["pose"])
    del data["hyper_parameters"][SPEC_KEY]
    run = tmp_path / "old_run"
    shutil.copytree(trained["pose"].parents[1] / ".hydra", run / ".hydra")
    old = run / "checkpoints" / "last.ckpt"
    old.parent.mkdir(parents=True)
    torch.save(data, old)
    loaded = load_checkpoint_model(old, "pose", "pose_ckpt")
    assert loaded.source == ".hydra" and loaded.run_dir == run
    assert loaded.camera is not None and loaded.camera["height"] == 64
    new = load_checkpoint_model(trained["pose"], "pose", "pose_ckpt")
    torch.testing.assert_close(_outputs(loaded.module, "pose"), _outputs(new.module, "pose"))
    shutil.rmtree(run / ".hydra")
    with pytest.raises(CheckpointError, match=r"no model spec .* no \.hydra/config\.yaml"):
        load_checkpoint_model(old, "pose", "pose_ckpt")


def test_save_checkpoint_without_trainer(tmp_path):
    from src.models.components.rsdepthnet import RsDepthNet
    from src.models.depth_module import RsDepthLitModule

    module = RsDepthLitModule(RsDepthNet(), lr=5e-4)
    camera = {
        "width": 64,
        "height": 64,
        "intrinsics": [50.0, 50.0, 31.5, 31.5],
        "row_delay_s": 1e-4,
    }
    path = save_checkpoint(tmp_path / "d.ckpt", module, camera)
    loaded = load_checkpoint_model(path, "depth", "depth_ckpt")
    assert loaded.camera == camera and loaded.module.hparams.lr == 5e-4
    torch.testing.assert_close(_outputs(loaded.module, "depth"), _outputs(module.eval(), "depth"))
    # Lightning's own loader takes it too (the network passed in)
    again = RsDepthLitModule.load_from_checkpoint(path, net=RsDepthNet(), map_location="cpu")
    torch.testing.assert_close(_outputs(again.eval(), "depth"), _outputs(module, "depth"))
    with pytest.raises(InputNotFoundError, match=r"depth_ckpt=.*nope\.ckpt: checkpoint file does"):
        load_checkpoint_model(tmp_path / "nope.ckpt", "depth", "depth_ckpt")


def test_eval_runs_checkpoints_without_hydra_folder(trained, tmp_path):
    from src.eval import evaluate
    from tests.conftest import compose_config

    alone = {}
    for kind in ("pose", "depth"):
        alone[kind] = tmp_path / "moved" / f"{kind}.ckpt"
        alone[kind].parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(trained[kind], alone[kind])
    cfg = compose_config(
        "eval",
        [
            "data=tumrs",
            f"data.root={trained['data']}",
            "data.test_seqs=[2]",
            "data.num_workers=0",
            f"pose_ckpt={alone['pose']}",
            f"depth_ckpt={alone['depth']}",
            "references=[gyro]",
            "odometry.enabled=false",
            "batch_size=4",
        ],
        output_dir=tmp_path / "eval",
    )
    metrics, _ = evaluate(cfg)
    assert np.isfinite(metrics["test/seq02/epe"]) and np.isfinite(metrics["test/seq02/gyro/epe"])
    assert "RsPoseNet (Gyr.)" in (tmp_path / "eval" / "results.md").read_text()
