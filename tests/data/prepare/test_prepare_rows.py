"""Steps 2-3 on synthetic arrays: row times, coverage, spline row poses and row IMU, against an
analytic trajectory evaluated with SciPy (float64)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from src.data.row_imu import row_imu
from src.data.row_poses import PoseSpline, coverage_drops, row_poses, row_times_s
from src.formats.sensor import (
    TUM_READOUT_S,
    processed_row_delay_s,
    readout_time_s,
    row_delay_from_readout,
    row_time_s,
)

AXIS = np.array([0.3, -0.5, 0.8]) / np.linalg.norm([0.3, -0.5, 0.8])


def analytic(t):
    """A smooth T_world_imu(t): rotation about AXIS by 0.8 sin(1.3 t), translation polynomial."""
    rot = Rotation.from_rotvec((0.8 * np.sin(1.3 * t))[:, None] * AXIS)
    trans = np.stack([0.3 * t, 0.1 * t**2, -0.05 * t**3 + 0.2], axis=-1)
    return rot, trans


def mocap(rate=120.0, duration=2.0, ref_ns=10**18):
    ns = ref_ns + np.round(np.arange(0, duration, 1 / rate) * 1e9).astype(np.int64)
    rot, trans = analytic((ns - ref_ns) * 1e-9)
    return ns, trans, rot.as_quat(scalar_first=True)


def test_row_delay_and_times():
    # spec: one processed row at 256 rows spans 29.4737 us * 1023 / 255
    dt = processed_row_delay_s(29.4737e-6, 1024, 256)
    assert dt == pytest.approx(29.4737e-6 * 1023 / 255, rel=1e-15)
    assert processed_row_delay_s(29.4737e-6, 1024, 128) == pytest.approx(237.4141e-6, rel=1e-6)
    # the readout (first row to last) kept at other raw sizes: 512 rows span it in 511 steps
    assert pytest.approx(1023 * 29.4737e-6, rel=1e-15) == TUM_READOUT_S
    assert row_delay_from_readout(TUM_READOUT_S, 512) == pytest.approx(
        1023 / 511 * 29.4737e-6, rel=1e-12
    )
    assert row_delay_from_readout(TUM_READOUT_S, 1024) == pytest.approx(29.4737e-6, rel=1e-12)
    assert readout_time_s(row_delay_from_readout(0.02, 480), 480) == pytest.approx(0.02, rel=1e-15)
    for bad in ((0.02, 1), (0.0, 480), (float("nan"), 480)):
        with pytest.raises(ValueError, match="row_delay_from_readout"):
            row_delay_from_readout(*bad)
    assert row_time_s(2.0, 3, 0.5) == 3.5
    frames = np.array([10**18 + 5, 10**18 + 50_000_005], dtype=np.int64)
    t = row_times_s(frames, 256, dt, ref_ns=10**18)
    assert t.shape == (2, 256)
    assert t[0, 0] == pytest.approx(5e-9, abs=1e-15)
    assert t[1, 255] - t[1, 0] == pytest.approx(1023 * 29.4737e-6, rel=1e-12)


def test_spline_interpolates_smooth_motion():
    ref = 10**18
    ns, trans, q = mocap(ref_ns=ref)
    spline = PoseSpline.fit(ns, trans, q, ref, smoothing=None)
    t = np.linspace(0.2, 1.8, 337)
    T = spline.matrices(t)
    rot, tr = analytic(t)
    np.testing.assert_allclose(T[:, :3, 3], tr, atol=1e-7)
    ang = (Rotation.from_matrix(T[:, :3, :3]) * rot.inv()).magnitude()
    assert ang.max() < 1e-6
    # knots are reproduced exactly
    Tk = spline.matrices((ns[10:20] - ref) * 1e-9)
    np.testing.assert_allclose(Tk[:, :3, 3], trans[10:20], atol=1e-12)


def relative_rotation_error(spline):
    """Error of the rotation between two instants 30 ms apart, like one readout."""
    t0 = np.linspace(0.3, 1.7, 50)
    t1 = t0 + 0.03
    r0, r1 = (
        Rotation.from_matrix(spline.matrices(t0)[:, :3, :3]),
        Rotation.from_matrix(spline.matrices(t1)[:, :3, :3]),
    )
    a0, _ = analytic(t0)
    a1, _ = analytic(t1)
    return ((r0.inv() * r1) * (a0.inv() * a1).inv()).magnitude().mean()


@pytest.mark.parametrize("smoothing", ["gcv", 3e-5])
def test_smoothing_denoises_mocap(smoothing):
    ref = 10**18
    ns, trans, q = mocap(ref_ns=ref)
    rng = np.random.default_rng(5)
    noisy = (
        Rotation.from_quat(q, scalar_first=True)
        * Rotation.from_rotvec(rng.normal(0, 2e-3, (len(q), 3)))
    ).as_quat(scalar_first=True)
    noisy[::7] *= -1  # the sign of a quaternion is arbitrary
    raw = relative_rotation_error(PoseSpline.fit(ns, trans, noisy, ref, smoothing=None))
    smooth = relative_rotation_error(PoseSpline.fit(ns, trans, noisy, ref, smoothing=smoothing))
    assert smooth < raw / 3, (smooth, raw)
    # noise-free smooth motion stays accurate with smoothing
    clean = relative_rotation_error(PoseSpline.fit(ns, trans, q, ref, smoothing=smoothing))
    assert clean < 2e-5
    with pytest.raises(ValueError, match="smoothing must be"):
        PoseSpline.fit(ns, trans, q, ref, smoothing="loess")


def test_spline_rejects_bad_input():
    ns, trans, q = mocap()
    with pytest.raises(ValueError, match="strictly increasing"):
        PoseSpline.fit(ns[::-1], trans, q, int(ns[0]))
    bad = trans.copy()
    bad[3, 1] = np.nan
    with pytest.raises(ValueError, match="finite"):
        PoseSpline.fit(ns, bad, q, int(ns[0]))


def test_row_poses_against_scipy():
    ref = 10**18
    ns, trans, q = mocap(ref_ns=ref)
    spline = PoseSpline.fit(ns, trans, q, ref, smoothing=None)
    rng = np.random.default_rng(1)
    T_ic = np.eye(4)
    T_ic[:3, :3] = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    T_ic[:3, 3] = [0.05, -0.01, 0.02]
    times = row_times_s(np.array([ref + 300_000_000, ref + 900_000_000]), 64, 4.7e-4, ref)
    pose6, T_w_c0 = row_poses(spline, times, T_ic)
    assert pose6.shape == (2, 64, 6) and T_w_c0.shape == (2, 4, 4)
    np.testing.assert_allclose(pose6[:, 0], 0.0, atol=1e-12)
    # independent: T_v = (T_wi(t0) T_ic)^-1 (T_wi(tv) T_ic) with the analytic trajectory
    for f in range(2):
        rot, tr = analytic(times[f])
        T_wc = np.zeros((64, 4, 4))
        T_wc[:, :3, :3] = rot.as_matrix() @ T_ic[:3, :3]
        T_wc[:, :3, 3] = rot.apply(T_ic[:3, 3]) + tr
        T_wc[:, 3, 3] = 1
        rel = np.linalg.inv(T_wc[0]) @ T_wc
        np.testing.assert_allclose(pose6[f, :, :3], rel[:, :3, 3], atol=1e-7)
        np.testing.assert_allclose(
            pose6[f, :, 3:], Rotation.from_matrix(rel[:, :3, :3]).as_rotvec(), atol=1e-6
        )
        np.testing.assert_allclose(T_w_c0[f], T_wc[0], atol=1e-6)
    # the motion is real: the last row moved
    assert np.linalg.norm(pose6[:, -1, 3:], axis=-1).min() > 1e-3


def test_coverage_drops():
    samples = np.concatenate([np.arange(0.0, 1.0, 0.01), np.arange(1.2, 2.0, 0.01)])
    start = np.array([-0.05, 0.1, 0.98, 1.5, 1.99])
    end = start + 0.03
    r = coverage_drops(start, end, samples, 0.05, "mocap")
    assert r[0] == "mocap does not cover the readout"
    assert r[1] is None and r[3] is None
    assert r[2] == "mocap gap > 50 ms in the readout"
    assert r[4] == "mocap does not cover the readout"
    assert coverage_drops(start, end, samples[:1], 0.05, "IMU")[1] == "IMU has fewer than 2 samples"


def test_row_imu_rotates_and_interpolates():
    rng = np.random.default_rng(2)
    imu_s = np.arange(0.0, 1.0, 0.005)
    # linear signals are reproduced exactly by linear interpolation
    gyro = np.stack([1 + imu_s, 2 - imu_s, 0.5 * imu_s], -1)
    acc = np.stack([9.8 - imu_s, 0.1 * imu_s, imu_s], -1)
    R = Rotation.from_rotvec(rng.normal(size=3)).as_matrix()
    times = np.array([[0.1234, 0.2, 0.4567], [0.5, 0.6, 0.7]])
    out = row_imu(imu_s, gyro, acc, R, times)
    assert out.shape == (2, 3, 6)
    g_t = np.stack([1 + times, 2 - times, 0.5 * times], -1)
    a_t = np.stack([9.8 - times, 0.1 * times, times], -1)
    np.testing.assert_allclose(out[..., :3], g_t @ R.T, atol=1e-12)
    np.testing.assert_allclose(out[..., 3:], a_t @ R.T, atol=1e-12)
    with pytest.raises(ValueError, match="outside the IMU samples"):
        row_imu(imu_s, gyro, acc, R, np.array([[1.5]]))


def test_one_readout_meaning_in_simulator_correct_and_datamodule(tmp_path):
    """readout_s=X gives one row delay in src.simulate, src.correct's override, a camchain's
    readout_s key and the synthetic DataModule (docs/conventions.md, "The readout rule")."""
    from pathlib import Path

    from src.data.datamodules.synthetic import write_synthetic_processed
    from src.data.processed import ProcessedSequence
    from src.formats.kalibr import camera_from_camchain
    from src.formats.recording import RsCamera
    from src.sim.config import SimConfig

    readout, (w, h) = 0.02, (320, 256)
    want = readout / (h - 1)
    assert SimConfig(raw_resolution=(w, h), readout_s=readout).row_delay_s == want
    cam = RsCamera(
        intrinsics=np.array([200.0, 200.0, 159.5, 127.5]),
        distortion_model="none",
        distortion=np.zeros(0),
        resolution=(w, h),
        T_cam_imu=np.eye(4),
        timeshift_cam_imu_s=0.0,
        row_delay_s=None,
        source=Path("x.yaml"),
    )
    assert cam.with_overrides(readout_s=readout).row_delay_s == want
    node = {
        "camera_model": "pinhole",
        "intrinsics": [200.0, 200.0, 159.5, 127.5],
        "distortion_model": "radtan",
        "distortion_coeffs": [0.0, 0.0, 0.0, 0.0],
        "resolution": [w, h],
        "readout_s": readout,
    }
    assert camera_from_camchain(tmp_path / "c.yaml", {"cam0": node}, "cam0").row_delay_s == want
    seq = write_synthetic_processed(
        tmp_path / "p", seqs=(1,), n_frames=1, size=(32, 24), readout_s=readout
    )
    assert ProcessedSequence(seq[1]).row_delay_s == pytest.approx(readout / 23, rel=1e-15)
