"""``python -m src.simulate motion.gyro_log=<file>``: a recorded gyroscope replayed as the camera's
rotation over a room textured with photographs (src/sim/trajectory.py GyroReplayTrajectory,
src/simulate.py read_gyro_log): the truth is the integrated log, the other keys still apply, and
bad logs or photographs fail before anything is written."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from src.formats.gcsv import gcsv_text
from src.sim import SimTruth, record_dataset
from src.simulate import read_gyro_log, simulate
from src.utils.errors import USER_ERROR_EXIT, UserError
from tests.conftest import ROOT, compose_config
from tests.sim.conftest import NOISE_FREE

RATE_HZ = 400.0


def _log(path: Path, seconds: float = 0.6, rate_hz: float = RATE_HZ) -> Path:
    """A ``.gcsv`` of a shaking hand (rad/s, Gyroflow's axes = the camera's here)."""
    t = np.arange(0.0, seconds, 1.0 / rate_hz)
    rng = np.random.default_rng(3)
    w = np.stack([np.sin(2 * np.pi * f * t + p) for f, p in rng.uniform(0.5, 4, (3, 2))], 1)
    w = 1.5 * w + rng.normal(0.0, 0.05, w.shape)  # peaks ~1.5 rad/s plus sensor noise
    ns = 10**9 + np.round(t * 1e9).astype(np.int64)
    path.write_text(
        gcsv_text(ns, w, np.tile([0.0, 0.0, 9.81], (len(w), 1)), None, orientation="XYZ")
    )
    return path


def _photo(path: Path, size: tuple[int, int] = (640, 560)) -> Path:
    rng = np.random.default_rng(1)
    img = cv2.GaussianBlur(rng.integers(0, 256, (size[1], size[0]), dtype=np.uint8), (5, 5), 1.5)
    cv2.imwrite(str(path), img)
    return path


def test_replayed_truth_is_the_integrated_log(tmp_path):
    log_path = _log(tmp_path / "hand.gcsv")
    log = read_gyro_log(log_path)
    photo = _photo(tmp_path / "wall.png")
    seq = record_dataset(
        tmp_path / "r", seqs=(1,), frames=40, raw_resolution=(160, 128), fmt="euroc",
        progress=False, fps=20.0, readout_s=0.02, photos=str(photo),
        motion={"gyro_log": str(log_path), "trans_speed_rms": 0.0}, replay=log, **NOISE_FREE,
    )[0]  # fmt: skip
    truth = SimTruth.load(seq)
    # as many frames as the log covers (0.6 s at 20 fps, a 20 ms readout): 12, not 40
    assert len(truth.frame_ns) == 12
    assert truth.meta["textures"] == ["wall.png"]
    assert (seq / "sim" / "textures" / "0.png").is_file()
    # the camera's rotation relative to the first sample, at every sample of the log
    t = truth.frame_ns[0] + (log.ns - log.ns[0])
    R = truth.T_world_cam("cam1", t)[:, :3, :3]
    rel = np.einsum("ji,njk->nik", R[0], R)
    w = np.asarray(log.gyro_cam)
    steps = Rotation.from_rotvec(0.5 * (w[1:] + w[:-1]) * np.diff(log.ns)[:, None] * 1e-9)
    want = [np.eye(3)]
    for s in steps:
        want.append(want[-1] @ s.as_matrix())
    assert np.abs(rel - np.stack(want)).max() < 1e-9
    # no translation; the noise-free IMU reads the log's (interval-mean) rate in its own axes
    assert np.ptp(truth.T_world_imu(t)[:, :3, 3], axis=0).max() < 1e-12
    mid = (t[:-1] + t[1:]) // 2
    R_imu_cam = truth.rig.cam1.T_cam_imu[:3, :3].T
    want_rate = 0.5 * (w[1:] + w[:-1]) @ R_imu_cam.T
    assert np.abs(truth.angular_velocity(mid) - want_rate).max() < 1e-12
    # the written IMU samples (EuRoC) are that rate where the camera moves
    imu = np.loadtxt(seq / "mav0" / "imu0" / "data.csv", delimiter=",", comments="#")
    inside = (imu[:, 0] > t[0]) & (imu[:, 0] < t[-1])
    assert (
        np.abs(imu[inside, 1:4] - truth.angular_velocity(imu[inside, 0].astype(np.int64))).max()
        < 1e-9
    )
    # the room is textured with the photograph: a rendered frame shows its texture
    image = cv2.imread(str(sorted((seq / "mav0" / "cam0" / "data").glob("*.png"))[3]), 0)
    assert image.std() > 10


def test_bad_replay_inputs_fail_before_writing(tmp_path):
    slow = _log(tmp_path / "slow.gcsv", seconds=2.0, rate_hz=30.0)  # 1.5 samples per frame
    photo = _photo(tmp_path / "wall.png")
    small = _photo(tmp_path / "small.png", (400, 300))
    out = tmp_path / "out"

    def run(log: Path, photos: Path) -> None:
        cfg = compose_config(
            "simulate",
            [f"out_dir={out}", "seqs=[1]", "frames=4", "raw_resolution=[160,128]",
             "progress=false", f"motion.gyro_log={log}", f"photos={photos}"],
            output_dir=tmp_path / "hydra",
        )  # fmt: skip
        simulate(cfg)

    with pytest.raises(UserError, match=r"slow\.gcsv: .* fewer than 2 per frame"):
        run(slow, photo)
    with pytest.raises(UserError, match=r"small\.png: 400 x 300 is too small"):
        run(_log(tmp_path / "ok.gcsv"), small)
    assert not out.exists()


@pytest.mark.slow
def test_a_bad_replay_log_is_one_error_line_on_the_command_line(tmp_path):
    slow = _log(tmp_path / "slow.gcsv", seconds=2.0, rate_hz=30.0)  # 1.5 samples per frame
    photo = _photo(tmp_path / "wall.png")
    out = tmp_path / "out"
    # the command line: one error line naming the file, exit 2, nothing written
    proc = subprocess.run(
        [sys.executable, "-m", "src.simulate", f"out_dir={out}", "seqs=[1]", "frames=4",
         "raw_resolution=[160,128]", f"motion.gyro_log={slow}", f"photos={photo}",
         f"hydra.run.dir={tmp_path / 'cli'}", "extras.print_config=false"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert proc.returncode == USER_ERROR_EXIT
    errors = [line for line in proc.stderr.splitlines() if line.startswith("error:")]
    assert len(errors) == 1 and "slow.gcsv" in errors[0] and "Traceback" not in proc.stderr
    assert not out.exists()


def test_a_log_retimed_sweeps_the_same_rotations_faster(tmp_path):
    log = read_gyro_log(_log(tmp_path / "hand.gcsv", seconds=0.6))
    fast = log.retimed(start_s=0.1, speed=4.0)
    keep = log.ns >= log.ns[0] + 10**8
    np.testing.assert_array_equal(fast.ns, np.round((log.ns[keep] - log.ns[keep][0]) / 4.0))
    np.testing.assert_allclose(fast.gyro_cam, 4.0 * log.gyro_cam[keep], rtol=0, atol=0)

    def swept(g) -> np.ndarray:  # the integrated rotation (trapezoid rates, as the replay)
        w = 0.5 * (g.gyro_cam[1:] + g.gyro_cam[:-1]) * np.diff(g.ns)[:, None] * 1e-9
        R = Rotation.identity()
        for r in Rotation.from_rotvec(w):
            R = R * r
        return R.as_rotvec()

    sub = type(log)(log.ns[keep], log.gyro_cam[keep], log.source)
    np.testing.assert_allclose(swept(fast), swept(sub), atol=1e-9)  # 4 x the rate, 1/4 the time
    assert log.retimed() is log and "from 0.1 s at 4x" in fast.source


@pytest.mark.parametrize(
    ("motion", "message"),
    [
        (
            {"gyro_log": "x.gcsv", "gyro_log_speed": 0},
            r"motion\.gyro_log_speed must be a number > 0",
        ),
        ({"gyro_log": "x.gcsv", "gyro_log_start_s": -1}, r"gyro_log_start_s must be a number"),
        ({"gyro_log_speed": 2.0}, r"gyro_log_speed need motion\.gyro_log, got \{'gyro_log_speed'"),
    ],
)
def test_replay_timing_keys_are_checked(motion, message):
    from src.sim.config import SimConfig

    with pytest.raises(ValueError, match=message):
        SimConfig.from_mapping({"motion": motion})
