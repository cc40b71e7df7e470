"""``python -m src.bench target=real_clips`` (src/benchmarks/real_clips.py): a recording that
cannot be opened fails the command, naming the recording and the calibration's own error, and
nothing is written; the rotation's distance from an axis permutation."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
from omegaconf import OmegaConf

from src.benchmarks.real_clips import permutation_distance_deg, run
from src.utils.errors import UserError


@pytest.mark.slow
def test_a_recording_that_cannot_be_opened_fails_the_command(tmp_path):
    out_md = tmp_path / "results" / "real_clips.md"
    cfg = OmegaConf.create({
        "name": "real_clips", "out_md": str(out_md), "work_dir": str(tmp_path / "work"),
        "recordings": {"phone": {"input": str(tmp_path / "no_such_clip"), "args": [],
                                 "cannot_show": "-"}},
        "window_s": 1.0, "calibrate_args": [], "goal_recording": "phone",
        "figure": {"recording": "phone", "frame": 0},
    })  # fmt: skip
    with pytest.raises(UserError, match=r"recording phone .*no_such_clip.*error: .*not found"):
        run(cfg)
    assert not out_md.exists()


def test_permutation_distance():
    P = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    assert permutation_distance_deg(P) == pytest.approx(0.0, abs=1e-6)
    tilt = cv2.Rodrigues(np.radians([3.0, 0.0, 4.0]))[0]
    assert permutation_distance_deg(P @ tilt) == pytest.approx(5.0, abs=1e-6)


def test_the_rotation_goal_is_checked_on_an_estimated_rotation_only():
    from src.benchmarks.real_clips import _goals

    P = [[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]]
    gain = {"verdict": "measurable", "ci95": [0.01, 0.03], "median": 0.02}
    r = {"name": "phone", "quality": {"estimated": {"quality": {"epipolar_residual_gain": gain}}},
         "cal": {"R_cam_imu": P, "rotation_estimated": False, "windows": []},
         "rotation_cal": None, "rotation_args": []}  # fmt: skip
    cfg = OmegaConf.create({"goal_recording": "phone", "window_s": 1.0})
    lines = _goals([r], cfg)
    assert lines[0].endswith("**met** (goal: CI above 0)")
    assert "the rotation is stated, not estimated" in lines[-1] and "**missed**" in lines[-1]
    tilt = (np.asarray(P) @ cv2.Rodrigues(np.radians([0.0, 5.0, 0.0]))[0]).tolist()
    r["rotation_cal"] = {"R_cam_imu": tilt, "rotation_estimated": True, "refused": {}}
    r["rotation_args"] = ["T_cam_imu=estimate"]
    assert _goals([r], cfg)[-1] == (
        "- phone: rotation estimated (T_cam_imu=estimate) 5.00 deg from a signed axis "
        "permutation: **missed** (goal <= 2 deg or refused)"
    )
    r["rotation_cal"]["refused"] = {"R_cam_imu_refinement": "the camera translates"}
    assert _goals([r], cfg)[-1].endswith("(refinement refused): **met** (goal <= 2 deg or refused)")
