"""The estimation on exactly made tracks of a rotating camera (tests/calibration/synthetic.py):
offset, signed row delay, bias and axes recovered; bad inputs refused with their reason."""

from __future__ import annotations

import numpy as np
import pytest

from src.calibration.estimate import CalibOptions, CalibrationError, calibrate_recording
from src.calibration.estimate import estimate_from_tracks as estimate
from tests.calibration.synthetic import H, make


@pytest.mark.parametrize(
    ("shift", "readout", "direction"),
    [(0.021, 0.025, "top_to_bottom"), (-0.043, 0.012, "bottom_to_top")],
)
def test_recovers_offset_row_delay_direction_and_bias(tmp_path, shift, readout, direction):
    ld = readout / (H - 1)
    rec, tracks, truth = make(tmp_path, shift=shift, row_delay_s=ld, direction=direction)
    cal = estimate(rec, tracks, CalibOptions())
    assert abs(cal.timeshift_cam_imu_s - shift) < 0.3e-3
    assert abs(cal.row_delay_s / ld - 1) < 0.02
    assert cal.readout_direction == direction
    err = np.linalg.norm(np.asarray(cal.gyro_bias_rad_s) - truth["bias"])
    assert err < 0.2 * np.linalg.norm(truth["bias"])
    # pure rotation: the rotation cost is kept, and the estimate is within a few sigma
    assert cal.stats["model"] == "rotation"
    assert abs(cal.timeshift_cam_imu_s - shift) < 5 * cal.uncertainty["timeshift_cam_imu_s"]
    assert abs(cal.row_delay_s - ld) < 5 * cal.uncertainty["row_delay_s"]
    assert cal.cost_at_estimate < cal.cost_at_stated
    assert "row_delay_s" not in cal.refused and "timeshift_cam_imu_s" not in cal.refused


def test_finds_the_imu_axes_without_t_cam_imu(tmp_path):
    rec, tracks, truth = make(tmp_path, state_rotation=False, seed=3)
    cal = estimate(rec, tracks, CalibOptions())
    assert cal.rotation_estimated
    angle = np.arccos(np.clip((np.trace(cal.R_cam_imu.T @ truth["M"]) - 1) / 2, -1, 1))
    assert angle < 2e-3
    assert abs(cal.timeshift_cam_imu_s - truth["shift"]) < 0.3e-3


def test_no_motion_is_refused(tmp_path):
    rec, tracks, _ = make(tmp_path, still=True, bias=(0, 0, 0))
    with pytest.raises(CalibrationError, match="no motion"):
        estimate(rec, tracks, CalibOptions())


def test_a_gyroscope_of_another_recording_is_refused(tmp_path):
    rec, tracks, _ = make(tmp_path, gyro_seed=11)
    with pytest.raises(CalibrationError, match="does not match the images"):
        estimate(rec, tracks, CalibOptions())


def test_three_frames_are_refused(tmp_path):
    rec, tracks, _ = make(tmp_path, frames=3)
    with pytest.raises(CalibrationError, match="3 frames"):
        calibrate_recording(rec, CalibOptions(), progress=False)
    with pytest.raises(CalibrationError, match="frame pairs"):
        estimate(rec, tracks, CalibOptions())


def test_an_offset_outside_the_search_range_is_refused(tmp_path):
    """A true offset beyond offset_range_s: the search range's edge is no estimate."""
    rec, tracks, _ = make(tmp_path, shift=0.2)
    with pytest.raises(CalibrationError, match="widen offset_range_s"):
        estimate(rec, tracks, CalibOptions(offset_range_s=0.05))
    cal = estimate(rec, tracks, CalibOptions(offset_range_s=0.25))
    assert abs(cal.timeshift_cam_imu_s - 0.2) < 0.3e-3
