"""The calibration's uncertainty (docs/calibration.md, "Uncertainty"): the middle row's time
after the stamp, the block jackknife in the sigma, and the epipolar cost's bias refused with
its own estimate, on exactly made tracks (tests/calibration/synthetic.py)."""

from __future__ import annotations

import math

import pytest

from src.calibration.estimate import CalibOptions, CalibrationError
from src.calibration.estimate import estimate_from_tracks as estimate
from src.calibration.model import middle_row_lever, middle_row_s
from tests.calibration.synthetic import H, make


@pytest.mark.parametrize(
    ("stamp_row", "expected_rows", "exposure_ms"),
    [("first", 0.5 * (H - 1), None), ("middle", 0.0, None), ("exposure_start", 0.5 * (H - 1), 4.0)],
)
def test_the_middle_row_after_the_stamp(stamp_row, expected_rows, exposure_ms):
    ld = 20e-6
    half_exposure = 0.5e-3 * exposure_ms if exposure_ms else 0.0
    got = middle_row_s(stamp_row, ld, H, exposure_ms)
    assert got == pytest.approx(expected_rows * ld + half_exposure, abs=1e-12)
    assert middle_row_lever(stamp_row, H) == pytest.approx(expected_rows, abs=1e-9)


def test_the_sigma_holds_the_block_jackknife(tmp_path):
    """A translating camera (the epipolar cost): the stated sigma is the sandwich, the two
    costs' disagreement and the jackknife over 4 blocks in quadrature; without the jackknife it
    is smaller; the truth is within 3 sigma."""
    shift = 0.021
    rec, tracks, _ = make(tmp_path, shift=shift, speed=3.0, frames=24, points=80)
    cal = estimate(rec, tracks, CalibOptions())
    assert cal.stats["model"] == "epipolar"
    jack = cal.stats["jackknife"]
    assert jack["blocks"] == 4 and len(jack["timeshift_leave_one_out_s"]) == 4
    parts = cal.stats["model_discrepancy"]
    expected = math.hypot(
        parts["sandwich_sigma"]["timeshift_s"], parts["timeshift_s"], jack["timeshift_s"]
    )
    sigma = cal.uncertainty["timeshift_cam_imu_s"]
    assert sigma == pytest.approx(expected, rel=1e-9)
    assert jack["timeshift_s"] > 0
    assert abs(cal.timeshift_cam_imu_s - shift) < 3 * sigma
    # the bias is refused under translation, with the epipolar cost's own estimate kept
    assert (
        "gyro_bias_rad_s" in cal.refused
        and "from the epipolar one" in cal.refused["gyro_bias_rad_s"]
    )
    assert len(cal.stats["gyro_bias_epipolar"]["sigma_rad_s"]) == 3
    off = estimate(rec, tracks, CalibOptions(jackknife_blocks=0))
    assert "jackknife" not in off.stats
    assert off.uncertainty["timeshift_cam_imu_s"] < sigma


@pytest.mark.parametrize("blocks", [1, -2])
def test_a_jackknife_of_one_block_is_refused(blocks):
    with pytest.raises(CalibrationError, match="jackknife_blocks must be 0"):
        CalibOptions(jackknife_blocks=blocks).validate()


def test_a_refused_row_delay_still_shows_a_stated_one_wrong(tmp_path):
    """The check compares a stated readout with the estimate even where the estimate is
    refused as too uncertain to use (its value is kept in ``stats``), and says so."""
    from dataclasses import replace

    from src.calibration.timing import disagreements

    ld = 25e-3 / (H - 1)
    rec, tracks, _ = make(tmp_path, row_delay_s=ld, frames=12, points=60)
    cal = estimate(rec, tracks, CalibOptions())
    assert cal.stats["row_delay_estimate_s"] == pytest.approx(cal.row_delay_s)
    refused = replace(cal, row_delay_s=None, readout_direction=None)
    true_cam = replace(rec.camera, timeshift_cam_imu_s=cal.timeshift_cam_imu_s, row_delay_s=ld)
    assert not disagreements(true_cam, refused, 3.0)
    warned = disagreements(replace(true_cam, row_delay_s=2 * ld), refused, 3.0)
    assert len(warned) == 1 and "too uncertain to use it" in warned[0]
