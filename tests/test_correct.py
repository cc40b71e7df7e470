"""``python -m src.correct`` on tiny recordings of the simulator in each layout (TUM-RS ``dso/``,
EuRoC / ASL + Kalibr, WHU-style): readers, the gyro and network methods, resume, outputs, score
against the simulator's truth, and every bad input the issue lists.

Recordings are 160 x 128 raw, 4-6 frames of the handheld preset (seconds to record).
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml

from src.benchmarks.correct import random_checkpoints
from src.correct import correct
from src.data.recording import open_recording
from src.data.undistort import build_undistortion
from src.formats.kalibr import camera_from_camchain, read_camchain
from src.formats.recording import RecordingError, RsCamera, first_row_offset_s
from src.formats.sensor import TUM_READOUT_S, middle_row
from src.inference.outdir import OutDirError
from src.inference.score import SCORE_KEYS
from src.inference.stream import CorrectError
from src.models.checkpoints import CheckpointError, save_checkpoint
from src.odometry.dso_export import read_dso_camera
from src.sim import record_dataset
from tests.conftest import ROOT, compose_config
from tests.conftest import correct_run as run
from tests.evaluation.sim_data import NOISE_FREE_IMU

UNTRAINED = [{"loss": "pose", "epochs": 1, "lr": 1e-4}]  # phases of a never-trained module

RAW = (160, 128)


def _record(root: Path, fmt: str, frames: int = 4, seed: int = 11, **kw) -> Path:
    return record_dataset(
        root,
        seqs=(1,),
        frames=frames,
        seed=seed,
        raw_resolution=RAW,
        fmt=fmt,
        progress=False,
        **kw,
    )[0]


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("recordings")
    return {
        "euroc": _record(base / "euroc", "euroc", frames=6),
        "tumrs": _record(base / "tumrs", "tumrs"),
        "whu": _record(base / "whu", "whu"),
    }


@pytest.fixture
def euroc(recordings, tmp_path) -> Path:
    """A private copy of the EuRoC recording (tests that damage it)."""
    dst = tmp_path / "euroc_copy" / recordings["euroc"].name
    shutil.copytree(recordings["euroc"], dst)
    return dst


# ---------------------------------------------------------------------------------- readers
def test_each_layout_is_detected_and_read(recordings):
    for fmt, path in recordings.items():
        rec = open_recording(path)
        meta = json.loads((path / "sim" / "meta.json").read_text())
        assert rec.format == fmt and len(rec) == len(meta["frame_ns"])
        np.testing.assert_array_equal(rec.frame_ns, meta["frame_ns"])
        assert rec.camera.resolution == RAW and rec.camera.distortion_model == "equidistant"
        assert rec.camera.row_delay_s == pytest.approx(meta["row_delay_s"], rel=1e-12)
        assert rec.imu is not None and rec.imu.gyro.shape[1] == 3
        assert rec.truth == path / "sim" and all(p.is_file() for p in rec.images)
        assert rec.stamp_row == "first"
    # both simulated camchains carry the Kalibr row delay (the TUM-RS one in its cam1 block)
    assert "line_delay" in open_recording(recordings["euroc"]).camera.row_delay_source
    assert open_recording(recordings["tumrs"]).camera.row_delay_source == (
        "cam1.line_delay in camchain.yaml"
    )


def test_tumrs_camchain_without_readout_gets_the_sensor_default(recordings, tmp_path):
    """The real TUM-RS camchain states no readout: the sensor's 30.15 ms over the raw rows."""
    dst = tmp_path / recordings["tumrs"].name
    shutil.copytree(recordings["tumrs"], dst)
    chain = dst / "dso" / "camchain.yaml"
    doc = yaml.safe_load(chain.read_text())
    del doc["cam1"]["line_delay"]
    chain.write_text(yaml.safe_dump(doc))
    cam = open_recording(dst).camera
    assert "TUM-RS sensor" in cam.row_delay_source
    assert cam.row_delay_s == TUM_READOUT_S / (RAW[1] - 1)


def test_tumrs_export_without_gs_camera_and_mocap(recordings, tmp_path):
    dst = tmp_path / recordings["tumrs"].name
    shutil.copytree(recordings["tumrs"], dst)
    full = open_recording(dst)
    assert full.exposure_ms is not None and full.frames_source.name == "times.txt"
    shutil.rmtree(dst / "dso" / "cam0")  # cam0 images and times.txt
    (dst / "dso" / "gt_imu.csv").unlink()
    rec = open_recording(dst / "dso")
    assert rec.format == "tumrs" and rec.root == dst and rec.exposure_ms is None
    np.testing.assert_array_equal(rec.frame_ns, full.frame_ns)


def test_unknown_layout_and_missing_readout(tmp_path, euroc):
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError, match=r"unknown recording layout; looked for tumrs: dso/"):
        open_recording(tmp_path / "empty")
    chain = euroc / "camchain-imucam.yaml"
    doc = yaml.safe_load(chain.read_text())
    del doc["cam0"]["line_delay"]
    chain.write_text(yaml.safe_dump(doc))
    with pytest.raises(
        RecordingError, match=r"camchain-imucam\.yaml: no rolling-shutter row delay"
    ):
        open_recording(euroc)
    rec = open_recording(euroc, readout_s=0.03)
    assert rec.camera.row_delay_s == pytest.approx(0.03 / (RAW[1] - 1))
    doc["cam0"]["camera_model"] = "omni"
    chain.write_text(yaml.safe_dump(doc))
    with pytest.raises(RecordingError, match=r"cam0\.camera_model 'omni' is not supported"):
        open_recording(euroc, row_delay_s=1e-4)


def test_radtan_undistortion_matches_opencv_points():
    """Each output pixel reads the raw pixel its ray projects to (cv2.projectPoints, radtan)."""
    k = np.array([120.0, 118.0, 81.0, 62.0])
    coeffs = np.array([-0.28, 0.07, 2e-4, -1e-4])
    cam = RsCamera(k, "radtan", coeffs, (160, 128), np.eye(4), 0.0, 1e-4, Path("c.yaml"))
    und = build_undistortion(cam, (160, 128))
    v, u = np.mgrid[8:120:16, 8:152:16]
    fx, fy, cx, cy = und.intrinsics
    rays = np.stack([(u - cx) / fx, (v - cy) / fy, np.ones(u.shape)], -1).reshape(-1, 1, 3)
    K = np.array([[k[0], 0, k[2]], [0, k[1], k[3]], [0, 0, 1.0]])
    raw, _ = cv2.projectPoints(rays, np.zeros(3), np.zeros(3), K, coeffs)
    np.testing.assert_allclose(und.maps[v, u].reshape(-1, 2), raw.reshape(-1, 2), atol=2e-3)
    # the LUT: output rows of the raw row each pixel reads
    assert und.lut.min() >= 0 and und.lut.max() <= 127
    np.testing.assert_array_equal(und.lut[v, u], np.clip(np.rint(und.raw_row[v, u]), 0, 127))


def test_stamp_conventions():
    assert first_row_offset_s("first", 1e-4, 101) == 0.0
    assert first_row_offset_s("middle", 1e-4, 101) == pytest.approx(-5e-3)
    assert first_row_offset_s("middle", 1e-4, 100) == pytest.approx(-4.95e-3)  # a half row
    assert (middle_row(101), middle_row(100)) == (50.0, 49.5)
    assert first_row_offset_s("exposure_start", 1e-4, 101, 2.0) == pytest.approx(1e-3)
    with pytest.raises(RecordingError, match="stamp_row=exposure_start needs the exposure"):
        first_row_offset_s("exposure_start", 1e-4, 101)
    with pytest.raises(RecordingError, match=r"stamp_row must be one of \['first', 'middle', 'exp"):
        first_row_offset_s("last", 1e-4, 101)


# ------------------------------------------------------------------------------ gyro + score
@pytest.mark.parametrize("fmt", ["euroc", "tumrs", "whu"])
def test_gyro_correction_of_each_layout_scores_better(recordings, tmp_path, fmt):
    out = tmp_path / "out"
    s = run(tmp_path, [f"input={recordings[fmt]}", f"out_dir={out}", "method=gyro", "score=true"])
    n = len(open_recording(recordings[fmt]))
    assert s["frames_written"] == n and s["frames_skipped"] == [] and s["format"] == fmt
    score = s["score"]
    assert set(score) >= set(SCORE_KEYS)  # the keys the issue names
    assert score["psnr_corrected"] > score["psnr_input"] + 3.0
    assert score["ssim_corrected"] > score["ssim_input"]
    assert score["epe_corrected"] < 0.25 * score["epe_input"]
    assert len(s["frames"]) == n and all(f["psnr_corrected"] > f["psnr_input"] for f in s["frames"])
    saved = json.loads((out / "summary.json").read_text())
    assert saved["score"] == pytest.approx(score) and saved["method"] == "gyro"
    assert set(saved["fps"]) >= {"read", "undistort", "imu", "projection", "correction", "write"}
    frames = sorted((out / "frames").glob("*.png"))
    assert len(frames) == n and cv2.imread(str(frames[0]), 0).shape == (RAW[1], RAW[0])
    # camera.yaml is a Kalibr block of the output pinhole camera; times.txt one line per frame
    cam = camera_from_camchain(out / "camera.yaml", read_camchain(out / "camera.yaml"), "cam0")
    assert cam.distortion_model == "none" and cam.resolution == RAW and cam.row_delay_s is None
    np.testing.assert_allclose(cam.intrinsics, saved["camera"]["intrinsics"])
    times = [ln.split() for ln in (out / "times.txt").read_text().splitlines()[1:]]
    # fixed-width names (EuRoC's 19 digits): name order is time order
    assert [f"{int(t[0]):019d}.png" for t in times] == [p.name for p in frames]


def test_middle_reference_row(recordings, tmp_path):
    """ref_row=middle: frames stamped half a readout later, still as good against the truth at
    that time."""
    s = run(
        tmp_path,
        [
            f"input={recordings['tumrs']}",
            f"out_dir={tmp_path / 'o'}",
            "ref_row=middle",
            "score=true",
            "max_frames=2",
        ],
    )
    rec = open_recording(recordings["tumrs"])
    dt = s["timing"]["output_row_delay_s"]
    stamps = [int(p.stem) for p in sorted((tmp_path / "o" / "frames").glob("*.png"))]
    assert stamps == [int(t) + round((RAW[1] - 1) // 2 * dt * 1e9) for t in rec.frame_ns[:2]]
    assert s["score"]["psnr_corrected"] > s["score"]["psnr_input"] + 3.0


# ------------------------------------------------------------------------------------ resume
def test_resume_skips_written_frames_and_truth_is_never_read(euroc, tmp_path):
    out = tmp_path / "a"
    first = run(tmp_path, [f"input={euroc}", f"out_dir={out}"])
    frames = sorted((out / "frames").glob("*.png"))
    original = {p.name: p.read_bytes() for p in frames}
    frames[2].unlink()
    (out / "frames" / f".{frames[3].name}.tmp-99").write_bytes(b"half a png")  # interrupted
    again = run(tmp_path, [f"input={euroc}", f"out_dir={out}"])
    assert first["frames_written"] == 6
    assert again["frames_written"] == 1 and again["frames_resumed"] == 5
    assert {p.name: p.read_bytes() for p in (out / "frames").glob("*.png")} == original
    assert not list((out / "frames").glob(".*"))
    # the same frames, byte for byte, without the simulator's truth folder
    shutil.move(euroc / "sim", tmp_path / "sim_away")
    run(tmp_path, [f"input={euroc}", f"out_dir={tmp_path / 'b'}"])
    assert {p.name: p.read_bytes() for p in (tmp_path / "b" / "frames").glob("*.png")} == original
    with pytest.raises(RecordingError, match=r"holds no simulator truth"):
        run(tmp_path, [f"input={euroc}", f"out_dir={tmp_path / 'c'}", "score=true"])
    with pytest.raises(OutDirError, match=r"other settings: an option changed \(options\.ref_row;"):
        run(tmp_path, [f"input={euroc}", f"out_dir={out}", "ref_row=middle"])


def test_frames_without_imu_coverage_are_skipped(euroc, tmp_path):
    imu = euroc / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines()
    rec = open_recording(euroc)
    cut = int(rec.frame_ns[3])  # IMU ends inside the 4th frame's readout... well before the 5th
    kept = [ln for ln in lines if ln.startswith("#") or int(ln.split(",")[0]) < cut + 5_000_000]
    imu.write_text("\n".join(kept) + "\n")
    s = run(tmp_path, [f"input={euroc}", f"out_dir={tmp_path / 'o'}"])
    assert s["frames_written"] == 3
    assert [f["stamp_ns"] for f in s["frames_skipped"]] == [int(t) for t in rec.frame_ns[3:]]
    assert {f["reason"] for f in s["frames_skipped"]} == {"IMU does not cover the readout"}
    assert {f["cause"] for f in s["frames_skipped"]} == {"imu"} and s["status"] == "complete"


# -------------------------------------------------------------------------------- bad inputs
def _edit_line(path: Path, index: int, make) -> int:
    lines = path.read_text().splitlines()
    data = [i for i, ln in enumerate(lines) if not ln.startswith("#")]
    lines[data[index]] = make(lines, data[index])
    path.write_text("\n".join(lines) + "\n")
    return data[index] + 1  # 1-based line number


def test_bad_imu_and_frame_lists_name_file_and_line(euroc, tmp_path):
    imu = euroc / "mav0" / "imu0" / "data.csv"
    good = imu.read_text()
    line = _edit_line(imu, 10, lambda ls, i: ls[i - 2])  # a duplicate / unsorted timestamp
    with pytest.raises(RecordingError, match=rf"imu0/data\.csv:{line}: timestamp .* not after"):
        open_recording(euroc)
    imu.write_text(good)
    line = _edit_line(
        imu, 7, lambda ls, i: ",".join([ls[i].split(",")[0], "nan", *ls[i].split(",")[2:]])
    )
    with pytest.raises(RecordingError, match=rf"imu0/data\.csv:{line}: column 2 is not finite"):
        open_recording(euroc)
    imu.write_text(good)
    csv = euroc / "mav0" / "cam0" / "data.csv"
    line = _edit_line(csv, 2, lambda ls, i: ls[i - 1])
    with pytest.raises(RecordingError, match=rf"cam0/data\.csv:{line}: timestamp .* not after"):
        open_recording(euroc)


def test_image_size_differs_from_calibration(euroc, tmp_path):
    images = sorted((euroc / "mav0" / "cam0" / "data").glob("*.png"))
    good = images[0].read_bytes()
    cv2.imwrite(str(images[0]), np.zeros((64, 80), np.uint8))
    with pytest.raises(CorrectError, match=rf"{images[0].name}: image is 80x64, the calibration"):
        run(tmp_path, [f"input={euroc}", f"out_dir={tmp_path / 'o'}"])
    assert not list((tmp_path / "o").rglob("*.png"))  # refused before anything is written
    # a bad frame later in the run is skipped with its reason (tests/test_correct_faults.py)
    images[0].write_bytes(good)
    images[4].write_bytes(b"not a png")
    s = run(tmp_path, [f"input={euroc}", f"out_dir={tmp_path / 'o'}", "batch_size=1"])
    assert s["frames_written"] == 5 and len(list((tmp_path / "o" / "frames").glob("*.png"))) == 5
    assert [f["cause"] for f in s["frames_skipped"]] == ["image"]
    assert f"{images[4].name}: cannot be decoded" in s["frames_skipped"][0]["reason"]


def test_user_error_is_one_line_without_traceback(tmp_path, capfd):
    """The entry point's wrapper (``report_user_errors``): exit 2, one ``error:`` line."""
    from src.utils.errors import report_user_errors

    cfg = compose_config(
        "correct", [f"input={tmp_path}", f"out_dir={tmp_path / 'o'}"], output_dir=tmp_path / "h"
    )
    with pytest.raises(SystemExit) as exit_info:
        report_user_errors(correct)(cfg)
    assert exit_info.value.code == 2
    err = capfd.readouterr().err
    assert err.count("error:") == 1 and "unknown recording layout" in err
    assert "Traceback" not in err


@pytest.mark.slow
def test_cli_user_error_is_one_line_without_traceback(tmp_path):
    out = subprocess.run(
        [
            sys.executable,
            "-m",
            "src.correct",
            f"input={tmp_path}",
            f"out_dir={tmp_path / 'o'}",
            f"hydra.run.dir={tmp_path / 'h'}",
        ],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert out.returncode == 2, out.stderr[-2000:]
    lines = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert len(lines) == 1 and "unknown recording layout" in lines[0]
    assert "Traceback" not in out.stderr


# -------------------------------------------------------------------------- network methods
@pytest.fixture(scope="module")
def random_ckpts(tmp_path_factory, recordings) -> dict[str, Path]:
    """Random-weight checkpoints (ResNet-18) whose input camera is the gyro output camera."""
    und = build_undistortion(open_recording(recordings["euroc"]).camera, RAW)
    base = tmp_path_factory.mktemp("ckpts")
    return random_checkpoints(base, und.camera_spec(), "resnet18", velocity=True)


def test_network_and_smarsc_methods_run(recordings, random_ckpts, tmp_path):
    rec = recordings["euroc"]
    s = run(
        tmp_path,
        [
            f"input={rec}",
            f"out_dir={tmp_path / 'n'}",
            "method=network",
            f"pose_ckpt={random_ckpts['pose']}",
            f"depth_ckpt={random_ckpts['depth']}",
            "max_frames=2",
            "batch_size=2",
        ],
    )
    assert s["frames_written"] == 2 and s["labels"] == {"pose": "Full", "depth": "RsDepthNet"}
    assert s["camera"]["chosen_by"].startswith("the training camera of pose.ckpt")
    assert set(s["fps"]) >= {"depth_net", "pose_net", "projection", "correction", "total"}
    s = run(
        tmp_path,
        [
            f"input={rec}",
            f"out_dir={tmp_path / 's'}",
            "method=smarsc",
            f"pose_ckpt={random_ckpts['smarsc']}",
            f"depth_ckpt={random_ckpts['depth']}",
            "max_frames=1",
        ],
    )
    assert s["frames_written"] == 1 and s["labels"]["pose"] == "SMARSC"
    with pytest.raises(CorrectError, match=r"method=smarsc needs a VelocityNet checkpoint"):
        run(
            tmp_path,
            [
                f"input={rec}",
                f"out_dir={tmp_path / 'x'}",
                "method=smarsc",
                f"pose_ckpt={random_ckpts['pose']}",
                f"depth_ckpt={random_ckpts['depth']}",
            ],
        )
    with pytest.raises(CorrectError, match=r"VelocityNet \(SMARSC\) checkpoint: use method=smarsc"):
        run(
            tmp_path,
            [
                f"input={rec}",
                f"out_dir={tmp_path / 'x'}",
                "method=network",
                f"pose_ckpt={random_ckpts['smarsc']}",
                f"depth_ckpt={random_ckpts['depth']}",
            ],
        )
    with pytest.raises(CheckpointError, match=r"pose_ckpt=.*depth\.ckpt is a .*RsDepthLitModule"):
        run(
            tmp_path,
            [
                f"input={rec}",
                f"out_dir={tmp_path / 'x'}",
                "method=network",
                f"pose_ckpt={random_ckpts['depth']}",
                f"depth_ckpt={random_ckpts['depth']}",
            ],
        )


def test_checkpoint_sensors_the_recording_lacks(euroc, random_ckpts, tmp_path):
    shutil.rmtree(euroc / "mav0" / "imu0")
    with pytest.raises(
        CorrectError, match=r"sensors='full'\) needs IMU samples, and the recording has none"
    ):
        run(
            tmp_path,
            [
                f"input={euroc}",
                f"out_dir={tmp_path / 'o'}",
                "method=network",
                f"pose_ckpt={random_ckpts['pose']}",
                f"depth_ckpt={random_ckpts['depth']}",
            ],
        )
    with pytest.raises(CorrectError, match=r"method=gyro needs IMU samples"):
        run(tmp_path, [f"input={euroc}", f"out_dir={tmp_path / 'o'}"])
    # VelocityNet needs no IMU: it runs
    s = run(
        tmp_path,
        [
            f"input={euroc}",
            f"out_dir={tmp_path / 's'}",
            "method=smarsc",
            f"pose_ckpt={random_ckpts['smarsc']}",
            f"depth_ckpt={random_ckpts['depth']}",
            "max_frames=1",
        ],
    )
    assert s["frames_written"] == 1


# --------------------------------------------------------------------------- video, exports
def test_video_and_slam_exports(recordings, tmp_path):
    out = tmp_path / "o"
    s = run(
        tmp_path,
        [f"input={recordings['euroc']}", f"out_dir={out}", "video=true", "export=[euroc,dso]"],
    )
    cap = cv2.VideoCapture(str(out / "video.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 6
    assert int(cap.get(cv2.CAP_PROP_FRAME_WIDTH)) == 2 * RAW[0]
    cap.release()
    # the EuRoC export reads back as a (global-shutter, pinhole) EuRoC recording
    exported = open_recording(out / "euroc", row_delay_s=1e-9)
    src = open_recording(recordings["euroc"])
    assert exported.format == "euroc" and len(exported) == 6
    assert exported.camera.distortion_model == "none" and exported.camera.timeshift_cam_imu_s == 0
    np.testing.assert_allclose(exported.camera.intrinsics, s["camera"]["intrinsics"])
    np.testing.assert_array_equal(exported.imu.ns, src.imu.ns)  # shift 0 here
    assert (
        out / "euroc" / "mav0" / "cam0" / "data" / f"{exported.frame_ns[0]}.png"
    ).read_bytes() == (out / "frames" / f"{exported.frame_ns[0]:019d}.png").read_bytes()
    k, size, mode = read_dso_camera(out / "dso" / "camera.txt")
    np.testing.assert_allclose(k, s["camera"]["intrinsics"], rtol=1e-8)
    assert size == RAW and mode == "none" and len(list((out / "dso" / "images").glob("*.png"))) == 6
    # the DSO frames are the corrected PNG files themselves (linked, not encoded again)
    for i, t in enumerate(exported.frame_ns):
        dso_frame = out / "dso" / "images" / f"{i:05d}.png"
        assert dso_frame.read_bytes() == (out / "frames" / f"{t:019d}.png").read_bytes()


# ------------------------------------------------------------------------ time offset, prior
def test_camera_imu_time_offset_given_scores_better(tmp_path):
    """A recording whose IMU clock runs 5 ms ahead (camchain says 0): corrected with the offset
    given, the gyro correction is closer to the truth than with the offset ignored."""

    def offset_recording(folder: Path, known: bool) -> Path:
        imu = {**NOISE_FREE_IMU, "time_offset_s": 0.005, "time_offset_known": known}
        return _record(folder, "euroc", frames=4, seed=5, preset="fast", imu=imu)

    seq = offset_recording(tmp_path / "raw", known=False)
    assert open_recording(seq).camera.timeshift_cam_imu_s == 0.0
    common = [f"input={seq}", "score=true"]
    ignored = run(tmp_path, [*common, f"out_dir={tmp_path / 'ignored'}"])["score"]
    given = run(tmp_path, [*common, f"out_dir={tmp_path / 'given'}", "timeshift_cam_imu=0.005"])
    given = given["score"]
    assert given["epe_corrected"] < 0.9 * ignored["epe_corrected"]  # measured: 0.169 vs 0.204 px
    assert given["psnr_corrected"] > ignored["psnr_corrected"]
    # a camchain that states the offset gives the same frames as the override
    known = offset_recording(tmp_path / "raw_known", known=True)
    assert open_recording(known).camera.timeshift_cam_imu_s == 0.005
    stated = run(tmp_path, [f"input={known}", f"out_dir={tmp_path / 'stated'}"])
    assert [p.read_bytes() for p in sorted((tmp_path / "stated" / "frames").glob("*.png"))] == [
        p.read_bytes() for p in sorted((tmp_path / "given" / "frames").glob("*.png"))
    ]
    assert stated["timing"]["timeshift_cam_imu_s"] == 0.005


def test_untrained_gyro_prior_network_is_the_gyro_correction(recordings, tmp_path):
    """RsPoseNet(gyro_prior=True) starts as the gyro reference (zero residual and translation):
    through method=network (row_delay_s passed, constant depth) it gives method=gyro's frames."""
    from src.models.components.rsdepthnet import RsDepthNet
    from src.models.components.rsposenet import RsPoseNet
    from src.models.depth_module import RsDepthLitModule
    from src.models.pose_module import RsPoseLitModule

    rec = recordings["euroc"]
    und = build_undistortion(open_recording(rec).camera, RAW)
    cam = und.camera_spec()
    pose = RsPoseLitModule(RsPoseNet("resnet18", None, "full", gyro_prior=True), UNTRAINED)
    depth = RsDepthLitModule(RsDepthNet())
    with torch.no_grad():  # a depth network that says 2 m everywhere
        last = depth.net.levels[-1].pred[0]
        last.weight.zero_()
        last.bias.fill_(2.0)
    ckpts = {
        k: save_checkpoint(tmp_path / f"{k}.ckpt", m, cam)
        for k, m in (("pose", pose), ("depth", depth))
    }
    net = run(
        tmp_path,
        [
            f"input={rec}",
            f"out_dir={tmp_path / 'net'}",
            "method=network",
            f"pose_ckpt={ckpts['pose']}",
            f"depth_ckpt={ckpts['depth']}",
            "score=true",
        ],
    )
    assert net["score"]["psnr_corrected"] > net["score"]["psnr_input"] + 3.0
    gyro = run(tmp_path, [f"input={rec}", f"out_dir={tmp_path / 'gyro'}", "score=true"])
    assert net["labels"]["pose"] == "Gyro prior"
    assert gyro["camera"]["intrinsics"] == cam["intrinsics"]
    # the same flow (method=gyro's forward flow, scored against the truth) ...
    for a, b in zip(net["frames"], gyro["frames"], strict=True):
        assert a["out_ns"] == b["out_ns"]
        assert a["epe_corrected"] == pytest.approx(b["epe_corrected"], abs=2e-3)
    # ... and the same frames up to the resampling: method=gyro remaps the raw image once
    # (src.inference.gyro_remap), the network path warps the undistorted image
    assert gyro["score"]["psnr_corrected"] > net["score"]["psnr_corrected"] - 0.5
    for a, b in zip(
        sorted((tmp_path / "net" / "frames").glob("*.png")),
        sorted((tmp_path / "gyro" / "frames").glob("*.png")),
        strict=True,
    ):
        assert a.name == b.name
        diff = np.abs(cv2.imread(str(a), 0).astype(int) - cv2.imread(str(b), 0).astype(int))
        assert np.median(diff) <= 2


# ------------------------------------------------------- many recordings, one command (issue 27)
@pytest.mark.slow
def test_multirun_with_submitit_local_corrects_each_recording_in_its_own_folder(tmp_path):
    """Three simulated recordings and one that does not exist, one job each, run in parallel by
    submitit's local executor (real processes): three corrected folders, each with its summary,
    and a sweep summary listing every recording's status."""
    recs = [record_dataset(tmp_path / f"r{i}", seqs=(1,), frames=3, seed=i, raw_resolution=RAW,
                           fmt="euroc", progress=False)[0] for i in range(3)]  # fmt: skip
    for i, r in enumerate(recs):
        r = r.rename(r.with_name(f"walk{i}"))
        recs[i] = r
    inputs = [*map(str, recs), str(tmp_path / "missing")]
    out = tmp_path / "out"
    proc = subprocess.run(
        [sys.executable, "-m", "src.correct", "--multirun", "hydra/launcher=submitit_local",
         f"hydra.sweep.dir={tmp_path / 'sweep'}", "hydra.launcher.timeout_min=10",
         f"input={','.join(inputs)}", f"out_dir={out}", "progress=false"],
        cwd=ROOT, capture_output=True, text=True, timeout=900,
    )  # fmt: skip
    assert proc.returncode != 0  # the missing recording's job failed, the sweep reports it
    for i, r in enumerate(recs):
        s = json.loads((out / f"walk{i}" / "summary.json").read_text())
        assert s["status"] == "complete" and s["frames_written"] == 3 and s["input"] == str(r)
    sweep = json.loads((out / "sweep_summary.json").read_text())
    assert sweep == json.loads((tmp_path / "sweep" / "sweep_summary.json").read_text())
    assert sweep["recordings"] == 4 and sweep["counts"] == {"complete": 3, "refused": 1}
    by_input = {j["input"]: j for j in sweep["jobs"]}
    assert by_input[inputs[3]]["error"] == f"input={inputs[3]}: not found"
    assert [by_input[str(r)]["out_dir"] for r in recs] == [str(out / f"walk{i}") for i in range(3)]


# ------------------------------------------------------------------ colour in, colour out (27)
def _colour_copy(euroc: Path, dst: Path, channel: int | None = None, plain: bool = False) -> Path:
    """A copy of ``euroc`` whose frames are colour PNGs (three different functions of the grey
    image; ``plain``: the grey image in each channel), or, with ``channel``, grey PNGs of that
    one channel."""
    shutil.copytree(euroc, dst)
    for png in sorted((dst / "mav0" / "cam0" / "data").glob("*.png")):
        g = cv2.imread(str(png), cv2.IMREAD_GRAYSCALE).astype(np.int32)
        bgr = np.stack([g, g, g] if plain else [g, 255 - g, (g * 3) % 256], -1).astype(np.uint8)
        cv2.imwrite(str(png), bgr if channel is None else bgr[:, :, channel])
    return dst


def test_colour_recording_is_corrected_channel_by_channel(euroc, tmp_path):
    """method=gyro warps every channel: each channel of the colour run's frames is the grey
    run's frame of that channel alone; the video and a bag export carry the colour."""
    from src.data.video.frames import VideoFrames, index_video

    colour = _colour_copy(euroc, tmp_path / "colour")
    s = run(tmp_path, [f"input={colour}", f"out_dir={tmp_path / 'c'}", "export=[video,mcap]"])
    assert s["status"] == "complete" and s["channels"] == 3
    out = {p.name: cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
           for p in sorted((tmp_path / "c" / "frames").glob("*.png"))}  # fmt: skip
    assert len(out) == s["frames_written"] and all(im.shape == (RAW[1], RAW[0], 3)
                                                   for im in out.values())  # fmt: skip
    for ch in range(3):
        grey = _colour_copy(euroc, tmp_path / f"g{ch}", ch)
        g = run(tmp_path, [f"input={grey}", f"out_dir={tmp_path / f'o{ch}'}", "check=off"])
        assert g["channels"] == 1
        for name, image in out.items():
            mono = cv2.imread(str(tmp_path / f"o{ch}" / "frames" / name), cv2.IMREAD_UNCHANGED)
            assert mono.ndim == 2
            np.testing.assert_array_equal(image[:, :, ch], mono)
    video = VideoFrames(index_video(s["outputs"]["video"]))
    assert video.channels == 3
    first = video.read_colour(0)
    video.close()
    ref = next(iter(out.values()))[: first.shape[0], : first.shape[1]]
    # the luma as coded (yuv420p halves the chroma's resolution), and colour, not grey
    luma = [cv2.cvtColor(im, cv2.COLOR_BGR2GRAY).astype(np.float64) for im in (first, ref)]
    assert 10 * np.log10(255.0**2 / np.mean((luma[0] - luma[1]) ** 2)) > 35.0
    assert np.abs(first[..., 0].astype(int) - first[..., 1]).mean() > 30
    assert Path(s["outputs"]["mcap"]).exists()  # its images bgr8 (test_correct_bags.py)


def test_networks_see_grey_and_their_flow_warps_every_channel(euroc, random_ckpts, tmp_path):
    # the grey image in each of three channels: the networks' grey input is the grey
    # recording's, so each channel warped by their flow is the grey run's frame
    colour = _colour_copy(euroc, tmp_path / "colour", plain=True)
    nets = [f"pose_ckpt={random_ckpts['pose']}", f"depth_ckpt={random_ckpts['depth']}",
            "method=network", "max_frames=2", "check=off"]  # fmt: skip
    s = run(tmp_path, [f"input={colour}", f"out_dir={tmp_path / 'c'}", *nets])
    assert s["channels"] == 3
    grey = run(tmp_path, [f"input={euroc}", f"out_dir={tmp_path / 'g'}", *nets])
    for p in sorted((tmp_path / "c" / "frames").glob("*.png")):
        image = cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        assert image.shape == (RAW[1], RAW[0], 3)
        mono = cv2.imread(str(tmp_path / "g" / "frames" / p.name), cv2.IMREAD_UNCHANGED)
        for ch in range(3):
            np.testing.assert_array_equal(image[:, :, ch], mono)
    assert grey["channels"] == 1


def test_a_multirun_glob_input_becomes_one_job_per_recording(tmp_path):
    """--multirun input='<glob>': the comma list of the matches (name order) before Hydra reads
    the command line; a single run, a list, a glob matching nothing or a path Hydra's grammar
    would misread stay as given (the job refuses them with the command to run)."""
    from src.inference.sweep import multirun_inputs

    for name in ("rec_b", "rec_a", "rec c", "other"):
        (tmp_path / name).mkdir()
    argv = ["correct.py", "--multirun", f"input={tmp_path}/rec_?", "out_dir=x"]
    assert multirun_inputs(argv) == [
        "correct.py", "--multirun", f"input={tmp_path}/rec_a,{tmp_path}/rec_b", "out_dir=x"
    ]  # fmt: skip
    assert multirun_inputs(["correct.py", f"input={tmp_path}/rec_?"])[1].endswith("rec_?")
    for kept in (f"input={tmp_path}/none*", f"input={tmp_path}/rec*", "input=a,b*"):
        assert multirun_inputs(["correct.py", "-m", kept]) == ["correct.py", "-m", kept]
