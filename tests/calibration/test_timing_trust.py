"""Timings no camera can have are refused (src.calibration.timing.check_possible, used by
src.correct's timing= and by src.calibrate); the timing check warns about wrong stated timings
and not about the true one; the IMU rotation's refinement is refused when the camera translates
like a car's (issue 26 item 3). All on exactly made tracks (tests/calibration/synthetic.py)."""

from __future__ import annotations

import contextlib
import logging
from dataclasses import replace

import numpy as np
import pytest

from src.calibration.estimate import CalibOptions, CalibrationError
from src.calibration.estimate import estimate_from_tracks as estimate
from src.calibration.timing import (
    TimingError,
    apply_timing,
    check_frames,
    check_options,
    check_possible,
    disagreements,
)
from tests.calibration.synthetic import H, make


def _with(rec, **camera):
    return replace(rec, camera=replace(rec.camera, **camera))


def test_a_readout_longer_than_the_frame_interval_is_refused(tmp_path):
    rec, _, _ = make(tmp_path, frames=8, points=10)
    bad = _with(rec, row_delay_s=0.066 / (H - 1), row_delay_source="readout_s=0.066 override")
    with pytest.raises(TimingError) as err:
        apply_timing(bad, "stated", "gyro")
    msg = str(err.value)
    assert "readout 66.00 ms" in msg and "readout_s=0.066 override" in msg
    assert "longer than the frame interval 50.00 ms (20.0 frames/s" in msg


@pytest.mark.parametrize("ld", [0.0, -1e-5])
def test_a_row_delay_that_is_not_positive_is_refused(tmp_path, ld):
    rec, _, _ = make(tmp_path, frames=8, points=10)
    with pytest.raises(TimingError, match=rf"row delay {ld * 1e6:g} us per row \(stated, from "):
        check_possible(_with(rec, row_delay_s=ld, row_delay_source="camchain line_delay"))


def test_an_offset_outside_the_imu_is_refused(tmp_path):
    rec, _, _ = make(tmp_path, frames=8, points=10)
    with pytest.raises(TimingError, match=r"timeshift_cam_imu \+100000\.000 ms .*no frame has IMU"):
        check_possible(_with(rec, timeshift_cam_imu_s=100.0))
    check_possible(_with(rec, timeshift_cam_imu_s=0.05))  # a plausible one passes


def test_a_readout_near_the_frame_interval_is_warned_about(tmp_path, caplog):
    rec, _, _ = make(tmp_path, frames=8, points=10)
    with caplog.at_level(logging.WARNING, logger="src.calibration.timing"):
        check_possible(_with(rec, row_delay_s=0.047 / (H - 1)))
    assert "readout 47.00 ms" in caplog.text and "94% of the frame interval" in caplog.text


def test_the_check_warns_about_wrong_timings_and_not_the_true_one(tmp_path):
    """The check's estimate (3 blocks of 10 frames) against the true stated timing, half and
    twice its row delay and an offset 5 sigma (of the check) off."""
    ld = 0.025 / (H - 1)
    rec, tracks, truth = make(tmp_path, shift=0.021, row_delay_s=ld, frames=60, points=80, seed=2)
    blocks = check_frames(len(rec), 3, 10)
    keep = np.nonzero(np.isin(tracks.pairs, blocks).all(1))[0]
    cal = estimate(rec, tracks.subset(keep), check_options(CalibOptions(), 10))
    true = replace(rec.camera, timeshift_cam_imu_s=truth["shift"], row_delay_s=ld)
    assert disagreements(true, cal, 3.0) == []
    assert disagreements(replace(true, row_delay_s=0.5 * ld), cal, 3.0)
    assert disagreements(replace(true, row_delay_s=2.0 * ld), cal, 3.0)
    sig = cal.uncertainty["timeshift_cam_imu_s"]
    off = disagreements(replace(true, timeshift_cam_imu_s=truth["shift"] + 5 * sig), cal, 3.0)
    assert len(off) == 1 and off[0].startswith("timeshift_cam_imu: stated +")


def test_forward_translation_does_not_move_the_imu_rotation(tmp_path):
    """A camera carried forward (10 m/s through points 3-30 m away) while a hand turns it
    slowly, no T_cam_imu: the axes are found, the small refinement is refused for the reason,
    and the rotation used is the true axis permutation."""
    rec, tracks, truth = make(tmp_path, state_rotation=False, speed=10.0, rate_scale=0.3,
                              frames=30, points=100, seed=5)  # fmt: skip
    cal = estimate(rec, tracks, CalibOptions())
    assert cal.stats["model"] == "epipolar"
    assert "the camera translates" in cal.refused["R_cam_imu_refinement"]
    cos = (np.trace(cal.R_cam_imu.T @ truth["M"]) - 1) / 2
    assert np.degrees(np.arccos(np.clip(cos, -1, 1))) < 2.0
    err = abs(cal.timeshift_cam_imu_s - truth["shift"])
    assert err < 3 * cal.uncertainty["timeshift_cam_imu_s"] and err < 3e-3


def test_stated_imu_axes_the_data_contradict_are_warned_about(tmp_path, caplog):
    """The true axes (x_cam = -y_imu, y_cam = -x_imu, z_cam = -z_imu: ``yxz``) agree; the
    identity stated instead is named with the letters the data prefer."""
    rec, tracks, _ = make(tmp_path, frames=12, points=60)
    with caplog.at_level(logging.INFO, logger="src.calibration.estimate"):
        estimate(rec, tracks, CalibOptions())
        assert "the stated imu_orientation=yxz agrees with the data" in caplog.text
        caplog.clear()
        with contextlib.suppress(CalibrationError):  # it may not explain enough to go on
            estimate(_with(rec, T_cam_imu=np.eye(4)), tracks, CalibOptions())
    assert "the stated IMU axes (imu_orientation=XYZ" in caplog.text
    assert "worse than imu_orientation=yxz" in caplog.text


def test_the_figure_prints_the_estimates_with_their_sigmas(tmp_path):
    """calibration.png's panels: the offset and the readout with their one sigma in the titles
    and legends, the stated values, and axes that say what they show."""
    from src.calibration.outputs import calibration_figure
    from src.formats.sensor import readout_time_s

    rec, tracks, _ = make(tmp_path, frames=12, points=60)
    cal = estimate(rec, tracks, CalibOptions())
    left, right = calibration_figure(cal).axes
    shift, sig = cal.timeshift_cam_imu_s * 1e3, cal.uncertainty["timeshift_cam_imu_s"] * 1e3
    assert left.get_title() == f"camera-IMU offset: {shift:+.3f} +- {sig:.3f} ms"
    ro = readout_time_s(cal.row_delay_s, H) * 1e3
    sro = readout_time_s(cal.uncertainty["row_delay_s"], H) * 1e3
    assert right.get_title() == f"readout: {ro:.3f} +- {sro:.3f} ms, {cal.readout_direction}"
    legend = [t.get_text() for t in left.get_legend().get_texts()]
    assert f"estimate {shift:+.3f} +- {sig:.3f} ms" in legend and "+- 2 sigma" in legend
    assert "stated +0.000 ms" in legend  # make() states offset 0
    assert any(t.startswith("stated 30.000 ms") for t in
               (x.get_text() for x in right.get_legend().get_texts()))  # fmt: skip
    assert left.get_xlabel() == "timeshift_cam_imu (ms; t_imu = t_cam + shift)"
    assert right.get_xlabel() == f"readout = row delay x {H - 1} rows (ms; < 0: bottom-to-top)"
    assert "cost per point" in left.get_ylabel() and "cost per point" in right.get_ylabel()
