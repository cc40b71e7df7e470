"""The simulator's IMU calibration errors (time offset, gyro scale and misalignment), checked
against the mocap poses with SciPy as the independent rotation library."""

from __future__ import annotations

import numpy as np
import pytest
import yaml
from scipy.spatial.transform import Rotation

from src.data.tumrs import read_sequence
from src.data.tumrs.textio import read_table
from src.sim import record_dataset
from tests.sim.conftest import NOISE_FREE

SMALL = dict(seqs=(1,), seed=3, frames=10, raw_resolution=(80, 64), progress=False)


def _record(root, **imu):
    cfg = {**NOISE_FREE, "imu": {**NOISE_FREE["imu"], **imu}}
    record_dataset(root, **SMALL, **cfg)
    return root / "dataset-seq1"


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    base = tmp_path_factory.mktemp("imu_errors")
    return {
        "none": _record(base / "none"),
        "offset": _record(base / "offset", time_offset_s=0.004),
        "known": _record(base / "known", time_offset_s=0.004, time_offset_known=True),
        "scale": _record(
            base / "scale",
            gyro_scale_error=[0.01, -0.02, 0.005],
            gyro_misalignment_rad=[0.01, 0.0, -0.02],
        ),
    }


def _shift_ms(imu_ns: np.ndarray, gyro: np.ndarray, seq) -> float:
    """The shift d (ms) that best aligns gyro(t + d) with the mocap's differentiated rotation."""
    q = seq.mocap_q_wxyz
    rot = Rotation.from_quat(np.concatenate([q[:, 1:], q[:, :1]], axis=1))
    t = seq.mocap_ns.astype(np.float64) * 1e-9
    omega = (rot[:-2].inv() * rot[2:]).as_rotvec() / (t[2:] - t[:-2])[:, None]
    tm, ti = t[1:-1], imu_ns.astype(np.float64) * 1e-9
    keep = (tm > ti[0] + 0.02) & (tm < ti[-1] - 0.02)
    shifts = np.arange(-10.0, 10.001, 0.05)
    err = [
        np.abs(np.stack([np.interp(tm[keep] + d * 1e-3, ti, gyro[:, i]) for i in range(3)], -1)
               - omega[keep]).mean()
        for d in shifts
    ]  # fmt: skip
    return float(shifts[int(np.argmin(err))])


def test_time_offset_shifts_imu_against_mocap_by_exactly_that(recordings):
    for name, expected in (("none", 0.0), ("offset", 4.0)):
        seq = read_sequence(recordings[name])
        raw = read_table(recordings[name] / "dso" / "imu.txt", 7)  # the stamps as written
        assert np.abs(seq.gyro).max() > 1.0  # a real motion
        assert _shift_ms(raw.ns, raw.values[:, :3], seq) == pytest.approx(expected, abs=0.1)
    # unknown to the user: camchain.yaml says 0, as an uncalibrated rig's would
    chain = yaml.safe_load((recordings["offset"] / "dso" / "camchain.yaml").read_text())
    assert chain["cam1"]["timeshift_cam_imu"] == 0.0
    # stated: the reader brings the IMU into the camera clock, so the shift is gone
    chain = yaml.safe_load((recordings["known"] / "dso" / "camchain.yaml").read_text())
    assert chain["cam1"]["timeshift_cam_imu"] == 0.004
    seq = read_sequence(recordings["known"])
    assert _shift_ms(seq.imu_ns, seq.gyro, seq) == pytest.approx(0.0, abs=0.1)


def test_gyro_scale_and_misalignment_as_specified(recordings):
    base, bad = read_sequence(recordings["none"]), read_sequence(recordings["scale"])
    np.testing.assert_array_equal(base.imu_ns, bad.imu_ns)
    m = Rotation.from_rotvec([0.01, 0.0, -0.02]).as_matrix()
    expected = (base.gyro @ m.T) * (1.0 + np.array([0.01, -0.02, 0.005]))
    np.testing.assert_allclose(bad.gyro, expected, atol=1e-12)
    np.testing.assert_array_equal(bad.acc, base.acc)  # the accelerometer is untouched
    assert np.abs(bad.gyro - base.gyro).max() > 1e-3


def test_bad_settings_are_named(tmp_path):
    with pytest.raises(ValueError, match=r"imu.gyro_scale_error must be 3 finite numbers"):
        record_dataset(tmp_path, **SMALL, imu={"gyro_scale_error": [0.1, 0.2]})
    with pytest.raises(ValueError, match=r"imu.time_offset_s must be seconds"):
        record_dataset(tmp_path, **SMALL, imu={"time_offset_s": 2.0})
    assert not any(tmp_path.iterdir())  # nothing written
