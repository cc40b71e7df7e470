"""The IMU window of a processed frame is the processed row IMU's signal, cut wider from the raw
recording; wrong raw folders and options are refused with what is wrong."""

from __future__ import annotations

import numpy as np
import pytest

from src.data.datamodules import SimTumRsDataModule
from src.data.imu_window import (
    ImuWindowError,
    check_window_options,
    imu_windows,
    sequence_imu_windows,
    window_offsets,
)
from tests.evaluation.sim_data import simulated_sequence


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    root = tmp_path_factory.mktemp("imu_window")
    seq = simulated_sequence(root, frames=8, seq=1)
    other = simulated_sequence(root / "other", frames=8, seq=1, seed=5)
    return root, seq, other


def test_window_at_the_row_times_is_the_processed_row_imu(recorded):
    root, seq, _ = recorded
    rows = np.arange(seq.height) * seq.row_delay_s
    win = sequence_imu_windows(seq, root / "raw" / "dataset-seq1", rows)
    assert win.shape == (seq.n_frames, seq.height, 7) and win.dtype == np.float32
    np.testing.assert_allclose(win[..., :6], seq.row_imu, rtol=1e-5, atol=1e-5)
    assert (win[..., 6] == 1.0).all()


def test_samples_beyond_the_recorded_imu_are_marked_invalid(recorded):
    root, seq, _ = recorded
    offsets = window_offsets(2.0, 0.25, 200.0)  # the simulator records 0.5 s of IMU margin
    win = sequence_imu_windows(seq, root / "raw" / "dataset-seq1", offsets)
    valid = win[..., 6]
    assert valid[:, offsets >= -0.45].all()  # inside the margin: all valid
    assert not valid[0, offsets < -0.55].any()  # before the first IMU sample: invalid
    first_valid = win[0, np.argmax(valid[0] > 0)]
    np.testing.assert_array_equal(win[0, 0, :6], first_valid[:6])  # the nearest value held


def test_window_offsets_include_zero_and_reject_bad_numbers():
    off = window_offsets(0.5, 0.25, 200.0)
    assert len(off) == 151 and off[0] == -0.5 and off[-1] == 0.25 and 0.0 in off
    assert len(window_offsets(0.5, 0.0, 200.0)) == 101
    with pytest.raises(ImuWindowError, match=r"imu_window\.past_s must be seconds >= 0"):
        window_offsets(-0.1, 0.5, 200.0)
    with pytest.raises(ImuWindowError, match=r"imu_window\.rate_hz must be > 0"):
        window_offsets(0.5, 0.5, 0.0)
    with pytest.raises(ImuWindowError, match=r"unknown key\(s\) \['past'\]"):
        check_window_options({"past": 0.5})


def test_a_raw_folder_of_another_recording_is_refused(recorded):
    root, seq, _ = recorded
    # same frame times, another scene and path (seed): the IMU at the first rows tells them apart
    with pytest.raises(
        ImuWindowError,
        match=r"other/raw/dataset-seq1: its IMU at the frames' first rows differs from .*'s row",
    ):
        sequence_imu_windows(seq, root / "other" / "raw" / "dataset-seq1", np.zeros(1))
    with pytest.raises(ImuWindowError, match=r"no raw recording of sequence\(s\) \[1\]"):
        imu_windows({1: seq}, root / "processed", {"past_s": 0.1})


def test_the_data_module_serves_the_window(recorded):
    root, seq, _ = recorded
    dm = SimTumRsDataModule(
        raw_dir=root / "raw", root=root / "processed", test_seqs=[1], num_workers=0,
        batch_size=2, sim={"seqs": [1]}, imu_window={"past_s": 0.1, "future_s": 0.05},
    )  # fmt: skip
    dm.setup("test")
    batch = next(iter(dm.test_dataloader()))
    assert tuple(batch["imu_window"].shape) == (2, 31, 7)
    np.testing.assert_allclose(batch["imu_window"][:, 20, :6].numpy(), seq.row_imu[:2, 0],
                               rtol=1e-5, atol=1e-5)  # fmt: skip
    with pytest.raises(ImuWindowError, match="unknown key"):
        SimTumRsDataModule(raw_dir=root / "raw", root=root / "processed", imu_window={"x": 1})


def test_the_lever_arm_moves_the_specific_force_to_the_camera_centre():
    """A body yawing as theta(t) = A sin(2 pi f t) about its z axis, the IMU at rest at the origin
    (no gravity), the camera 0.1 m along x: the camera centre's acceleration in the body frame is
    0.1 (-theta'^2, theta'', 0), differentiated here by hand; the window with the lever arm holds
    it (the angular acceleration from the window gyroscope's derivative), without it zero."""
    from src.data.imu_window import camera_lever_arm, window_offsets, window_samples

    a, f = 0.8, 1.3
    imu_s = np.arange(-1.0, 1.0, 1 / 400)
    w = 2 * np.pi * f
    gyro = np.zeros((len(imu_s), 3))
    gyro[:, 2] = a * w * np.cos(w * imu_s)
    acc = np.zeros_like(gyro)
    T = np.eye(4)
    T[:3, 3] = [-0.1, 0.0, 0.0]  # the IMU's origin at -0.1 m x in the camera: the camera at +0.1
    r = camera_lever_arm(T)
    np.testing.assert_allclose(r, [0.1, 0.0, 0.0])
    offsets = window_offsets(0.3, 0.3, 200.0)
    start = np.array([0.05, 0.21])
    win = window_samples(imu_s, gyro, acc, np.eye(3), start, offsets, r)
    t = start[:, None] + offsets[None]
    d1, d2 = a * w * np.cos(w * t), -a * w * w * np.sin(w * t)
    want = np.stack([-0.1 * d1**2, 0.1 * d2, np.zeros_like(t)], axis=-1)
    inner = slice(1, -1)  # the ends' one-sided derivative is first order
    np.testing.assert_allclose(win[:, inner, 3:6], want[:, inner], atol=0.02 * np.abs(want).max())
    assert np.abs(win[:, inner, 3:6] - want[:, inner]).mean() < 2e-3 * np.abs(want).max()
    plain = window_samples(imu_s, gyro, acc, np.eye(3), start, offsets)
    assert np.abs(plain[..., 3:6]).max() == 0.0
    np.testing.assert_allclose(win[..., :3], plain[..., :3])  # the gyroscope is the body's
