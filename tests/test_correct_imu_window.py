"""``python -m src.correct method=network`` (and ``src.export``) with an ImuWindowPoseNet
checkpoint: the IMU window around each frame read from the recording, frames whose window the IMU
does not cover skipped, and the bad inputs of issue 29 (no accelerometer, a checkpoint of another
kind, a truncated weights file).

The checkpoints are freshly built modules saved as a Lightning checkpoint is
(``src.models.checkpoints.save_checkpoint``: weights, hyper-parameters, model spec with the
input camera); the recording is a tiny simulated EuRoC one (160 x 128, 8 frames at 20 Hz, the
IMU at 200 Hz from 0.5 s before the first frame to 0.5 s after the last readout).
"""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import torch

from src.correct import correct
from src.data.recording import open_recording
from src.data.undistort import build_undistortion
from src.inference.backends import Network
from src.inference.stream import CorrectError
from src.models.checkpoints import CheckpointError, save_checkpoint
from src.models.components.fastnet import FastDepthNet
from src.models.components.imu_window_posenet import ImuWindowPoseNet
from src.models.components.rsdepthnet import RsDepthNet
from src.models.depth_module import RsDepthLitModule
from src.models.pose_module import RsPoseLitModule
from src.sim import record_dataset
from src.sim.truth import SimTruth
from src.utils.errors import report_user_errors
from tests.conftest import compose_config
from tests.conftest import correct_run as run

RAW = (160, 128)
FRAMES = 8
PHASES = [{"loss": "pose", "epochs": 1, "lr": 1e-3}]


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("imu_window_rec")
    return record_dataset(
        base, seqs=(1,), frames=FRAMES, seed=11, raw_resolution=RAW, fmt="euroc", progress=False
    )[0]


def _window_module(past_s: float, future_s: float, zero: bool = False) -> RsPoseLitModule:
    """A fresh ImuWindowPoseNet (100 Hz window, 4 knots); ``zero``: no translation at all (the
    learned weights 0, no lever arm), i.e. gyro integration."""
    torch.manual_seed(0)
    net = ImuWindowPoseNet(past_s, future_s, 100.0, knots=4, lever_arm=not zero)
    if zero:
        with torch.no_grad():
            net.weights.zero_()
    return RsPoseLitModule(net, PHASES)


@pytest.fixture(scope="module")
def ckpts(tmp_path_factory, recording) -> dict[str, Path]:
    """Checkpoints whose input camera is the gyro correction's output camera at the raw size."""
    cam = build_undistortion(open_recording(recording).camera, RAW).camera_spec()
    base = tmp_path_factory.mktemp("imu_window_ckpts")
    torch.manual_seed(0)
    modules = {
        "offline": _window_module(0.3, 0.3),
        "causal": _window_module(0.3, 0.0),
        "long_past": _window_module(0.7, 0.0),  # the first frames' windows start before the IMU
        "zero": _window_module(0.3, 0.3, zero=True),
        "depth": RsDepthLitModule(RsDepthNet()),
        "fast_depth": RsDepthLitModule(FastDepthNet(width=4)),
    }
    return {k: save_checkpoint(base / f"{k}.ckpt", m, cam) for k, m in modules.items()}


def _args(rec: Path, out: Path, pose: Path, depth: Path, *more: str, check: str = "off") -> list:
    return [f"input={rec}", f"out_dir={out}", "method=network", f"pose_ckpt={pose}",
            f"depth_ckpt={depth}", f"check={check}", *more]  # fmt: skip


def _imu_csv(rec: Path) -> tuple[np.ndarray, np.ndarray]:
    """The recording's IMU file read directly: ``(ns (M,), (M, 6) gyro + accelerometer)``."""
    table = np.loadtxt(rec / "mav0" / "imu0" / "data.csv", delimiter=",", comments="#")
    return table[:, 0].astype(np.int64), table[:, 1:7]


# ---------------------------------------------------------------------- the window's alignment
@pytest.mark.parametrize("kind", ["offline", "causal"])
def test_window_is_the_imu_around_each_frames_row_times(recording, ckpts, tmp_path, monkeypatch,
                                                        kind):  # fmt: skip
    """The window the pose network receives for each frame equals the recording's IMU samples
    (its data.csv, read here with numpy) interpolated at the frame's first-row time (the
    simulator's truth: ``SimTruth.row_tau``) plus the window's offsets, rotated into the camera by
    the rig's ``T_cam_imu``, in float64; its offset-0 sample is the row IMU of row 0."""
    received: list[tuple[torch.Tensor, torch.Tensor]] = []
    call = Network.__call__

    def spy(self, image, imu=None, row_delay_s=None, imu_window=None, intrinsics=None):
        if self.kind == "pose":
            received.append((imu_window.clone(), imu.clone()))
        return call(self, image, imu, row_delay_s, imu_window, intrinsics)

    monkeypatch.setattr(Network, "__call__", spy)
    s = run(tmp_path, _args(recording, tmp_path / kind, ckpts[kind], ckpts["depth"],
                            "batch_size=3"))  # fmt: skip
    assert s["frames_written"] == FRAMES and not s["frames_skipped"]
    assert s["imu_window"] == {"past_s": 0.3, "future_s": 0.3 if kind == "offline" else 0.0,
                               "rate_hz": 100.0, "samples": 61 if kind == "offline" else 31,
                               "causal": kind == "causal", "lever_arm": False}  # fmt: skip
    windows = torch.cat([w for w, _ in received]).numpy()
    row_imu = torch.cat([r for _, r in received]).numpy()
    assert windows.dtype == np.float64 and windows.shape[0] == FRAMES

    # the independent computation: truth row times, the file's samples, np.interp, T_cam_imu
    truth = SimTruth.load(recording)
    ns, samples = _imu_csv(recording)
    t_imu = (ns - truth.trajectory.t0_ns) * 1e-9  # the sim's IMU clock = its camera clock
    R = truth.rig.cam1.T_cam_imu[:3, :3]  # the EuRoC cam0 is the simulator's RS camera
    past, future = 0.3, 0.3 if kind == "offline" else 0.0
    offsets = np.arange(-round(past * 100), round(future * 100) + 1) / 100.0
    for i, frame_ns in enumerate(truth.frame_ns):
        row0 = float(truth.row_tau(int(frame_ns))[0])
        times = row0 + offsets
        assert t_imu[0] <= times[0] and times[-1] <= t_imu[-1]
        raw = np.stack([np.interp(times, t_imu, samples[:, c]) for c in range(6)], -1)
        expected = np.concatenate([raw[:, :3] @ R.T, raw[:, 3:] @ R.T], -1)
        np.testing.assert_allclose(windows[i, :, :6], expected, rtol=0, atol=1e-9)
        np.testing.assert_array_equal(windows[i, :, 6], 1.0)
        zero = int(np.argmin(np.abs(offsets)))
        np.testing.assert_allclose(windows[i, zero, :6], row_imu[i, 0], rtol=0, atol=1e-5)
    # a window shifted by one IMU sample (5 ms) would differ by far more than the tolerance
    assert np.abs(windows[1:, :, :6] - windows[:-1, :, :6]).max() > 1e-2


# --------------------------------------------------------------------------------- end to end
def test_end_to_end_with_score_and_the_gyro_limit(recording, ckpts, tmp_path):
    """A run scored against the simulator's truth (EPE reported); the window model without a
    translation (weights 0, no lever arm) corrects exactly as method=gyro does."""
    s = run(tmp_path, _args(recording, tmp_path / "o", ckpts["offline"], ckpts["fast_depth"],
                            "score=true", check="on"))  # fmt: skip
    assert s["status"] == "complete" and s["frames_written"] == FRAMES
    assert s["check"] is not None  # the plausibility check of the gyro ran first
    assert s["labels"] == {"pose": "IMU window", "depth": "FastDepthNet"}
    score = s["score"]
    assert score["frames"] == FRAMES
    assert np.isfinite(score["epe_input"]) and np.isfinite(score["epe_corrected"])
    assert "imu" in s["fps"] and "pose_net" in s["fps"]
    zero = run(tmp_path, _args(recording, tmp_path / "z", ckpts["zero"], ckpts["fast_depth"],
                               "score=true"))  # fmt: skip
    gyro = run(tmp_path, [f"input={recording}", f"out_dir={tmp_path / 'g'}", "score=true",
                          "check=off"])  # fmt: skip
    assert zero["score"]["epe_corrected"] < zero["score"]["epe_input"]
    for a, b in zip(zero["frames"], gyro["frames"], strict=True):
        assert a["out_ns"] == b["out_ns"]
        assert a["epe_corrected"] == pytest.approx(b["epe_corrected"], abs=2e-3)
    # the learned translation changes the correction (the window reaches the network)
    assert score["epe_corrected"] != pytest.approx(zero["score"]["epe_corrected"], abs=1e-6)


def test_exported_window_network_corrects_as_the_checkpoint(recording, ckpts, tmp_path):
    """src.export writes the window network (inputs image, imu, row_delay_s, imu_window) to ONNX and
    TorchScript; backend=onnx / torchscript correct the same frames as the checkpoint."""
    from omegaconf import OmegaConf

    from src.inference.model_export import run_export

    ref = run(tmp_path, _args(recording, tmp_path / "t", ckpts["causal"], ckpts["fast_depth"],
                              "score=true", "max_frames=3"))  # fmt: skip
    for fmt, suffix in (("onnx", ".onnx"), ("torchscript", ".pt")):
        out = tmp_path / f"causal{suffix}"
        res = run_export(OmegaConf.create({"ckpt": str(ckpts["causal"]), "format": fmt,
                                           "out": str(out)}))  # fmt: skip
        assert res["inputs"] == ["image", "imu", "row_delay_s", "imu_window"]
        assert res["max_abs_diff"] < 1e-5
        s = run(tmp_path, _args(recording, tmp_path / fmt, out, ckpts["fast_depth"],
                                "score=true", "max_frames=3"))  # fmt: skip
        assert s["backend"] == fmt and s["imu_window"]["causal"] is True
        for a, b in zip(s["frames"], ref["frames"], strict=True):
            assert a["epe_corrected"] == pytest.approx(b["epe_corrected"], abs=1e-3)


# ---------------------------------------------------------------------------- skipped frames
def test_frames_whose_window_the_imu_does_not_cover_are_skipped(recording, ckpts, tmp_path):
    """A causal 0.7 s window: the frames whose first row is less than 0.7 s after the first IMU
    sample (0.5 s before the first frame) are skipped with that reason, the others corrected."""
    s = run(tmp_path, _args(recording, tmp_path / "o", ckpts["long_past"], ckpts["fast_depth"]))
    truth = SimTruth.load(recording)
    ns, _ = _imu_csv(recording)
    t_imu0 = (ns[0] - truth.trajectory.t0_ns) * 1e-9
    row0 = np.array([float(truth.row_tau(int(f))[0]) for f in truth.frame_ns])
    uncovered = row0 - 0.7 < t_imu0
    assert 0 < uncovered.sum() < FRAMES
    skipped = s["frames_skipped"]
    assert len(skipped) == uncovered.sum() and s["frames_written"] == FRAMES - uncovered.sum()
    assert {f["cause"] for f in skipped} == {"imu_window"}
    assert all(
        f["reason"] == "IMU does not cover the pose network's IMU window (-0.700 .. +0.000 s "
        "around the frame's first row)"
        for f in skipped
    )
    stamps = open_recording(recording).frame_ns
    assert [f["stamp_ns"] for f in skipped] == stamps[uncovered].tolist()


def test_causal_window_exports_a_rosbag_with_every_frame_it_corrects(ckpts, tmp_path):
    """A ROS 1 bag in, export=rosbag out: the causal window reads no IMU after the frame, so
    with the bag's 0.5 s of IMU before the first frame every frame is corrected; the bag's
    corrected topic holds each of them, at the input's frame rate."""
    from rosbags.highlevel import AnyReader

    rec = record_dataset(tmp_path / "bag", seqs=(1,), frames=FRAMES, seed=11, raw_resolution=RAW,
                         fmt="rosbag1", progress=False)[0]  # fmt: skip
    s = run(tmp_path, _args(rec, tmp_path / "o", ckpts["causal"], ckpts["fast_depth"],
                            "export=rosbag"))  # fmt: skip
    assert s["frames_written"] == FRAMES and s["imu_window"]["causal"] is True
    with AnyReader([Path(s["outputs"]["rosbag"])]) as r:
        conns = [c for c in r.connections if c.topic.endswith("rs_corrected")]
        stamps = [t for _, t, _ in r.messages(connections=conns)]
    assert len(stamps) == FRAMES
    np.testing.assert_allclose(np.diff(stamps), 1e9 / 20.0, rtol=1e-6)


# ------------------------------------------------------------------------------- bad inputs
def _one_error(tmp_path: Path, overrides: list[str], capfd) -> str:
    """The command's one ``error:`` line (exit code 2, no traceback, no out_dir written)."""
    cfg = compose_config("correct", ["progress=false", *overrides], output_dir=tmp_path / "h")
    with pytest.raises(SystemExit) as exit_info:
        report_user_errors(correct)(cfg)
    assert exit_info.value.code == 2
    err = capfd.readouterr().err
    lines = [line for line in err.splitlines() if "error:" in line]
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_recording_without_accelerometer_is_refused(recording, ckpts, tmp_path, capfd):
    from tests.test_input_layer import _described

    # a description file with a gyroscope only (the IMU's accelerometer: zeros, flagged)
    gyro_only = _described(recording, tmp_path / "phone")
    assert not open_recording(gyro_only).imu.has_accelerometer
    out = tmp_path / "o"
    line = _one_error(tmp_path, _args(gyro_only, out, ckpts["offline"], ckpts["depth"]), capfd)
    assert "gyro.csv: the recording's IMU has a gyroscope only (no accelerometer)" in line
    assert "ImuWindowPoseNet" in line and "method=gyro" in line
    assert not out.exists()
    # an accelerometer that reads zeros everywhere is none either
    zeros = tmp_path / "zeros" / recording.name
    shutil.copytree(recording, zeros)
    csv = zeros / "mav0" / "imu0" / "data.csv"
    head, *rows = csv.read_text().splitlines()
    rows = [",".join([*r.split(",")[:4], "0", "0", "0"]) for r in rows]
    csv.write_text("\n".join([head, *rows]) + "\n")
    line = _one_error(tmp_path, _args(zeros, out, ckpts["offline"], ckpts["depth"]), capfd)
    assert "data.csv: the recording's IMU has accelerometer values that are all zero" in line
    # method=gyro needs no accelerometer
    s = run(tmp_path, [f"input={gyro_only}", f"out_dir={tmp_path / 'g'}", "check=off",
                       "max_frames=1"])  # fmt: skip
    assert s["frames_written"] == 1


def test_checkpoint_of_another_kind_is_refused(recording, ckpts, tmp_path, capfd):
    out = tmp_path / "o"
    line = _one_error(tmp_path, _args(recording, out, ckpts["depth"], ckpts["depth"]), capfd)
    assert f"pose_ckpt={ckpts['depth']} is a src.models.depth_module.RsDepthLitModule" in line
    line = _one_error(tmp_path, _args(recording, out, ckpts["offline"], ckpts["offline"]), capfd)
    assert f"depth_ckpt={ckpts['offline']} is a src.models.pose_module.RsPoseLitModule" in line
    assert "give it as pose_ckpt=" in line
    # a Lightning checkpoint of a class that is neither
    data = torch.load(ckpts["depth"], weights_only=True)
    data["hyper_parameters"]["model_spec"]["module"] = "torch.nn.Identity"
    other = tmp_path / "other.ckpt"
    torch.save(data, other)
    line = _one_error(tmp_path, _args(recording, out, other, ckpts["depth"]), capfd)
    assert f"pose_ckpt={other} is a torch.nn.Identity checkpoint" in line
    assert not out.exists()


@pytest.mark.parametrize("which", ["pose", "depth"])
def test_truncated_weights_file_is_refused(recording, ckpts, tmp_path, capfd, which):
    good = ckpts["offline" if which == "pose" else "depth"]
    cut = tmp_path / f"cut_{which}.ckpt"
    data = good.read_bytes()
    cut.write_bytes(data[: len(data) * 2 // 3])
    pose, depth = (cut, ckpts["depth"]) if which == "pose" else (ckpts["offline"], cut)
    out = tmp_path / "o"
    line = _one_error(tmp_path, _args(recording, out, pose, depth), capfd)
    assert f"{which}_ckpt={cut}: truncated or damaged ({cut.stat().st_size} bytes" in line
    assert not out.exists()
    with pytest.raises(CheckpointError, match=r"truncated or damaged"):
        from omegaconf import OmegaConf

        from src.inference.model_export import run_export

        run_export(OmegaConf.create({"ckpt": str(cut), "format": "onnx"}))


def test_no_imu_at_all_is_refused(recording, ckpts, tmp_path):
    rec = tmp_path / "noimu" / recording.name
    shutil.copytree(recording, rec)
    shutil.rmtree(rec / "mav0" / "imu0")
    with pytest.raises(CorrectError, match=r"needs IMU samples, and the recording has none"):
        run(tmp_path, _args(rec, tmp_path / "o", ckpts["offline"], ckpts["depth"]))


# ------------------------------------------------------------------------------------ src.eval
def test_eval_feeds_the_window_from_the_raw_recording(tmp_path):
    """src.eval on a processed sequence: the window cut from its raw recording (raw_dir=) by
    training's function; without a translation the model's EPE is the gyro reference's, with one
    it differs; without raw_dir the eval says what to give."""
    from src.eval import evaluate
    from src.evaluation.runner import EvalError
    from src.models.spec import input_camera_of
    from tests.evaluation.sim_data import simulated_sequence

    seq = simulated_sequence(tmp_path / "sim", frames=8, seq=2)
    cam = input_camera_of([seq])
    ckpt = {k: save_checkpoint(tmp_path / f"{k}.ckpt", _window_module(0.3, 0.3, zero=k == "zero"),
                               cam) for k in ("zero", "learned")}  # fmt: skip

    def eval_(pose: Path, *more: str) -> dict:
        cfg = compose_config(
            "eval",
            ["data=tumrs", f"data.root={seq.root.parent}", "data.test_seqs=[2]",
             "data.num_workers=0", f"pose_ckpt={pose}", "depth=gt", "references=[gyro]",
             "odometry.enabled=false", "batch_size=3", "save_images=none", *more],
            output_dir=tmp_path / "eval" / pose.stem,
        )  # fmt: skip
        return evaluate(cfg)[0]

    raw = f"raw_dir={tmp_path / 'sim' / 'raw'}"
    zero = eval_(ckpt["zero"], raw)
    assert zero["test/seq02/epe"] == pytest.approx(zero["test/seq02/gyro/epe"], abs=1e-5)
    learned = eval_(ckpt["learned"], raw)
    assert np.isfinite(learned["test/seq02/epe"])
    assert learned["test/seq02/epe"] != pytest.approx(learned["test/seq02/gyro/epe"], abs=1e-5)
    text = (tmp_path / "eval" / "learned" / "results.md").read_text()
    assert "ImuWindowPoseNet" in text
    with pytest.raises(EvalError, match=r"read\(s\) the IMU around each frame.*give raw_dir="):
        eval_(ckpt["learned"])


def test_bag_imu_saying_it_has_no_accelerometer_is_flagged(tmp_path):
    """sensor_msgs/Imu: ``linear_acceleration_covariance[0] = -1`` says "no accelerometer"; a
    topic whose every message says so reads as an IMU without one."""
    from rosbags.highlevel import AnyReader

    from src.data.rosbag.reader import _read_imu
    from src.formats.rosbag import IMU, BagWriter, imu_msg

    for none in (False, True):
        path = tmp_path / f"imu_{none}.bag"
        with BagWriter(path, "rosbag1") as w:
            c = w.connection("/imu", IMU)
            for i in range(3):
                t = 10**9 + i * 5_000_000
                msg = imu_msg(w.ts, "rosbag1", t, (0, 0, 0), (0, 0, 0 if none else 9.8), "imu", i)
                if none:
                    msg.linear_acceleration_covariance[0] = -1.0
                w.write(c, t, msg, IMU)
        with AnyReader([path]) as r:
            assert _read_imu(path, r, "/imu").has_accelerometer is not none
