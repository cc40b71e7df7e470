"""``src.correct timing=estimate|check|auto`` and ``quality=true`` on simulated recordings
(320 x 256, rotation preset): the estimate replaces a missing readout and a wrong offset, the
check warns about a wrong stated offset, and both quality numbers agree in sign with the true EPE
gain of a good and of a bad correction."""

from __future__ import annotations

import logging
from pathlib import Path

import pytest
import yaml

from src.calibration.timing import apply_timing, check_frames, predicted_seconds
from src.correct import correct
from src.data.recording import RecordingError, open_recording
from src.sim import record_dataset
from tests.conftest import compose_config

RAW = (320, 256)


@pytest.fixture(scope="module")
def rec(tmp_path_factory) -> Path:
    """24 frames, offset +12 ms unknown (the camchain says 0), readout 20 ms."""
    base = tmp_path_factory.mktemp("timing")
    return record_dataset(
        base / "r", seqs=(1,), frames=24, seed=6, preset="rotation", raw_resolution=RAW,
        fmt="euroc", progress=False, readout_s=0.02, imu={"time_offset_s": 0.012},
    )[0]  # fmt: skip


def run(tmp_path: Path, seq: Path, name: str, overrides: list[str]) -> dict:
    cfg = compose_config(
        "correct",
        [f"input={seq}", f"out_dir={tmp_path / name}", "method=gyro", "progress=false",
         "extras.print_config=false", *overrides],
        output_dir=tmp_path / f"hydra_{name}",
    )  # fmt: skip
    return correct(cfg)


def test_timing_estimate_fills_in_a_missing_readout(rec, tmp_path):
    cam = rec / "camchain-imucam.yaml"
    doc = yaml.safe_load(cam.read_text())
    del doc["cam0"]["line_delay"]
    bare = tmp_path / "no_readout.yaml"
    bare.write_text(yaml.safe_dump(doc))
    with pytest.raises(RecordingError, match="timing=estimate"):
        run(tmp_path, rec, "stated", [f"calib={bare}", "timing=stated", "max_frames=2"])
    s = run(tmp_path, rec, "est", [f"calib={bare}", "timing=estimate", "max_frames=2"])
    est = s["timing"]["calibration"]
    assert est["mode"] == "estimate" and est["source"] == "src.calibration estimate"
    assert abs(est["timeshift_cam_imu_s"] - 0.012) < 1.5e-3
    assert abs(s["timing"]["row_delay_s"] * (RAW[1] - 1) / 0.02 - 1) < 0.08
    assert s["timing"]["timeshift_cam_imu_s"] == pytest.approx(est["timeshift_cam_imu_s"])


def test_timing_check_warns_about_a_wrong_stated_offset(rec, tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        s = run(tmp_path, rec, "check", ["timing=check", "max_frames=2"])
    info = s["timing"]["calibration"]
    assert info["mode"] == "stated" and info["check"] == "done"
    assert any("timeshift_cam_imu: stated +0.00 ms" in d for d in info["disagreements"])
    text = caplog.text
    for part in ("timing check", "timing=estimate", "python -m src.calibrate"):
        assert part in text
    # the true offset stated: no warning about it
    s = run(tmp_path, rec, "check_ok", ["timing=check", "max_frames=2", "timeshift_cam_imu=0.012"])
    assert not any("timeshift" in d for d in s["timing"]["calibration"]["disagreements"])


def test_timing_auto_skips_a_check_that_would_cost_more_than_the_run(rec, tmp_path):
    s = run(tmp_path, rec, "auto", ["max_frames=2"])
    info = s["timing"]["calibration"]
    assert info["mode"] == "stated" and info["check"].startswith("skipped")


def test_timing_auto_runs_a_smaller_check_that_fits_and_says_so(rec, caplog):
    """A budget the full check (3 blocks of 10: all 24 frames) and 3 blocks of 8 (24 frames)
    exceed but 2 blocks of 8 (16 frames) meets: timing=auto runs that one, on those frames, and
    the log names them. The budget comes from the cost model itself (predicted_seconds)."""
    opened = open_recording(rec)
    try:
        share = {}
        for n in (24, 16):
            pred = predicted_seconds(opened, "gyro", n, RAW[0] * RAW[1])
            share[n] = pred["check_s"] / pred["correct_s"]
        assert share[16] < share[24]
        budget = 0.5 * (share[16] + share[24])
        with caplog.at_level(logging.INFO, logger="src.calibration.timing"):
            _, info = apply_timing(opened, "auto", "gyro", {"check_budget": budget},
                                   out_pixels=RAW[0] * RAW[1], progress=False)  # fmt: skip
    finally:
        opened.close()
    assert info["mode"] == "stated" and info["check"] == "done"
    assert info["frames_used"] == 16 == len(check_frames(24, 2, 8))
    assert (
        "timing=auto: checking the stated offset, readout and direction on 16 frames "
        "(2 blocks of 8)" in caplog.text
    )
    # the check still judges the stated timing (offset 0 stated, +12 ms true)
    assert any(d.startswith("timeshift_cam_imu: stated +0.00 ms") for d in info["disagreements"])


@pytest.fixture(scope="module")
def shaky(tmp_path_factory) -> Path:
    """10 frames of shake (rotation at 3-6 Hz: it changes within a readout, so a homography
    cannot absorb the rolling shutter), offset 0 (stated), readout 16 ms."""
    base = tmp_path_factory.mktemp("shaky")
    return record_dataset(
        base / "r", seqs=(1,), frames=10, seed=8, preset="rotation", raw_resolution=RAW,
        fmt="euroc", progress=False, readout_s=0.016, motion={"rot_freq_hz": [3.0, 6.0]},
    )[0]  # fmt: skip


def test_quality_agrees_in_sign_with_the_true_epe_gain(shaky, tmp_path):
    common = ["score=true", "quality=true", "timing=stated"]
    good = run(tmp_path, shaky, "good", common)
    # 3x the true readout (still shorter than the 50 ms frame interval: a longer one is refused)
    bad = run(tmp_path, shaky, "bad", [*common, "readout_s=0.048"])
    for s, sign in ((good, 1), (bad, -1)):
        gain = s["score"]["epe_input"] - s["score"]["epe_corrected"]
        assert sign * gain > 0.2  # a real gain (or loss) of the correction
        q = s["quality"]
        assert q["pairs"] == 9
        assert sign * q["gyro_residual_gain"]["median"] > 0
        assert sign * q["homography_residual_gain"]["median"] > 0
    assert good["quality"]["gyro_residual_gain"]["verdict"] == "measurable"
