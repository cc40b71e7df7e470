"""``python -m src.correct`` under faults (issue 22): a resume that never keeps a stale frame, a
score the calibration cannot fool, per-frame failures, IMU gaps, one run per out_dir, the
out_dir checks, the options' one home.

Recordings: the simulator's EuRoC layout at 160 x 128, 4-6 frames (seconds to record).
"""

from __future__ import annotations

import json
import logging
import os
import shutil
import signal
import subprocess
import sys
import time
from dataclasses import asdict, fields
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch
import yaml

from src.benchmarks.correct import random_checkpoints
from src.calibration.timing import TimingError
from src.data.recording import open_recording
from src.data.undistort import build_undistortion
from src.formats.recording import RecordingError
from src.inference.outdir import LOCK_FILE, SETTINGS_FILE, OutDirError, OutDirLock
from src.inference.plausibility import PlausibilityError
from src.inference.run import default_threads
from src.inference.stream import CorrectError, CorrectOptions, FrameError
from src.sim import record_dataset
from tests.conftest import ROOT, compose_config
from tests.conftest import correct_run as run

RAW = (160, 128)


@pytest.fixture(scope="module")
def recording(tmp_path_factory) -> Path:
    base = tmp_path_factory.mktemp("faults")
    return record_dataset(base, seqs=(1,), frames=6, seed=11, raw_resolution=RAW, fmt="euroc",
                          progress=False)[0]  # fmt: skip


@pytest.fixture
def seq(recording, tmp_path) -> Path:
    """A private copy of the recording (tests that change it; copytree keeps the mtimes)."""
    dst = tmp_path / "rec" / recording.name
    shutil.copytree(recording, dst)
    return dst


def frames(out: Path) -> dict[str, bytes]:
    return {p.name: p.read_bytes() for p in sorted((out / "frames").glob("*.png"))}


def edit_chain(seq: Path, change) -> None:
    chain = seq / "camchain-imucam.yaml"
    doc = yaml.safe_load(chain.read_text())
    change(doc["cam0"])
    chain.write_text(yaml.safe_dump(doc))


def _rotated(T: list, deg: float) -> list:
    a = np.deg2rad(deg)
    R = np.eye(4)
    R[:2, :2] = [[np.cos(a), -np.sin(a)], [np.sin(a), np.cos(a)]]
    return (np.asarray(T) @ R).tolist()


def _bias_gyro(seq: Path) -> None:
    imu = seq / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines()
    for i, ln in enumerate(lines):
        if not ln.startswith("#"):
            p = ln.split(",")
            lines[i] = ",".join([p[0], f"{float(p[1]) + 0.2:.9g}", *p[2:]])
    imu.write_text("\n".join(lines) + "\n")


def _invert_image(seq: Path) -> None:
    img = sorted((seq / "mav0" / "cam0" / "data").glob("*.png"))[2]
    cv2.imwrite(str(img), 255 - cv2.imread(str(img), cv2.IMREAD_GRAYSCALE))


def _chain(key: str, value) -> callable:
    """A change of the camchain's cam0 block: ``key`` set to ``value(old)``."""
    return lambda seq: edit_chain(seq, lambda c: c.update({key: value(c[key])}))


# ------------------------------------------------------------------------------------ resume
_CALIB = r"the calibration changed \(calibration\."
CHANGES = {
    "T_cam_imu": (_chain("T_cam_imu", lambda T: _rotated(T, 3)), _CALIB + "T_cam_imu;"),
    "line_delay": (_chain("line_delay", lambda x: 0.8 * x), _CALIB + "row_delay_s;"),
    "timeshift": (_chain("timeshift_cam_imu", lambda x: 0.002), _CALIB + "timeshift_cam_imu_s;"),
    # the undistortion's default camera follows the lens: the output camera changes with it
    "intrinsics": (
        _chain("intrinsics", lambda k: [1.01 * x for x in k]),
        r"calibration\.intrinsics",
    ),
    "distortion": (
        _chain("distortion_coeffs", lambda d: [x + 0.01 for x in d]),
        r"the calibration, the output camera changed \(calibration\.distortion, ",
    ),
    "imu": (_bias_gyro, r"the IMU samples changed \(imu\.sha256;"),
    "image": (
        _invert_image,
        r"1 input file\(s\) changed since their frames were corrected "
        r"\(mav0/cam0/data/\d+\.png: other size or modification time\)",
    ),
}


@pytest.mark.parametrize("what", list(CHANGES))
def test_a_changed_input_is_refused_and_overwrite_redoes(seq, tmp_path, what):
    """The issue's first probe, for each input that changes an output frame: a rerun into the
    same out_dir is refused naming it (nothing rewritten); overwrite=true gives a fresh run's
    frames."""
    change, message = CHANGES[what]
    out = tmp_path / "out"
    run(tmp_path, [f"input={seq}", f"out_dir={out}", "export=euroc"])
    before = frames(out)
    summary_before = (out / "summary.json").read_bytes()
    time.sleep(0.01)  # a new mtime even on coarse clocks
    change(seq)
    with pytest.raises(OutDirError, match=message) as err:
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    assert "overwrite=true" in str(err.value)
    assert frames(out) == before and (out / "summary.json").read_bytes() == summary_before
    redone = run(tmp_path, [f"input={seq}", f"out_dir={out}", "overwrite=true", "export=euroc"])
    fresh = tmp_path / "fresh"
    run(tmp_path, [f"input={seq}", f"out_dir={fresh}"])
    assert redone["frames_written"] == 6 and redone["frames_resumed"] == 0
    assert frames(out) == frames(fresh) != before
    exported = {f"{int(p.stem):019d}.png": p.read_bytes()  # EuRoC names: the stamp
                for p in (out / "euroc/mav0/cam0/data").glob("*.png")}  # fmt: skip
    assert exported == frames(fresh)  # the export's hard links are no stale frames either
    # and now it resumes again
    again = run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    assert again["frames_resumed"] == 6 and again["frames_written"] == 0


def test_options_and_networks_are_part_of_the_key(seq, tmp_path):
    out = tmp_path / "out"
    run(tmp_path, [f"input={seq}", f"out_dir={out}", "max_frames=3"])
    # neither max_frames, nor batch size, nor threads change a frame: the run goes on
    s = run(tmp_path, [f"input={seq}", f"out_dir={out}", "batch_size=1", "threads=2"])
    assert (s["frames_resumed"], s["frames_written"]) == (3, 3)
    with pytest.raises(OutDirError, match=r"an option changed \(options\.iters;"):
        run(tmp_path, [f"input={seq}", f"out_dir={out}", "iters=2"])
    with pytest.raises(OutDirError, match=r"the output camera changed \(output_camera\.intrinsics"):
        run(tmp_path, [f"input={seq}", f"out_dir={out}", "balance=1.0"])
    # the networks' content, not their path: the same file rewritten with other weights
    und = build_undistortion(open_recording(seq).camera, RAW)
    ckpts = random_checkpoints(tmp_path / "ckpt", und.camera_spec(), "resnet18")
    net = ["method=network", f"pose_ckpt={ckpts['pose']}", f"depth_ckpt={ckpts['depth']}",
           "max_frames=1"]  # fmt: skip
    nout = tmp_path / "net"
    run(tmp_path, [f"input={seq}", f"out_dir={nout}", *net])
    with pytest.raises(OutDirError, match=r"a network, the method changed \(method, networks"):
        run(tmp_path, [f"input={seq}", f"out_dir={nout}"])
    data = torch.load(ckpts["pose"], map_location="cpu", weights_only=True)
    name = next(k for k in data["state_dict"] if k.endswith("weight"))
    data["state_dict"][name] = data["state_dict"][name] + 0.01
    torch.save(data, ckpts["pose"])
    with pytest.raises(OutDirError, match=r"a network changed \(networks\.pose\.sha256;"):
        run(tmp_path, [f"input={seq}", f"out_dir={nout}", *net])
    settings = json.loads((nout / SETTINGS_FILE).read_text())
    assert settings["version"] == 2 and settings["inputs"]["rule"] == "size+mtime_ns"
    assert len(settings["key"]["networks"]["depth"]["sha256"]) == 64


def test_frames_without_a_readable_key_are_refused(seq, tmp_path):
    out = tmp_path / "out"
    run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    (out / SETTINGS_FILE).unlink()
    with pytest.raises(
        OutDirError,
        match=r"holds files no src\.correct run wrote \(camera\.yaml, "
        r"frames, summary\.json, times\.txt; no settings\.json",
    ):
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    (out / SETTINGS_FILE).write_text(json.dumps({"method": "gyro", "ref_row": "first"}))  # v1
    with pytest.raises(OutDirError, match=r"frames of an earlier src\.correct"):
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    assert (
        run(tmp_path, [f"input={seq}", f"out_dir={out}", "overwrite=true"])["frames_written"] == 6
    )


# ------------------------------------------------------------------------------------- score
def test_a_wrong_row_delay_scores_worse(seq, tmp_path):
    """The truth comes from sim/ alone: the stated row delay changes the corrected frames, not
    the truth they are scored against (the input EPE stays), and half the true row delay scores
    worse than the true one."""
    good = run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'good'}", "score=true"])
    edit_chain(seq, lambda c: c.update(line_delay=0.5 * c["line_delay"]))
    half = run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'half'}", "score=true"])
    g, h = good["score"], half["score"]
    assert half["timing"]["row_delay_s"] == pytest.approx(0.5 * good["timing"]["row_delay_s"])
    assert h["epe_input"] == pytest.approx(g["epe_input"], rel=1e-9)
    assert h["psnr_input"] == pytest.approx(g["psnr_input"], rel=1e-9)
    assert h["epe_corrected"] > 1.5 * g["epe_corrected"]
    assert h["psnr_corrected"] < g["psnr_corrected"]


# -------------------------------------------------------------------------- per-frame failures
def _corrupt(seq: Path, index: int) -> Path:
    img = sorted((seq / "mav0" / "cam0" / "data").glob("*.png"))[index]
    img.write_bytes(img.read_bytes()[:200])  # truncated
    return img


def test_a_corrupt_frame_is_skipped_with_its_reason(seq, tmp_path, caplog):
    bad = _corrupt(seq, 3)
    out = tmp_path / "out"
    with caplog.at_level(logging.WARNING):
        s = run(tmp_path, [f"input={seq}", f"out_dir={out}", "video=true", "batch_size=2"])
    assert s["status"] == "complete" and s["frames_written"] == 5 and len(frames(out)) == 5
    (skip,) = s["frames_skipped"]
    assert skip["cause"] == "image" and skip["stamp_ns"] == int(bad.stem)
    assert f"{bad}: cannot be decoded" in skip["reason"]
    assert json.loads((out / "summary.json").read_text())["frames_skipped"] == [skip]
    warned = [r.getMessage() for r in caplog.records if r.levelno == logging.WARNING]
    assert any(f"frame {bad.stem} skipped" in m for m in warned)
    assert any("1 skipped of 6" in m and "'image': 1" in m for m in warned)
    cap = cv2.VideoCapture(str(out / "video.mp4"))
    assert int(cap.get(cv2.CAP_PROP_FRAME_COUNT)) == 5
    cap.release()
    assert not list(out.rglob(".*tmp-*"))
    times = (out / "times.txt").read_text().split("\n")[1:-1]
    assert [f"{int(t.split()[0]):019d}.png" for t in times] == list(frames(out))


def test_on_bad_frame_stop_keeps_what_was_written(recording, seq, tmp_path):
    bad = _corrupt(seq, 3)
    out = tmp_path / "out"
    with pytest.raises(FrameError, match=rf"{bad.name}: cannot be decoded.*on_bad_frame=stop"):
        run(tmp_path, [f"input={seq}", f"out_dir={out}", "video=true", "on_bad_frame=stop",
                       "batch_size=1"])  # fmt: skip
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "stopped" and "cannot be decoded" in s["error"]
    assert s["frames_written"] == 3 and len(frames(out)) == 3
    assert not (out / "video.mp4").exists() and not list(out.rglob(".*tmp-*"))  # no temp video
    # the image fixed, the rerun resumes: the three frames are kept (their inputs did not change)
    shutil.copy2(recording / bad.relative_to(seq), bad)
    s = run(tmp_path, [f"input={seq}", f"out_dir={out}", "video=true"])
    assert (s["status"], s["frames_resumed"], s["frames_written"]) == ("complete", 3, 3)
    assert (out / "video.mp4").is_file()


def test_first_frame_undecodable_is_skipped_size_mismatch_is_refused(seq, tmp_path):
    bad = _corrupt(seq, 0)
    s = run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'o'}"])
    assert s["frames_written"] == 5 and s["frames_skipped"][0]["stamp_ns"] == int(bad.stem)
    assert "camchain" not in s["frames_skipped"][0]["reason"]  # the image's problem, not the calib
    for img in sorted((seq / "mav0" / "cam0" / "data").glob("*.png")):
        cv2.imwrite(str(img), np.zeros((64, 80), np.uint8))
    msg = r"image is 80x64, the calibration says 160x128 \(calibration: .*camchain-imucam\.yaml\)"
    with pytest.raises(CorrectError, match=msg):
        run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'o2'}"])
    assert not (tmp_path / "o2").exists()


def test_no_frame_corrected_is_an_error_with_a_summary(seq, tmp_path):
    for i in range(6):
        _corrupt(seq, i)
    out = tmp_path / "out"
    with pytest.raises(
        CorrectError, match=r"no frame of 6 could be corrected; skipped: \{'image': 6\}"
    ):
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "incomplete" and len(s["frames_skipped"]) == 6


# ----------------------------------------------------------------------------------- IMU gaps
def _cut_imu(seq: Path, frame: int) -> np.ndarray:
    rec = open_recording(seq)
    imu = seq / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines()
    cut = int(rec.frame_ns[frame])
    kept = [ln for ln in lines if ln.startswith("#") or int(ln.split(",")[0]) < cut]
    imu.write_text("\n".join(kept) + "\n")
    return rec.frame_ns


def test_imu_gap_warns_with_counts_and_min_written_fails(seq, tmp_path, caplog):
    stamps = _cut_imu(seq, 3)
    with caplog.at_level(logging.WARNING):
        s = run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'a'}"])
    assert s["frames_written"] == 3 and [f["stamp_ns"] for f in s["frames_skipped"]] == list(
        stamps[3:]
    )
    warned = " ".join(r.getMessage() for r in caplog.records if r.levelno == logging.WARNING)
    assert "3 of 6 frames skipped: 3 IMU does not cover the readout" in warned
    with pytest.raises(CorrectError, match=r"3 of 6 frames corrected \(50\.0%\), fewer than "
                                           r"min_written=0\.9; skipped: \{'imu': 3\}"):  # fmt: skip
        run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'b'}", "min_written=0.9"])
    s = json.loads((tmp_path / "b" / "summary.json").read_text())
    assert s["status"] == "incomplete" and s["frames_written"] == 3
    assert run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'c'}", "min_written=0.5"])
    with pytest.raises(CorrectError, match=r"min_written=50: must be in \[0, 1\]"):
        run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'd'}", "min_written=50"])


# ------------------------------------------------------------------------------ out_dir, lock
_HOLD = """
import sys, time
from src.inference.outdir import OutDirLock
with OutDirLock(sys.argv[1]):
    print("locked", flush=True)
    time.sleep(60)
"""


def test_a_second_run_into_a_locked_out_dir_is_refused(seq, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    holder = subprocess.Popen(
        [sys.executable, "-c", _HOLD, str(out)], cwd=ROOT, stdout=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    try:
        assert holder.stdout.readline().strip() == "locked"
        with pytest.raises(OutDirError, match=rf"is in use by another src\.correct run \(pid "
                                              rf"{holder.pid}, started "):  # fmt: skip
            run(tmp_path, [f"input={seq}", f"out_dir={out}", "video=true"])
        assert not (out / "frames").exists()
    finally:
        holder.kill()
        holder.wait()
    # the holder died without releasing: its pid stays in the file, the lock is free
    assert json.loads((out / LOCK_FILE).read_text())["pid"] == holder.pid
    s = run(tmp_path, [f"input={seq}", f"out_dir={out}", "video=true"])
    assert s["frames_written"] == 6 and (out / LOCK_FILE).read_text() == ""  # released


def test_the_lock_is_exclusive_within_a_process_too(tmp_path):
    with OutDirLock(tmp_path), pytest.raises(OutDirError, match=rf"pid {os.getpid()}"):
        OutDirLock(tmp_path).acquire()
    with OutDirLock(tmp_path):  # released by the first
        pass


def test_out_dir_that_is_a_file(seq, tmp_path):
    f = tmp_path / "a_file"
    f.write_text("x")
    with pytest.raises(OutDirError, match=r"out_dir=.*a_file is a file; give a folder"):
        run(tmp_path, [f"input={seq}", f"out_dir={f}"])
    with pytest.raises(OutDirError, match=r"out_dir=.*a_file/sub lies under the file .*a_file;"):
        run(tmp_path, [f"input={seq}", f"out_dir={f / 'sub'}"])
    assert f.read_text() == "x"


def test_input_that_is_a_file(seq, tmp_path):
    img = next((seq / "mav0" / "cam0" / "data").glob("*.png"))
    # a file is a valid input when it is a video or a bag; an image is named as what it is not
    with pytest.raises(
        RecordingError, match=r"input=.*\.png: unknown recording file; looked for .*mav0/"
    ):
        run(tmp_path, [f"input={img}", f"out_dir={tmp_path / 'o'}"])
    assert not (tmp_path / "o").exists()


@pytest.mark.slow
def test_sigterm_writes_the_summary_and_leaves_no_temp_file(seq, tmp_path):
    """A terminated CLI run (exit 143): summary.json says interrupted, no temporary video."""
    out = tmp_path / "out"
    proc = subprocess.Popen(
        [sys.executable, "-m", "src.correct", f"input={seq}", f"out_dir={out}", "video=true",
         "batch_size=1", "progress=false", "score=true", f"hydra.run.dir={tmp_path / 'h'}"],
        cwd=ROOT, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
        env={**os.environ, "PYTHONPATH": str(ROOT)},
    )  # fmt: skip
    t0 = time.time()
    while not list((out / "frames").glob("*.png")) and time.time() - t0 < 120:
        time.sleep(0.01)
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(timeout=120) == 143, proc.stderr.read()[-2000:]
    s = json.loads((out / "summary.json").read_text())
    assert s["status"] == "interrupted" and s["frames_written"] == len(frames(out)) >= 1
    assert s["score"]["frames"] == s["frames_written"]  # the frames on disk, all scored
    assert not list(out.rglob(".*tmp-*")) and (out / LOCK_FILE).read_text() == ""


# ------------------------------------------------------------------------ options, threads
def test_correct_options_have_one_home():
    cfg = compose_config("correct", [])
    for f in fields(CorrectOptions):
        assert cfg[f.name] == asdict(CorrectOptions())[f.name], f.name
    yaml_keys = set(yaml.safe_load((ROOT / "conf" / "correct.yaml").read_text()))
    assert not yaml_keys & {f.name for f in fields(CorrectOptions)}
    with pytest.raises(CorrectError, match=r"on_bad_frame='ignore': must be one of \['skip', 'st"):
        CorrectOptions(on_bad_frame="ignore").validate()


def test_default_threads():
    assert default_threads("gyro", None, cores=16) == 1
    assert default_threads("network", "torch", cores=2) == 1
    assert default_threads("network", "onnx", cores=16) == 15
    assert default_threads("smarsc", "torch", cores=1) == 1


# ------------------------------------------------ issue 31: every option checked before work
@pytest.mark.parametrize(
    ("option", "message"),
    [
        ("max_frames=-1", r"^max_frames=-1: must be >= 1$"),
        ("max_frames=0", r"^max_frames=0: must be >= 1$"),
        ("max_frames=abc", r"^max_frames='abc': must be an integer or null$"),
        ("size=[320]", r"^size=\[320\]: must be a list of 2 integers \(or null\)$"),
        ("size=[320,-2]", r"^size\[1\]=-2: must be > 0$"),
        ("readout_s=abc", r"^readout_s='abc': must be a number or null$"),
        ("readout_s=-0.01", r"^readout_s=-0.01: must be >= 0$"),
        ("max_imu_gap_s=-1", r"^max_imu_gap_s=-1: must be > 0$"),
        ("threads=0", r"^threads=0: must be >= 1$"),
        ("balance=5", r"^balance=5: must be in \[0, 1\]$"),
        ("video=maybe", r"^video='maybe': must be true or false$"),
        ("check=maybe", r"^check='maybe': must be one of \['on', 'off'\]$"),
        ("frames=false", r"^frames=false writes no PNG frames: it needs export=video"),
    ],
)
def test_a_bad_option_is_refused_before_anything_is_written(recording, tmp_path, option, message):
    out = tmp_path / "out"
    with pytest.raises(CorrectError, match=message):
        run(tmp_path, [f"input={recording}", f"out_dir={out}", option])
    assert not out.exists()  # no out_dir, no lock


def test_cli_bad_option_is_one_line_exit_2_before_torch(recording, tmp_path):
    """The option check imports nothing heavy: the error comes before torch is loaded."""
    out = subprocess.run(
        [sys.executable, "-X", "importtime", "-m", "src.correct", f"input={recording}",
         f"out_dir={tmp_path / 'o'}", "max_frames=abc", f"hydra.run.dir={tmp_path / 'h'}"],
        cwd=ROOT, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert out.returncode == 2
    errors = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert errors == ["error: max_frames='abc': must be an integer or null"]
    imported = {ln.split("|")[-1].strip() for ln in out.stderr.splitlines() if "|" in ln}
    assert "omegaconf" in imported and not imported & {"torch", "lightning", "cv2"}
    assert not (tmp_path / "o").exists()


# ------------------------------------------------------ issue 31: never overwrite what is not ours
def test_an_out_dir_of_other_files_or_with_symlinked_outputs_is_refused(recording, tmp_path):
    out = tmp_path / "mine"
    out.mkdir()
    (out / "summary.json").write_text("my notes")
    (out / "camera.yaml").write_text("my camera")
    with pytest.raises(OutDirError, match=r"mine holds files no src\.correct run wrote \(camera"
                                          r"\.yaml, summary\.json; no settings\.json"):  # fmt: skip
        run(tmp_path, [f"input={recording}", f"out_dir={out}"])
    assert sorted(p.name for p in out.iterdir()) == ["camera.yaml", "summary.json"]
    assert (out / "summary.json").read_text() == "my notes"
    # frames/ (any output name) a link out of out_dir: refused, overwrite=true or not
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    linked = tmp_path / "linked"
    linked.mkdir()
    (linked / "frames").symlink_to(elsewhere)
    with pytest.raises(OutDirError, match=r"linked/frames is a symbolic link \(to .*elsewhere\)"):
        run(tmp_path, [f"input={recording}", f"out_dir={linked}", "overwrite=true"])
    assert list(elsewhere.iterdir()) == [] and sorted(os.listdir(linked)) == ["frames"]
    # overwrite=true: the user asked; the run's names are replaced, nothing else
    (out / "notes.txt").write_text("kept")
    s = run(tmp_path, [f"input={recording}", f"out_dir={out}", "overwrite=true", "max_frames=2"])
    assert s["frames_written"] == 2 and (out / "notes.txt").read_text() == "kept"
    # a folder an earlier run left (settings.json) resumes without overwrite
    assert run(tmp_path, [f"input={recording}", f"out_dir={out}", "max_frames=2"])[
        "frames_resumed"] == 2  # fmt: skip


# ---------------------------------------------------- issue 31: the gyro must explain the motion
def _scale_gyro(seq: Path, scale: float) -> None:
    imu = seq / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines()
    for i, ln in enumerate(lines):
        if not ln.startswith("#"):
            p = ln.split(",")
            lines[i] = ",".join([p[0], *(f"{float(v) * scale:.9g}" for v in p[1:4]), *p[4:]])
    imu.write_text("\n".join(lines) + "\n")


def test_the_check_passes_the_true_gyro_and_refuses_deg_per_s_or_wrong_axes(seq, tmp_path):
    s = run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'ok'}", "max_frames=2"])
    assert s["check"]["pairs"] >= 1 and s["check"]["share"] < 0.2 and s["check"]["motion_px"] > 2
    _scale_gyro(seq, 180 / np.pi)  # deg/s values, read as rad/s (the issue's probe)
    out = tmp_path / "out"
    with pytest.raises(
        PlausibilityError,
        match=r"the gyro does not explain the image motion: .*"
        r"Likely cause: the gyro's units: .*deg/s read as rad/s.*; check=off runs",
    ):
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    assert not out.exists()
    s = run(tmp_path, [f"input={seq}", f"out_dir={out}", "check=off", "max_frames=2"])
    assert s["status"] == "complete" and s["check"] is None
    _scale_gyro(seq, np.pi / 180)
    edit_chain(seq, lambda c: c.update(T_cam_imu=_rotated(c["T_cam_imu"], 90)))
    with pytest.raises(PlausibilityError, match=r"Likely cause: .*the IMU axes: the axes .* fit"):
        run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'axes'}"])


def test_the_check_refuses_another_recordings_imu(seq, tmp_path):
    other = record_dataset(tmp_path / "other", seqs=(1,), frames=6, seed=12, raw_resolution=RAW,
                           fmt="euroc", progress=False)[0]  # fmt: skip
    shutil.copy(other / "mav0" / "imu0" / "data.csv", seq / "mav0" / "imu0" / "data.csv")
    out = tmp_path / "out"
    with pytest.raises(
        PlausibilityError,
        match=r"the gyro does not explain the image motion: .*Allowing the camera to translate "
        r"does not help either .* likely another recording's IMU",
    ):
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    assert not out.exists()


# ------------------------------------------------ issue 31: messages that name the real cause
def test_imu_on_another_clock_is_named_not_skipped_frame_by_frame(seq, tmp_path):
    imu = seq / "mav0" / "imu0" / "data.csv"
    lines = imu.read_text().splitlines()
    for i, ln in enumerate(lines):  # the stamps 1000 s later (another clock)
        if not ln.startswith("#"):
            p = ln.split(",")
            lines[i] = ",".join([str(int(p[0]) + 10**12), *p[1:]])
    imu.write_text("\n".join(lines) + "\n")
    out = tmp_path / "out"
    with pytest.raises(TimingError, match=r"the frames would be captured at -999\.\d+ to "
                       r"-999\.\d+ s of the IMU's clock .* no frame has IMU samples\. The IMU "
                       r"times are in another unit or on another clock"):  # fmt: skip
        run(tmp_path, [f"input={seq}", f"out_dir={out}"])
    assert not out.exists()


def test_gyro_coverage_warning_speaks_of_the_output_only(recording, tmp_path, caplog):
    with caplog.at_level(logging.WARNING):
        run(tmp_path, [f"input={recording}", f"out_dir={tmp_path / 'o'}", "balance=1",
                       "max_frames=1"])  # fmt: skip
    warned = [r.getMessage() for r in caplog.records if "field of view" in r.getMessage()]
    assert warned and all(m.endswith("(black in the output)") for m in warned)
