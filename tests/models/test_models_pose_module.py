"""Phased training of the pose module: the switch restores the best phase-1 weights at the phase-2
learning rate with a fresh optimiser; resuming in phase 2 continues phase 2."""

from __future__ import annotations

from pathlib import Path

import lightning as L
import pytest
import torch
from lightning.pytorch.callbacks import Callback, ModelCheckpoint

from src.data.datamodules import ProcessedDataModule
from src.models.checkpoints import safe_load_checkpoint
from src.models.components import RsPoseNet
from src.models.pose_module import RsPoseLitModule
from tests.models.tiny_data import write_tiny

PHASES = [{"loss": "pose", "epochs": 2, "lr": 1e-3}, {"loss": "epe", "epochs": 2, "lr": 1e-4}]


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    return write_tiny(tmp_path_factory.mktemp("tiny_pose"))


def _dm(root) -> ProcessedDataModule:
    # val_range 0..0.5: 5 validation frames per training sequence, enough for val/epe to vary
    return ProcessedDataModule(
        root, sensors="gyr", test_seqs=[2], val_range=[0.0, 0.5], batch_size=4, num_workers=0
    )


def _module(phases=PHASES) -> RsPoseLitModule:
    torch.manual_seed(0)
    net = RsPoseNet("resnet18", None, sensors="gyr", filters=(64, 32, 32, 16, 16))
    return RsPoseLitModule(net, phases=phases, sensors="gyr", log_images=0)


def _trainer(tmp_path, max_epochs, callbacks=()) -> L.Trainer:
    return L.Trainer(
        default_root_dir=tmp_path,
        max_epochs=max_epochs,
        accelerator="cpu",
        devices=1,
        logger=False,
        enable_progress_bar=False,
        enable_model_summary=False,
        callbacks=[
            ModelCheckpoint(dirpath=tmp_path / "ckpt", save_top_k=-1, filename="{epoch}"),
            *callbacks,
        ],
    )


def _state(module: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


class Recorder(Callback):
    """Weights and val/epe after each validation; weights, lr and optimiser state at each epoch's
    first batch."""

    def __init__(self) -> None:
        self.val = {}
        self.first_batch = {}

    def on_validation_end(self, trainer, pl_module):
        if not trainer.sanity_checking:
            self.val[trainer.current_epoch] = (
                float(trainer.callback_metrics["val/epe"]),
                _state(pl_module),
            )

    def on_train_batch_start(self, trainer, pl_module, batch, batch_idx):
        if batch_idx == 0:
            opt = trainer.optimizers[0]
            self.first_batch[trainer.current_epoch] = {
                "state": _state(pl_module),
                "lr": opt.param_groups[0]["lr"],
                "opt_state": len(opt.state),
                "phase": pl_module.active_phase,
            }


@pytest.fixture(scope="module")
def base_run(tiny_root, tmp_path_factory):
    """Two pose epochs then two EPE epochs, a checkpoint after every epoch."""
    out = tmp_path_factory.mktemp("base_run")
    rec = Recorder()
    _trainer(out, 4, [rec]).fit(_module(), datamodule=_dm(tiny_root))
    return out, rec


def test_phase_switch_restores_best_phase1_weights(base_run):
    _, rec = base_run
    assert [rec.first_batch[e]["phase"] for e in range(4)] == [0, 0, 1, 1]
    assert [rec.first_batch[e]["lr"] for e in range(4)] == [1e-3, 1e-3, 1e-4, 1e-4]
    # phase 2 starts with a fresh optimiser (no Adam moments yet) ...
    assert rec.first_batch[2]["opt_state"] == 0
    assert rec.first_batch[1]["opt_state"] > 0 and rec.first_batch[3]["opt_state"] > 0
    # ... from the weights of the phase-1 epoch with the lowest val/epe
    best = min(range(2), key=lambda e: rec.val[e][0])
    start = rec.first_batch[2]["state"]
    for k, v in rec.val[best][1].items():
        torch.testing.assert_close(start[k], v, rtol=0, atol=0, msg=k)
    if best != 1:  # and not simply the last phase-1 weights
        last = rec.val[1][1]
        assert any(not torch.equal(start[k], last[k]) for k in last if last[k].is_floating_point())


def test_resume_in_phase2_continues_phase2(tiny_root, base_run, tmp_path):
    out, _ = base_run
    ckpt = out / "ckpt" / "epoch=2.ckpt"  # after the first phase-2 epoch
    saved = safe_load_checkpoint(ckpt)
    assert saved["rs_phases"]["active_phase"] == 1
    assert saved["optimizer_states"][0]["param_groups"][0]["lr"] == 1e-4

    rec = Recorder()
    _trainer(tmp_path, 4, [rec]).fit(_module(), datamodule=_dm(tiny_root), ckpt_path=ckpt)
    assert list(rec.first_batch) == [3]
    first = rec.first_batch[3]
    assert first["phase"] == 1 and first["lr"] == 1e-4
    # the optimiser state came back (no rebuild), and so did the checkpoint's weights
    assert first["opt_state"] > 0
    for k, v in saved["state_dict"].items():
        torch.testing.assert_close(first["state"][k], v, rtol=0, atol=0, msg=k)


def test_resume_at_the_boundary_switches(tiny_root, base_run, tmp_path):
    out, rec1 = base_run
    ckpt = out / "ckpt" / "epoch=1.ckpt"  # last phase-1 epoch
    assert safe_load_checkpoint(ckpt)["rs_phases"]["active_phase"] == 0

    rec = Recorder()
    _trainer(tmp_path, 3, [rec]).fit(_module(), datamodule=_dm(tiny_root), ckpt_path=ckpt)
    first = rec.first_batch[2]
    assert first["phase"] == 1 and first["lr"] == 1e-4 and first["opt_state"] == 0
    best = min(range(2), key=lambda e: rec1.val[e][0])
    for k, v in rec1.val[best][1].items():
        torch.testing.assert_close(first["state"][k], v, rtol=0, atol=0, msg=k)


def test_checkpoints_hold_the_best_weights_once(base_run):
    """A resumable checkpoint stores the running phase's best weights only when they differ from
    its own weights; otherwise it says "state_dict" (no second copy)."""
    out, rec = base_run
    for epoch in range(4):
        saved = safe_load_checkpoint(out / "ckpt" / f"epoch={epoch}.ckpt")
        best = saved["rs_phases"]["best_state"]
        start = 0 if epoch < 2 else 2  # the phase-2 switch starts a new best
        best_epoch = min(range(start, epoch + 1), key=lambda e: rec.val[e][0])
        if best_epoch == epoch:
            assert best == "state_dict", epoch
        else:
            for k, v in rec.val[best_epoch][1].items():
                torch.testing.assert_close(best[k], v, rtol=0, atol=0, msg=k)


def test_best_state_round_trip_and_weights_only():
    module = _module()
    weights = _state(module)
    other = {k: v + 1 if v.is_floating_point() else v for k, v in weights.items()}
    for best, stored in ((other, dict), (weights, str), (None, type(None))):
        module._best_state = best
        ckpt = {"state_dict": module.state_dict(), "optimizer_states": [{}]}
        module.on_save_checkpoint(ckpt)
        assert isinstance(ckpt["rs_phases"]["best_state"], stored)
        fresh = _module()
        fresh.on_load_checkpoint(ckpt)
        if best is None:
            assert fresh._best_state is None
        else:
            for k, v in best.items():
                torch.testing.assert_close(fresh._best_state[k], v, rtol=0, atol=0, msg=k)
    # a weights-only checkpoint (no optimiser state) cannot resume: no best weights in it
    module._best_state = other
    ckpt = {"state_dict": module.state_dict()}
    module.on_save_checkpoint(ckpt)
    assert ckpt["rs_phases"]["best_state"] is None


def test_phase_validation():
    with pytest.raises(ValueError, match="phase loss must be one of"):
        _module([{"loss": "l2", "epochs": 1, "lr": 1e-3}])
    with pytest.raises(ValueError, match="epochs must be >= 1"):
        _module([{"loss": "pose", "epochs": 0, "lr": 1e-3}])
    with pytest.raises(ValueError, match=r"model\.sensors=.full. but the network"):
        RsPoseLitModule(RsPoseNet("resnet18", None, sensors="gyr"), PHASES, sensors="full")
    m = _module()
    assert [m.phase_of_epoch(e) for e in range(6)] == [0, 0, 1, 1, 1, 1]


def test_examples_and_table_go_to_wandb_and_csv_gets_scalars(tiny_root, tmp_path):
    import wandb
    from lightning.pytorch.loggers import CSVLogger, WandbLogger

    wb = WandbLogger(save_dir=str(tmp_path), offline=True, project="test")
    csv = CSVLogger(str(tmp_path), name="csv")
    module = _module()
    module.hparams.log_images = 2
    dm = ProcessedDataModule(
        tiny_root, sensors="gyr", test_seqs=[2], batch_size=4, num_workers=0, with_gs=True
    )
    trainer = L.Trainer(
        default_root_dir=tmp_path, accelerator="cpu", logger=[csv, wb], enable_progress_bar=False
    )
    try:
        trainer.test(module, datamodule=dm)
        run_dir = Path(wb.experiment.dir)
    finally:
        wandb.finish()
    media = {p.name.split("_")[0] for p in (run_dir / "media" / "images" / "test").glob("*.png")}
    assert media == {"rs", "corrected", "gs1"}
    assert list((run_dir / "media" / "table" / "test").glob("per_sequence*.table.json"))
    rows = (tmp_path / "test_per_sequence.md").read_text().splitlines()
    assert rows[2].startswith("| 02 | 10 |") and rows[3].startswith("| all | 10 |")
    assert rows[-1].endswith("Ratio: share of frames whose EPE is below their input EPE.")
    header = (Path(csv.log_dir) / "metrics.csv").read_text().splitlines()[0]
    assert "test/seq02/epe" in header and "test/epe_input" in header


def test_test_metrics_hold_the_gyro_and_oracle_references_of_the_eval(tiny_root, tmp_path):
    """The gyro-integration row of every pose test and the oracle row of every depth test equal
    src.eval's references on the same frames (another code path: NaN masks, epe_per_image)."""
    from types import SimpleNamespace

    from src.data.processed import open_processed_sequence
    from src.evaluation.pipeline import evaluate_sequence
    from src.models.depth_module import RsDepthLitModule

    class ImageDepth(torch.nn.Module):  # a positive depth map that depends on the image
        def forward(self, image):
            return 1.0 + 3.0 * image[:, 0]

    trainer = L.Trainer(
        default_root_dir=tmp_path, accelerator="cpu", devices=1, logger=False,
        enable_progress_bar=False, enable_model_summary=False,
    )  # fmt: skip
    pose = trainer.test(_module(), datamodule=_dm(tiny_root), verbose=False)[0]
    val = trainer.validate(_module(), datamodule=_dm(tiny_root), verbose=False)[0]
    assert 0 < val["val/gyro_integration/epe"] < 0.5 * val["val/epe_input"]
    depth_module = RsDepthLitModule(ImageDepth()).eval()
    depth = trainer.test(depth_module, datamodule=_dm(tiny_root), verbose=False)[0]
    seq = open_processed_sequence(tiny_root / "seq02")
    run = evaluate_sequence(
        seq, tmp_path / "eval", references=("gyro",), depth="gt", save_images="none",
        progress=False,
    )  # fmt: skip
    gyro_epe = float(run.scores.epe["gyro"].mean())
    assert pose["test/seq02/gyro_integration/epe"] == pytest.approx(gyro_epe, rel=1e-5)
    assert pose["test/gyro_integration/epe"] < 0.5 * pose["test/seq02/epe_input"]
    loaded = SimpleNamespace(module=depth_module)
    run = evaluate_sequence(
        seq, tmp_path / "eval2", depth_model=loaded, references=("oracle",), save_images="none",
        progress=False,
    )  # fmt: skip
    oracle_epe = float(run.scores.epe["oracle"].mean())
    assert depth["test/seq02/oracle/epe"] == pytest.approx(oracle_epe, rel=1e-4)
    assert depth["test/seq02/oracle/epe_input"] == pytest.approx(
        pose["test/seq02/epe_input"], rel=1e-4
    )


def test_validation_gyro_reference_is_scored_once_per_fit(tiny_root, tmp_path, monkeypatch):
    """The gyro-integration reference of the validation set depends on the data only: it is
    computed on the first full validation (after the sanity check) and logged unchanged after."""
    import src.models.pose_module as pm

    calls = []
    real = pm.gyro_flow

    def counted(*args, **kwargs):
        calls.append(1)
        return real(*args, **kwargs)

    monkeypatch.setattr(pm, "gyro_flow", counted)

    class Logged(Callback):
        def __init__(self):
            self.values = []

        def on_validation_end(self, trainer, pl_module):
            if not trainer.sanity_checking:
                self.values.append(float(trainer.callback_metrics["val/gyro_integration/epe"]))

    logged = Logged()
    dm = _dm(tiny_root)
    phases = [{"loss": "pose", "epochs": 3, "lr": 1e-3}]
    _trainer(tmp_path, 3, [logged]).fit(_module(phases), datamodule=dm)
    val_batches = len(dm.val_dataloader())
    sanity = min(2, val_batches)  # Lightning's num_sanity_val_steps
    assert len(calls) == sanity + val_batches  # not sanity + 3 x val_batches
    assert len(logged.values) == 3 and len(set(logged.values)) == 1 and logged.values[0] > 0
