"""IMU physics against the recorded poses, with SciPy as the independent rotation library."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from src.data.tumrs import read_sequence
from src.sim import SimTruth
from src.sim.trajectory import GRAVITY


def _mocap_rotations(seq) -> Rotation:
    q = seq.mocap_q_wxyz
    return Rotation.from_quat(np.concatenate([q[:, 1:], q[:, :1]], axis=1))  # scipy: xyzw


def _interp(x, xs, ys):
    return np.stack([np.interp(x, xs, ys[:, i]) for i in range(ys.shape[1])], axis=-1)


def test_gyro_matches_differentiated_mocap_poses(noise_free_recording: Path):
    seq = read_sequence(noise_free_recording)
    rot = _mocap_rotations(seq)
    t = seq.mocap_ns.astype(np.float64) * 1e-9
    # central difference of the body rotation: log(R_{k-1}^T R_{k+1}) / (t_{k+1} - t_{k-1})
    rel = (rot[:-2].inv() * rot[2:]).as_rotvec()
    omega = rel / (t[2:] - t[:-2])[:, None]
    gyro = _interp(t[1:-1], seq.imu_ns * 1e-9, seq.gyro)
    assert np.abs(gyro).max() > 1.0  # a real motion
    np.testing.assert_allclose(gyro, omega, atol=1.5e-2)


def test_accelerometer_matches_specific_force_of_mocap_poses(noise_free_recording: Path):
    seq = read_sequence(noise_free_recording)
    rot = _mocap_rotations(seq)
    t = seq.mocap_ns.astype(np.float64) * 1e-9
    p = seq.mocap_t
    dt = np.diff(t)
    # non-uniform second difference of the positions
    a = 2 * ((p[2:] - p[1:-1]) / dt[1:, None] - (p[1:-1] - p[:-2]) / dt[:-1, None])
    a /= (dt[1:] + dt[:-1])[:, None]
    expected = rot[1:-1].inv().apply(a - np.array(GRAVITY))
    acc = _interp(t[1:-1], seq.imu_ns * 1e-9, seq.acc)
    np.testing.assert_allclose(acc, expected, atol=2e-2)
    np.testing.assert_allclose(np.linalg.norm(acc, axis=1).mean(), 9.81, atol=1.0)


def test_truth_derivatives_match_finite_differences(noise_free_recording: Path):
    truth = SimTruth.load(noise_free_recording)
    t = truth.frame_ns[::4]  # int ns: exact time offsets (float seconds ~1.5e9 are not)
    h_ns = 100_000
    h = h_ns * 1e-9
    Rm, Rp = truth.T_world_imu(t - h_ns)[:, :3, :3], truth.T_world_imu(t + h_ns)[:, :3, :3]
    rel = (Rotation.from_matrix(Rm).inv() * Rotation.from_matrix(Rp)).as_rotvec() / (2 * h)
    np.testing.assert_allclose(truth.angular_velocity(t), rel, atol=2e-5)
    pm, p0, pp = (truth.T_world_imu(x)[:, :3, 3] for x in (t - h_ns, t, t + h_ns))
    np.testing.assert_allclose(truth.velocity(t), (pp - pm) / (2 * h), atol=1e-6)
    acc = (pp - 2 * p0 + pm) / h**2
    np.testing.assert_allclose(truth.acceleration(t), acc, atol=1e-3)
    R = truth.T_world_imu(t)[:, :3, :3]
    force = np.einsum("nji,nj->ni", R, acc - np.array(GRAVITY))
    np.testing.assert_allclose(truth.specific_force(t), force, atol=1e-3)


def test_noise_free_imu_equals_truth_exactly(noise_free_recording: Path):
    seq = read_sequence(noise_free_recording)
    truth = SimTruth.load(noise_free_recording)
    np.testing.assert_allclose(seq.gyro, truth.angular_velocity(seq.imu_ns), rtol=0, atol=1e-12)
    np.testing.assert_allclose(seq.acc, truth.specific_force(seq.imu_ns), rtol=0, atol=1e-12)


def test_noisy_imu_residuals_follow_the_configured_model(tiny_recording: Path):
    root = tiny_recording / "dataset-seq1"
    seq = read_sequence(root)
    truth = SimTruth.load(root)
    bg, ba = truth.bias(seq.imu_ns)
    res_g = seq.gyro - truth.angular_velocity(seq.imu_ns) - bg
    res_a = seq.acc - truth.specific_force(seq.imu_ns) - ba
    # per-sample std = density * sqrt(200 Hz): 1.7e-3 rad/s and 0.025 m/s^2 (BMI160 defaults)
    assert res_g.std() == pytest.approx(1.2e-4 * np.sqrt(200), rel=0.15)
    assert res_a.std() == pytest.approx(1.8e-3 * np.sqrt(200), rel=0.15)
    assert np.abs(bg).max() > 1e-4  # a bias is present and recorded


def test_mocap_noise_and_coverage(tiny_recording: Path):
    for n, trimmed in ((1, False), (2, True)):
        root = tiny_recording / f"dataset-seq{n}"
        seq = read_sequence(root)
        truth = SimTruth.load(root)
        T = truth.T_world_imu(seq.mocap_ns)
        err = np.linalg.norm(seq.mocap_t - T[:, :3, 3], axis=1)
        assert 0 < err.mean() < 5e-3
        last_end = seq.frame_ns[-1] + round(seq.row_delay_s * 128 * 1e9)
        covers = seq.mocap_ns[0] <= seq.frame_ns[0] and seq.mocap_ns[-1] >= last_end
        assert covers != trimmed, n
        assert np.all(np.diff(seq.mocap_ns) > 0)
        np.testing.assert_allclose(np.diff(seq.mocap_ns).mean(), 1e9 / 120, rtol=1e-3)


def test_a_steady_turn_reads_as_its_rate_and_round_trips():
    """walk_pan's rot_drift: the body rate (autograd) equals scipy's finite differences of the
    rotation, its mean over a sequence is the preset's steady turn, and trajectory.json keeps it
    (and a trajectory without one writes no such key: older files read unchanged)."""
    import torch

    from src.sim.trajectory import PRESETS, SinusoidTrajectory, sample_trajectory

    spec = PRESETS["walk_pan"]
    R_base = Rotation.from_euler("zyx", [0.3, -0.2, 0.1]).as_matrix()
    traj = sample_trajectory(np.random.default_rng(3), spec, np.zeros(3), R_base, 0)
    tau = np.linspace(0.0, 3.6, 721)
    w = traj.angular_velocity(torch.from_numpy(tau)).numpy()
    r = traj.rotvec(torch.from_numpy(tau)).numpy()
    rot = Rotation.from_rotvec(r)
    h = 1e-5
    r_h = traj.rotvec(torch.from_numpy(tau + h)).numpy()
    fd = (rot.inv() * Rotation.from_rotvec(r_h)).as_rotvec() / h  # body frame
    np.testing.assert_allclose(w, fd, atol=5e-4)
    np.testing.assert_allclose(w.mean(0), spec.rot_rate_mean, atol=0.1)
    assert abs(w[:, 0].mean() - 1.5) < 0.1 and (w[:, 0] > 0).mean() > 0.8  # mostly one way
    back = SinusoidTrajectory.from_dict(json_round_trip(traj.to_dict()))
    np.testing.assert_array_equal(back.rot_drift, traj.rot_drift)
    still = sample_trajectory(np.random.default_rng(3), PRESETS["handheld"], np.zeros(3), R_base, 0)
    assert "rot_drift" not in still.to_dict()
    np.testing.assert_array_equal(SinusoidTrajectory.from_dict(still.to_dict()).rot_drift, 0.0)


def json_round_trip(d: dict) -> dict:
    import json

    return json.loads(json.dumps(d))
