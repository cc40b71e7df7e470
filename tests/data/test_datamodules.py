"""DataModules on processed folders: the paper's split, samples, bad folders fail in setup."""

from __future__ import annotations

import shutil

import numpy as np
import pytest
import torch

from src.data.datamodules import ProcessedDataModule, SimTumRsDataModule, split_frames
from src.data.processed import ProcessedFormatError, open_processed_sequence
from tests.models.tiny_data import TINY_FRAMES, write_tiny


@pytest.fixture(scope="module")
def tiny_root(tmp_path_factory):
    return write_tiny(tmp_path_factory.mktemp("tiny_dm"))


def test_paper_split():
    n = {1: 100, 2: 40, 3: 57, 7: 10}
    split = split_frames([1, 2, 3, 7], n, test_seqs=[2, 7], train_seqs=None, val_range=[0.45, 0.55])
    assert [s for s, _ in split["test"]] == [2, 7]
    np.testing.assert_array_equal(split["test"][0][1], np.arange(40))
    val = dict(split["val"])
    train = dict(split["train"])
    np.testing.assert_array_equal(val[1], np.arange(45, 55))
    np.testing.assert_array_equal(val[3], np.arange(25, 31))  # floor(25.65) .. floor(31.35)
    np.testing.assert_array_equal(train[1], np.r_[0:45, 55:100])
    for s in (1, 3):  # a partition of the sequence
        assert sorted([*val[s], *train[s]]) == list(range(n[s]))
    only = split_frames([1, 2, 3, 7], n, [2], [3], [0.0, 0.2])
    assert [s for s, _ in only["train"]] == [3] and len(dict(only["val"])[3]) == 11
    with pytest.raises(ValueError, match=r"test_seqs \[5\] are not in the processed folder"):
        split_frames([1, 2], {1: 3, 2: 3}, [5], None, [0.45, 0.55])
    with pytest.raises(ValueError, match=r"sequences \[2\] are in both"):
        split_frames([1, 2], {1: 3, 2: 3}, [2], [1, 2], [0.45, 0.55])
    with pytest.raises(ValueError, match="val_range"):
        split_frames([1, 2], {1: 3, 2: 3}, [2], None, [0.6, 0.5])


@pytest.mark.parametrize(
    ("sensors", "channels"),
    [("none", []), ("acc", [3, 4, 5]), ("gyr", [0, 1, 2]), ("full", list(range(6)))],
)
def test_samples_hold_what_the_files_hold(tiny_root, sensors, channels):
    dm = ProcessedDataModule(
        tiny_root, sensors=sensors, test_seqs=[2, 7], batch_size=3, num_workers=0
    )
    dm.prepare_data()
    dm.setup("fit")
    assert len(dm.splits["test"]) == 2 * TINY_FRAMES
    # sequence 1 only: floor(4.5)=4 .. floor(5.5)=5 -> one validation frame
    assert len(dm.splits["val"]) == 1 and len(dm.splits["train"]) == TINY_FRAMES - 1
    seq = open_processed_sequence(tiny_root / "seq07")
    ds = dm.splits["test"]
    sample = ds[TINY_FRAMES + 6]  # sequence 7, frame 6
    assert int(sample["seq_id"]) == 7 and int(sample["frame"]) == 6
    h, w = seq.height, seq.width
    assert sample["image"].shape == (1, h, w) and sample["image"].dtype == torch.float32
    np.testing.assert_allclose(sample["image"][0].numpy(), seq.image(6) / 255.0, rtol=0, atol=1e-7)
    assert sample["imu"].shape == (h, len(channels))
    np.testing.assert_allclose(sample["imu"].numpy(), seq.row_imu[6][:, channels], rtol=1e-6)
    np.testing.assert_allclose(sample["row_poses"].numpy(), seq.row_poses[6], rtol=1e-6)
    depth, flow = seq.depth(6), seq.flow(6)
    np.testing.assert_array_equal(sample["depth_mask"].numpy(), np.isfinite(depth))
    np.testing.assert_array_equal(sample["flow_mask"].numpy(), np.isfinite(flow).all(-1))
    np.testing.assert_array_equal(sample["depth"].numpy(), np.nan_to_num(depth, nan=0.0))
    np.testing.assert_array_equal(sample["flow"].numpy(), np.nan_to_num(flow, nan=0.0))
    assert not sample["depth_mask"].all()  # the fixture has holes
    np.testing.assert_allclose(sample["intrinsics"].numpy(), seq.intrinsics, rtol=1e-6)
    np.testing.assert_array_equal(sample["lut"].numpy(), seq.lut)
    # the gyroscope and the row spacing whatever the sensors (references, gyro prior)
    np.testing.assert_allclose(sample["gyro"].numpy(), seq.row_imu[6][:, :3], rtol=1e-6)
    # synthetic sets read rows over readout_s = 30 ms from the first to the last row
    assert float(sample["row_delay_s"]) == pytest.approx(0.030 / (h - 1), rel=1e-6)
    batch = next(iter(dm.train_dataloader()))
    assert batch["imu"].shape == (3, h, len(channels)) and batch["lut"].shape == (3, h, w)


def test_eval_loaders_under_ddp_leave_no_process_without_frames(tiny_root, monkeypatch, caplog):
    """Validation/test frames go once each to the processes; a split with fewer frames than
    processes falls back to Lightning's padding sampler (an empty process would crash)."""
    from lightning.pytorch.overrides.distributed import UnrepeatedDistributedSampler

    dm = ProcessedDataModule(tiny_root, test_seqs=[2, 7], batch_size=3, num_workers=0)
    dm.setup("fit")
    assert len(dm.splits["val"]) == 1 and len(dm.splits["test"]) == 2 * TINY_FRAMES
    monkeypatch.setattr(torch.distributed, "is_initialized", lambda: True)
    monkeypatch.setattr(torch.distributed, "get_world_size", lambda group=None: 2)
    monkeypatch.setattr(torch.distributed, "get_rank", lambda group=None: 1)
    test = dm.test_dataloader()
    assert isinstance(test.sampler, UnrepeatedDistributedSampler)
    assert list(test.sampler) == list(range(1, 2 * TINY_FRAMES, 2))  # rank 1's half
    with caplog.at_level("WARNING"):
        val = dm.val_dataloader()
    assert not isinstance(val.sampler, UnrepeatedDistributedSampler)
    assert "the val split has 1 frames for 2 processes" in caplog.text


def test_worker_loading_and_gs_images(tiny_root):
    dm = ProcessedDataModule(
        tiny_root, sensors="full", test_seqs=[2], batch_size=4, num_workers=2, with_gs=True
    )
    dm.prepare_data()
    dm.setup("test")
    batches = list(dm.test_dataloader())
    assert sum(len(b["frame"]) for b in batches) == TINY_FRAMES
    seq = open_processed_sequence(tiny_root / "seq02")
    np.testing.assert_allclose(
        batches[0]["image_gs"][1, 0].numpy(), seq.image_gs(1) / 255.0, atol=1e-7
    )
    assert "image_gs" not in dm.splits["train"][0]


def test_missing_sequence_fails_in_setup_with_the_command(tiny_root, tmp_path):
    root = tmp_path / "proc"
    shutil.copytree(tiny_root / "seq01", root / "seq01", ignore=shutil.ignore_patterns("packed"))
    dm = ProcessedDataModule(root, test_seqs=[2, 7], num_workers=2)
    with pytest.raises(ValueError, match=r"test_seqs \[2, 7\] are not in the processed folder"):
        dm.setup("fit")
    dm = ProcessedDataModule(root, test_seqs=[2], train_seqs=[1], num_workers=2)
    with pytest.raises(ProcessedFormatError, match=r"sequences \[2\] missing") as err:
        dm.setup("fit")
    assert "python -m src.prepare raw_dir=" in str(err.value)
    with pytest.raises(ProcessedFormatError, match="processed folder does not exist"):
        ProcessedDataModule(tmp_path / "absent").prepare_data()


def test_incomplete_sequence_fails_in_setup(tiny_root, tmp_path):
    root = tmp_path / "proc"
    for s in ("seq01", "seq02"):
        shutil.copytree(tiny_root / s, root / s, ignore=shutil.ignore_patterns("packed"))
    (root / "seq01/cam1/images/3.png").unlink()
    dm = ProcessedDataModule(root, test_seqs=[2], num_workers=2)
    with pytest.raises(
        ProcessedFormatError, match=r"seq01/cam1/images: 1 of 10 frames missing: 3\.png"
    ):
        dm.setup("fit")


def test_sim_module_reuses_a_complete_folder(tiny_root, monkeypatch):
    import src.sim

    def _no_recording(*args, **kwargs):
        raise AssertionError("the simulated data were complete: nothing should be recorded")

    monkeypatch.setattr(src.sim, "record_dataset", _no_recording)
    dm = SimTumRsDataModule(
        raw_dir=tiny_root / "raw",
        sim={"seqs": [1, 2, 7], "frames": 10},
        root=tiny_root,
        test_seqs=[2],
        num_workers=0,
    )
    dm.prepare_data()
    dm.setup("fit")
    assert len(dm.splits["test"]) == TINY_FRAMES
    assert dm.hparams.sim == {"seqs": (1, 2, 7), "frames": 10}


def test_whu_test_module_on_a_simulated_recording(tmp_path):
    import json

    from src.data.datamodules import WhuDataModule
    from src.data.whu.convert import convert_whu_sequence
    from src.sim import record_dataset

    record_dataset(
        tmp_path / "whu", seqs=(1,), frames=6, raw_resolution=(160, 128), fmt="whu", progress=False
    )
    root = tmp_path / "whu_processed"
    dm = WhuDataModule(
        tmp_path / "whu", root, size=(64, 64), sensors="gyr", batch_size=6, num_workers=0
    )
    dm.prepare_data()
    image0 = root / "seq01" / "cam1" / "images" / "0.png"
    stamp = image0.stat().st_mtime_ns
    dm.prepare_data()  # converted already: no frame rewritten
    assert image0.stat().st_mtime_ns == stamp
    dm.setup("test")
    (batch,) = list(dm.test_dataloader())
    assert batch["image"].shape == (6, 1, 64, 64) and batch["image_gs"].shape == (6, 1, 64, 64)
    assert batch["imu"].shape == (6, 64, 3) and batch["row_poses"].shape == (6, 64, 6)
    # the simulated recording has exact depth and flow (real WHU data has none)
    assert batch["flow_mask"].float().mean() > 0.5 and batch["depth_mask"].float().mean() > 0.5
    torch.testing.assert_close(batch["row_poses"][:, 0], torch.zeros(6, 6), atol=1e-6, rtol=0)
    # ground-truth rotation over the readout ~ gyro (camera frame) x readout time (~30 ms)
    readout = 1024 * 29.4737e-6
    rot_last = batch["row_poses"][:, -1, 3:]
    expected = batch["imu"].mean(1) * readout
    assert (rot_last - expected).norm(dim=-1).max() < 0.15 * expected.norm(dim=-1).max() + 1e-3
    # flows_rs2gs_cv is the constant-velocity variant (the odometry's gs1_cv): the depth projected
    # with T_v = (v / (H - 1)) xi_last, not a copy of the exact flow
    from src.geometry import constant_velocity_row_poses, rs_to_gs_flow

    cam = root / "seq01" / "cam1"
    lut = torch.from_numpy(np.load(cam / "v1_lut.npy"))
    k = torch.from_numpy(np.load(cam / "camera.npy")[:4])[None]
    poses = torch.from_numpy(np.load(cam / "pose_cam1_v1.npy").astype(np.float64))
    for i in range(6):
        flow = np.load(cam / "flows_rs2gs" / f"{i}.npy")
        cv = np.load(cam / "flows_rs2gs_cv" / f"{i}.npy")
        depth = torch.from_numpy(np.load(cam / "depth" / f"{i}.npy").astype(np.float64))[None]
        expected = rs_to_gs_flow(
            depth, constant_velocity_row_poses(poses[i : i + 1, -1], 64), k, lut
        )
        np.testing.assert_allclose(cv, expected[0].numpy(), atol=1e-4, equal_nan=True)
        both = np.isfinite(flow).all(-1)
        assert both.mean() > 0.5
        assert np.linalg.norm(cv[both] - flow[both], axis=-1).mean() > 1e-3
    # the processed row delay is recorded for the evaluation: 128 raw rows over 64 processed ones
    meta = json.loads((root / "seq01" / "cam1" / "prepare_meta.json").read_text())
    assert meta["row_delay_s"] == pytest.approx(meta["raw"]["row_delay_s"] * 127 / 63, rel=1e-9)
    # another conversion setting into the same folder is refused; nothing is rewritten
    with pytest.raises(ValueError, match=r"prepare_meta\.json.*balance"):
        convert_whu_sequence(tmp_path / "whu" / "seq01", root, 1, (64, 64), balance=0.5)
    assert image0.stat().st_mtime_ns == stamp
    with pytest.raises(ValueError, match="test-only"):
        dm.setup("fit")
    with pytest.raises(FileNotFoundError, match="WHU dataset root does not exist"):
        WhuDataModule(tmp_path / "nowhere", root).prepare_data()
    with pytest.raises(FileNotFoundError, match=r"sequences \[4\] missing"):
        WhuDataModule(tmp_path / "whu", root, seqs=[4]).prepare_data()


def test_train_frames_keeps_an_even_subset(tiny_root):
    from src.data.datamodules.processed import subsample_frames

    parts = [(1, np.arange(10)), (3, np.arange(100, 104))]
    out = subsample_frames(parts, 5)  # indices 0, 3, 6, 10, 13 of the 14 frames
    assert [(s, f.tolist()) for s, f in out] == [(1, [0, 3, 6]), (3, [100, 103])]
    everything = subsample_frames(parts, 99)
    assert [(s, f.tolist()) for s, f in everything] == [(s, f.tolist()) for s, f in parts]
    dm = ProcessedDataModule(tiny_root, sensors="gyr", test_seqs=[2], batch_size=2, train_frames=7)
    dm.setup("fit")
    assert len(dm.splits["train"]) == 7
    with pytest.raises(ValueError, match=r"data\.train_frames must be a positive int"):
        ProcessedDataModule(tiny_root, train_frames=0)


def test_epoch_frames_draws_the_same_number_of_frames_from_any_training_set(tiny_root):
    """data.epoch_frames: a smaller set repeats (every frame as often as the others, up to one),
    a larger one is subsampled afresh each epoch; either way one epoch = epoch_frames samples."""
    import torch

    common = dict(sensors="gyr", test_seqs=[2], batch_size=2)
    dm = ProcessedDataModule(tiny_root, **common, train_frames=3, epoch_frames=8)
    dm.setup("fit")
    sampler = dm.train_dataloader().sampler
    assert len(sampler) == 8 and len(dm.train_dataloader()) == 4  # batches of 2
    torch.manual_seed(0)
    drawn = np.bincount(list(iter(sampler)), minlength=3)
    assert drawn.sum() == 8 and drawn.min() >= 2 and drawn.max() <= 3  # 8 = 2 permutations + 2
    full = ProcessedDataModule(tiny_root, **common)
    full.setup("fit")
    n = len(full.splits["train"])
    big = ProcessedDataModule(tiny_root, **common, epoch_frames=n - 2)
    big.setup("fit")
    first, second = (list(iter(big.train_dataloader().sampler)) for _ in range(2))
    assert len(first) == n - 2 and len(set(first)) == n - 2  # no frame twice within an epoch
    assert first != second  # drawn afresh
    # validation and test are not touched
    assert len(big.val_dataloader().dataset) == len(full.splits["val"])
    with pytest.raises(ValueError, match=r"data\.epoch_frames must be a positive int"):
        ProcessedDataModule(tiny_root, epoch_frames=0)
