"""The error budget of gyro integration on real simulated recordings: each row is what it says
(a noise-free IMU makes the gyro rows equal, the oracle poses score zero with the true depth, the
true translation removes most of the error of a translating camera)."""

from __future__ import annotations

import pytest
import torch

from src.data.datamodules import ProcessedDataModule
from src.geometry.imu import gyro_row_rotations
from src.studies.error_budget import BUDGET_ROWS, BudgetError, score_budget, sim_signals
from tests.evaluation.sim_data import NOISE_FREE_IMU, simulated_sequence


class ImageDepth(torch.nn.Module):  # a positive depth map that depends on the image
    def forward(self, image):
        return 1.0 + 3.0 * image[:, 0]


def _budget(root, seq, depth_net=None):
    dm = ProcessedDataModule(root / "processed", test_seqs=[seq.seq_id], num_workers=0,
                             batch_size=4)  # fmt: skip
    dm.setup("test")
    signals = {seq.seq_id: sim_signals(seq, root / "raw" / f"dataset-seq{seq.seq_id}")}
    return score_budget(dm.test_dataloader(), signals, depth_net)


@pytest.fixture(scope="module")
def noise_free(tmp_path_factory):
    root = tmp_path_factory.mktemp("budget_clean")
    return root, simulated_sequence(root, frames=6, imu=NOISE_FREE_IMU)


@pytest.fixture(scope="module")
def noisy(tmp_path_factory):
    root = tmp_path_factory.mktemp("budget_noisy")
    return root, simulated_sequence(root, frames=6, preset="fast")


def test_noise_free_gyro_rows_agree_and_the_oracle_scores_zero(noise_free):
    root, seq = noise_free
    res = _budget(root, seq, ImageDepth())
    t = {k: res["true_depth"][k]["epe"] for k in ("input", *(k for k, _ in BUDGET_ROWS))}
    assert t["true_poses"] == pytest.approx(0.0, abs=1e-6)  # the flow was made from these poses
    # no noise, no bias: the recorded, debiased and noise-free gyros are one signal
    assert t["gyro_recorded"] == pytest.approx(t["gyro_noise_free"], rel=1e-6)
    assert t["gyro_debiased"] == pytest.approx(t["gyro_noise_free"], rel=1e-6)
    # the IMU's 200 Hz sampling against the true rate at the rows: a small difference
    assert abs(t["gyro_exact_rows"] - t["gyro_noise_free"]) < 0.1 * t["gyro_noise_free"]
    assert 0 < t["gyro_true_translation"] < t["gyro_recorded"] < 0.2 * t["input"]
    # RsDepthNet column: every pixel with a known flow; a rotation does not depend on the depth
    d = {k: res["rsdepthnet"][k]["epe"] for k in t}
    assert d["true_poses"] > 0.0
    assert d["input"] >= t["input"] * 0.5 and res["rsdepthnet"]["input"]["images"] == seq.n_frames


def test_noise_and_bias_cost_what_they_cost(noisy):
    root, seq = noisy
    sig = sim_signals(seq, root / "raw" / "dataset-seq1")
    # the recorded row gyro is the processed one; the noise-free one differs from it by the
    # noise and bias (BMI160: ~1.7e-3 rad/s per sample, bias ~5e-3 rad/s)
    diff = (sig.gyro_noise_free - seq.row_imu[..., :3]).std()
    assert 5e-4 < diff < 5e-2
    debias = (sig.gyro_debiased - seq.row_imu[..., :3]).mean(axis=(0, 1))
    assert 1e-4 < abs(debias).max() < 0.05  # the bias, constant over a short sequence
    # the noise-free gyro integrated is the simulator's exact rotation (up to the IMU's 200 Hz
    # sampling); the recorded gyro is further off (noise, bias)
    dt = seq.row_delay_s
    exact = torch.from_numpy(sig.sim_poses[..., 3:])

    def rot(g):
        return gyro_row_rotations(
            torch.from_numpy(g), torch.full((len(g),), dt, dtype=torch.float64)
        )

    off_clean = (rot(sig.gyro_noise_free) - exact).abs().max()
    off_rows = (rot(sig.gyro_exact_rows) - exact).abs().max()
    off_rec = (rot(seq.row_imu[..., :3].copy()) - exact).abs().max()
    assert off_rows < 1e-5 < off_clean < 3e-4 < off_rec
    res = _budget(root, seq)
    assert "rsdepthnet" not in res
    t = res["true_depth"]
    # noise and bias cost little against the translation the integration ignores
    assert abs(t["gyro_noise_free"]["epe"] - t["gyro_recorded"]["epe"]) < 0.05 * t["input"]["epe"]


def test_a_recording_with_imu_calibration_errors_is_refused(tmp_path):
    seq = simulated_sequence(tmp_path, frames=4, imu={"time_offset_s": 0.003})
    with pytest.raises(BudgetError, match=r"IMU calibration errors \['time_offset_s'\]"):
        sim_signals(seq, tmp_path / "raw" / "dataset-seq1")
    with pytest.raises(BudgetError, match="no simulator truth"):
        sim_signals(seq, tmp_path / "processed")
