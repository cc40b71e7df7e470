"""``python -m src.calibrate`` on small simulated recordings (320 x 256, rotation preset): what it
writes, that ``src.correct calib=`` reads it, and the bad inputs of the issue (no motion, a
gyroscope of another recording, 3 frames) refused with exit 2 and nothing written."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest

from src.calibrate import calibrate
from src.calibration.estimate import CalibrationError
from src.calibration.timing import TimingError
from src.data.recording import open_recording
from src.formats.sensor import readout_time_s
from src.sim import record_dataset
from tests.conftest import compose_config, run_app

RAW = (320, 256)


@pytest.fixture(scope="module")
def recs(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("calib_recs")
    moving = record_dataset(
        base / "moving", seqs=(1, 2), frames=24, seed=4, preset="rotation", raw_resolution=RAW,
        fmt="euroc", progress=False, readout_s=0.02, readout_direction="bottom_to_top",
        imu={"time_offset_s": 0.012},
    )  # fmt: skip
    still = record_dataset(
        base / "still", seqs=(1,), frames=8, seed=4, preset="rotation", raw_resolution=RAW,
        fmt="euroc", progress=False, motion={"rot_rate_rms": 0.0, "trans_speed_rms": 0.0},
    )[0]  # fmt: skip
    return {"moving": moving[0], "other": moving[1], "still": still}


def run(tmp_path: Path, overrides: list[str]) -> dict:
    cfg = compose_config(
        "calibrate",
        ["progress=false", "extras.print_config=false", *overrides],
        output_dir=tmp_path / "hydra",
    )
    return calibrate(cfg)


def test_calibrate_writes_what_src_correct_reads(recs, tmp_path):
    out = tmp_path / "cal"
    res = run(tmp_path, [f"input={recs['moving']}", f"out_dir={out}"])
    doc = json.loads((out / "calibration.json").read_text())
    keys = ("timeshift_cam_imu_s", "row_delay_s", "readout_direction", "gyro_bias_rad_s",
            "drift_ppm", "uncertainty", "windows", "cost_at_estimate",
            "cost_at_stated")  # fmt: skip
    for key in keys:
        assert key in doc
    for key in ("timeshift_cam_imu_s", "row_delay_s", "readout_s", "gyro_bias_rad_s",
                "drift_ppm"):  # fmt: skip
        assert key in doc["uncertainty"]
    assert doc["uncertainty"]["readout_s"] == pytest.approx(
        readout_time_s(doc["uncertainty"]["row_delay_s"], RAW[1])
    )
    camchain = out / "camchain-imucam.yaml"
    assert res["apply"] == (f"python -m src.correct input={recs['moving']} calib={camchain} "
                            f"method=gyro out_dir={out / 'corrected'}")  # fmt: skip
    assert doc["apply"] == res["apply"]  # the file holds the command too
    assert (out / "calibration.png").stat().st_size > 1000
    # the truth: offset +12 ms, readout 20 ms bottom-to-top (stated: offset 0)
    assert abs(res["timeshift_cam_imu_s"] - 0.012) < 1.5e-3
    assert res["readout_direction"] == "bottom_to_top"
    assert abs(readout_time_s(res["row_delay_s"], RAW[1]) / 0.02 - 1) < 0.08
    assert doc["cost_at_estimate"] < doc["cost_at_stated"]
    assert "drift_ppm" in doc["refused"]  # 1.2 s of recording: no drift claimed
    rec = open_recording(recs["moving"], calib=out / "camchain-imucam.yaml")
    assert rec.camera.timeshift_cam_imu_s == pytest.approx(doc["timeshift_cam_imu_s"])
    assert rec.camera.row_delay_s == pytest.approx(doc["row_delay_s"])
    assert rec.camera.readout_direction == "bottom_to_top"


@pytest.mark.parametrize("case", ["still", "other_gyro"])
def test_bad_recordings_are_refused_and_nothing_is_written(recs, tmp_path, case):
    if case == "still":
        seq, match = recs["still"], "no motion"
    else:
        seq = tmp_path / "swapped" / "dataset-seq1"
        shutil.copytree(recs["moving"], seq)
        # the other sequence's IMU, moved onto this one's clock (sequence N starts at N * 1000 s)
        lines = (recs["other"] / "mav0" / "imu0" / "data.csv").read_text().splitlines()
        moved = [lines[0]] + [
            f"{int(ln.split(',')[0]) - 1000 * 10**9},{ln.split(',', 1)[1]}" for ln in lines[1:]
        ]
        (seq / "mav0/imu0/data.csv").write_text("\n".join(moved) + "\n")
        match = "does not match the images"
    out = tmp_path / "cal"
    with pytest.raises(CalibrationError, match=match):
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    assert not out.exists()


def test_three_frames_exit_2_with_one_error_line(recs, tmp_path, monkeypatch, capsys):
    """The command line's main() in this process (test_entry_errors.py runs the processes)."""
    out = tmp_path / "cal"
    args = [f"input={recs['moving']}", f"out_dir={out}", "frames=3",
            f"hydra.run.dir={tmp_path / 'hydra'}", "extras.print_config=false"]  # fmt: skip
    assert run_app("calibrate", args, monkeypatch) == 2
    err = capsys.readouterr().err
    (line,) = [ln for ln in err.splitlines() if ln.startswith("error:")]
    assert "3 frames" in line and "Traceback" not in err
    assert not out.exists()


def test_an_impossible_stated_readout_is_refused_before_anything_is_written(recs, tmp_path):
    """66 ms on a 20 frames/s recording: longer than the 50 ms frame interval."""
    out = tmp_path / "cal"
    with pytest.raises(TimingError, match=r"readout 66\.00 ms .*readout_s=0\.066 override"):
        run(tmp_path, [f"input={recs['moving']}", f"out_dir={out}", "readout_s=0.066"])
    assert not out.exists()


def test_the_apply_command_carries_an_estimated_rotation(tmp_path):
    """A layout without T_cam_imu (a description file saying estimate) and no calib= in the
    apply command: the command src.calibrate prints gives the estimated rotation too
    (T_cam_imu=, quoted for the shell), and src.correct opens the recording with it."""
    import shlex

    import numpy as np
    import yaml

    from src.data.recording import open_input

    seq = record_dataset(
        tmp_path / "sim", seqs=(1,), frames=12, seed=4, preset="rotation", raw_resolution=RAW,
        fmt="gcsv", progress=False, readout_s=0.02,
    )[0]  # fmt: skip
    ref = open_recording(seq / "seq1.mp4", lens=seq / "lens.json")
    gyro = ref.imu.gyro @ ref.camera.T_cam_imu[:3, :3].T  # in the camera's axes
    rows = [
        ",".join([str(t), *(repr(float(x)) for x in g)])
        for t, g in zip(ref.imu.ns, gyro, strict=True)
    ]
    (tmp_path / "gyro.csv").write_text("\n".join(rows) + "\n")
    (tmp_path / "times.txt").write_text("".join(f"{t}\n" for t in ref.frame_ns))
    doc = {
        "frames": str(seq / "seq1.mp4"),
        "frame_times": {"file": "times.txt", "unit": "ns"},
        "gyro": {"file": "gyro.csv", "columns": [1, 2, 3], "time_column": 0, "unit": "rad/s",
                 "time_unit": "ns"},
        "camera": {"lens": str(seq / "lens.json")},
        "T_cam_imu": "estimate",
    }  # fmt: skip
    (tmp_path / "recording.yaml").write_text(yaml.safe_dump(doc))
    res = run(tmp_path, [f"input={tmp_path}", f"out_dir={tmp_path / 'cal'}"])
    assert res["rotation_estimated"]
    args = shlex.split(res["apply"])[3:]
    assert any(a.startswith("T_cam_imu=[[") for a in args), res["apply"]
    cfg = compose_config("correct", args, output_dir=tmp_path / "hydra_correct")
    rec = open_input(cfg)  # not refused: the apply command states the rotation
    np.testing.assert_allclose(rec.camera.T_cam_imu[:3, :3], res["R_cam_imu"], atol=1e-8)
    assert np.abs(np.asarray(res["R_cam_imu"]) - np.eye(3)).max() < 0.05  # the camera's axes
    rec.close()
