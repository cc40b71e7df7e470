"""Videos in and out: the real GoPro clip ``samples/karma.mp4`` (telemetry-parser's
units, the HERO5 Black row of the IMU axis table measured on it, frames and times), a simulated
video + Gyroflow ``.gcsv`` (``python -m src.simulate format=gcsv``) corrected to the EuRoC frames,
``export=video``, and every bad video input of issue 17.

The real-clip tests skip (with the reason) when ``shared/`` is not beside the checkout.
"""

from __future__ import annotations

import json
import re
import shutil
from pathlib import Path

import av
import cv2
import numpy as np
import pytest
import telemetry_parser
from scipy.spatial.transform import Rotation

from src.data.recording import open_recording
from src.data.video.frames import VideoFrames, frame_gaps, index_video
from src.data.video.recording import camera_orientation, check_stabilization
from src.data.video.telemetry import Telemetry, read_telemetry
from src.formats.imu_orientation import CAMERA_IMU_ORIENTATIONS, orientation_matrix
from src.formats.lens_profile import read_lens_profile
from src.formats.recording import RecordingError
from src.inference.options import VideoEncoder
from src.inference.stream import CorrectError
from src.sim import record_dataset
from src.sim.writers import write_sim_video
from tests.conftest import ROOT
from tests.conftest import correct_run as run

REAL = ROOT / "samples"
KARMA = REAL / "karma.mp4"
LENS = REAL / "gyroflow-lens-GoPro_HERO5_Black_Wide_NO-EIS_16by9.json"
needs_karma = pytest.mark.skipif(not KARMA.is_file(), reason=f"{KARMA} is not here")
RAW = (160, 128)


@pytest.fixture(scope="module")
def sims(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("videos")
    out = {}
    for fmt in ("euroc", "gcsv"):
        out[fmt] = record_dataset(base / fmt, seqs=(1,), frames=4, seed=5, raw_resolution=RAW,
                                  fmt=fmt, progress=False)[0]  # fmt: skip
    return out


def _gcsv_copy(sims, tmp_path: Path) -> Path:
    dst = tmp_path / "seq"
    shutil.copytree(sims["gcsv"], dst)
    return dst


def _frames(out: Path) -> dict[str, np.ndarray]:
    return {p.name: cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
            for p in sorted((out / "frames").glob("*.png"))}  # fmt: skip


# ------------------------------------------------------------------------------ the real clip
@needs_karma
def test_karma_telemetry_units_and_frames():
    parser = telemetry_parser.Parser(str(KARMA))
    assert (parser.camera, parser.model) == ("GoPro", "HERO5 Black")
    block = parser.telemetry()[0]["Gyroscope"]
    assert block["Unit"] == "rad/s" and block["Name"] == "Gyroscope (z,x,y)"
    raw = np.array([[d["x"], d["y"], d["z"]] for d in block["Data"][:5]], dtype=np.float64)
    norm = np.array([s["gyro"] for s in parser.normalized_imu()[:5]])
    # telemetry-parser's normalised gyro is in deg/s: raw / SCAL (rad/s) * 180 / pi
    np.testing.assert_allclose(norm, np.rad2deg(raw / block["Scale"]), rtol=1e-9)
    tel = read_telemetry(KARMA)
    np.testing.assert_allclose(tel.gyro[:5], raw / block["Scale"], rtol=1e-9)  # rad/s
    assert len(tel.ns) == 4795 and tel.stabilization == {"EISA": "N"} and tel.readout_s is None
    rate = (len(tel.ns) - 1) / ((tel.ns[-1] - tel.ns[0]) * 1e-9)
    assert 390 < rate < 400
    assert tel.exposure_s.shape == (361,) and tel.exposure_s[0] == pytest.approx(4.87e-3, abs=1e-5)

    rec = open_recording(KARMA, lens=LENS)
    assert rec.format == "video" and len(rec) == 362 and rec.camera.resolution == (854, 480)
    np.testing.assert_array_equal(np.diff(rec.frame_ns), np.diff(np.rint(
        np.arange(362) * 1001 / 30000 * 1e9)).astype(np.int64))  # fmt: skip
    assert rec.info["frame_gaps"] == [] and rec.stamp_row == "exposure_start"
    assert rec.exposure_ms[0] == pytest.approx(4.870, abs=1e-3)
    assert rec.camera.row_delay_s * 479 == pytest.approx(16.68333e-3, rel=1e-9)
    assert "frame_readout_time 16.683 ms of the lens profile" in rec.camera.row_delay_source
    assert rec.info["imu_axes"] == "the GoPro HERO5 Black row of the axis table (YxZ)"
    # the lens profile, scaled from 3840 x 2160 (pixel centres kept)
    profile = read_lens_profile(LENS)
    assert profile.size == (3840, 2160) and profile.distortion_model == "equidistant"
    assert rec.camera.intrinsics[0] == pytest.approx(1755.1525825593744 * 854 / 3840, rel=1e-12)
    seq = [rec.read_frame(i) for i in (0, 1, 2, 300, 301)]
    assert seq[0].shape == (480, 854) and seq[0].dtype == np.uint8
    for i, image in zip((301, 0, 300, 2), (seq[4], seq[0], seq[3], seq[2]), strict=True):
        np.testing.assert_array_equal(rec.read_frame(i), image)  # random access, once decoded
    rec.close()


def _track_rotations(rec, first: int, last: int) -> np.ndarray:
    """Per consecutive frame pair, the rotation vector ``r`` (camera frame) with
    ``b_{i+1} = R(r) b_i`` of KLT-tracked bearing vectors (lens undistorted)."""
    K = np.array([[rec.camera.intrinsics[0], 0, rec.camera.intrinsics[2]],
                  [0, rec.camera.intrinsics[1], rec.camera.intrinsics[3]], [0, 0, 1]])  # fmt: skip
    D = rec.camera.distortion.reshape(4, 1)
    out = []
    prev = rec.read_frame(first)
    for i in range(first + 1, last + 1):
        cur = rec.read_frame(i)
        p = cv2.goodFeaturesToTrack(prev, 300, 0.01, 10, mask=None)
        q, st, _ = cv2.calcOpticalFlowPyrLK(prev, cur, p, None, winSize=(21, 21), maxLevel=3)
        ok = st[:, 0] == 1
        b = [np.c_[cv2.fisheye.undistortPoints(x[ok], K, D).reshape(-1, 2), np.ones(ok.sum())]
             for x in (p, q)]  # fmt: skip
        b = [x / np.linalg.norm(x, axis=1, keepdims=True) for x in b]
        keep = np.ones(len(b[0]), bool)
        for _ in range(3):  # drop the tracks a rotation does not explain (near cliffs, outliers)
            R, _ = Rotation.align_vectors(b[1][keep], b[0][keep])
            err = np.linalg.norm(R.apply(b[0]) - b[1], axis=1)
            keep = err < 3 * np.median(err) + 1e-9
        out.append(R.as_rotvec())
        prev = cur
    return np.array(out)


@needs_karma
def test_hero5_black_axis_table_on_karma():
    """The HERO5 Black row ``YxZ`` (camera x = +Y, y = -X, z = +Z of telemetry-parser's axes):
    the up axis from gravity, the pan's axis and sign from the tracked features of the last
    0.5 s (the camera turns at up to 45 deg/s); x and z, which the gimbal keeps still, from the
    axis names telemetry-parser gives this stream (docs/formats.md, "Action cameras")."""
    spec = CAMERA_IMU_ORIENTATIONS[("GoPro", "HERO5 Black")]
    R = orientation_matrix(spec)
    rec = open_recording(KARMA, lens=LENS)
    acc = np.mean(rec.imu.acc, axis=0)
    up = R @ acc / np.linalg.norm(acc)  # the accelerometer reads +g upwards
    assert np.degrees(np.arccos(-up[1])) < 3.0  # camera y points down
    name = telemetry_parser.Parser(str(KARMA)).telemetry()[0]["Accelerometer"]["Name"]
    assert name == "Accelerometer (up/down, right/left, forward/back)"
    assert spec == "YxZ"  # x = right (+Y), y = down (-up = -X), z = forward (+Z)
    # the pan: image rotation per frame pair against the gyro integrated between the frames
    first, last = 345, 360
    img = _track_rotations(rec, first, last)
    t = (rec.frame_ns - rec.frame_ns[0]) * 1e-9
    imu_t = (rec.imu.ns - rec.frame_ns[0]) * 1e-9
    w = rec.imu.gyro @ R.T  # camera frame
    cum = np.concatenate(
        [[np.zeros(3)], np.cumsum(0.5 * (w[1:] + w[:-1]) * np.diff(imu_t)[:, None], axis=0)]
    )
    theta = np.stack([np.interp(t[first : last + 1], imu_t, cum[:, k]) for k in range(3)], axis=1)
    gyro = np.diff(theta, axis=0)  # camera rotation over each pair: points turn by -theta
    assert np.degrees(np.abs(gyro[:, 1]).max()) > 1.2  # about 40 deg/s about camera y
    corr = np.corrcoef(-img[:, 1], gyro[:, 1])[0, 1]
    assert corr > 0.95
    ratio = -img[:, 1].sum() / gyro[:, 1].sum()
    assert 0.8 < ratio < 1.25
    # the same with the y axis the other way round explains nothing
    assert np.linalg.norm(img[:, 1] + gyro[:, 1]) < 0.3 * np.linalg.norm(img[:, 1] - gyro[:, 1])
    rec.close()


def test_other_camera_models_and_orientation_strings():
    tel = Telemetry(Path("clip.mp4"), "Sony", "a7S III", np.zeros(2, np.int64), np.zeros((2, 3)),
                    None, None, None)  # fmt: skip
    with pytest.raises(RecordingError, match=r"clip\.mp4: the IMU axes of a Sony a7S III are not "
                       r"known to this project \(measured: GoPro HERO5 Black\); give "
                       r"imu_orientation="):  # fmt: skip
        camera_orientation(tel, gcsv=False, override=None)
    R, why = camera_orientation(tel, gcsv=False, override="xYz")
    np.testing.assert_array_equal(R, np.diag([-1.0, 1.0, -1.0]))
    assert why == "imu_orientation=xYz"
    assert orientation_matrix("YxZ").tolist() == [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]
    with pytest.raises(RecordingError, match=r"imu_orientation='XXZ': give three letters"):
        orientation_matrix("XXZ")
    with pytest.raises(RecordingError, match=r"imu_orientation='xYZ' mirrors the axes"):
        orientation_matrix("xYZ")
    # in-camera stabilisation: refused with the way out, or corrected when asked
    for flags, why in (({"EISE": "Y"}, "EISE=Y"), ({"EISA": "HS High"}, "EISA=HS High")):
        stab = Telemetry(Path("clip.mp4"), "GoPro", "HERO8 Black", np.zeros(2, np.int64),
                         np.zeros((2, 3)), None, None, None, stabilization=flags)  # fmt: skip
        with pytest.raises(RecordingError, match=rf"clip\.mp4: recorded with in-camera "
                           rf"stabilisation \({why}\).*allow_stabilized=true"):  # fmt: skip
            check_stabilization(stab, allow=False)
        assert check_stabilization(stab, allow=True) == flags
    none = Telemetry(Path("clip.mp4"), "GoPro", "HERO5 Black", np.zeros(2, np.int64),
                     np.zeros((2, 3)), None, None, None, stabilization={"EISA": "N"})  # fmt: skip
    assert check_stabilization(none, allow=False) == {"EISA": "N"}


@needs_karma
def test_a_model_outside_the_axis_table_is_left_to_src_calibrate(monkeypatch):
    """Issue 27 item 5: the axes of a model the table lacks are left to estimate (src.calibrate
    opens the clip, its T_cam_imu unknown, for its axis search); src.correct refuses naming that
    command; the maker is named once."""
    import src.data.video.recording as video

    monkeypatch.setattr(video, "CAMERA_IMU_ORIENTATIONS", {("GoPro", "HERO9 Black"): "YxZ"})
    rec = open_recording(KARMA, require_row_delay=False, lens=LENS)  # as src.calibrate opens it
    assert rec.camera.T_cam_imu is None and rec.estimate == ("T_cam_imu",)
    assert rec.info["camera_model"] == "GoPro HERO5 Black"
    rec.close()
    refusal = (r"karma\.mp4: the IMU axes of a GoPro HERO5 Black are not known .*: python -m "
               r"src\.calibrate input=.*karma\.mp4 lens=.*json out_dir=<dir> estimates them and "
               r"prints the imu_orientation=")  # fmt: skip
    with pytest.raises(RecordingError, match=refusal):
        open_recording(KARMA, lens=LENS)  # as src.correct opens it
    rec = open_recording(KARMA, lens=LENS, imu_orientation="YxZ")  # the letters it prints
    assert rec.camera.T_cam_imu[:3, :3].tolist() == orientation_matrix("YxZ").tolist()
    rec.close()
    tel = Telemetry(Path("c.mp4"), "GoPro", "GoPro Max", np.zeros(2, np.int64), np.zeros((2, 3)),
                    None, None, None)  # fmt: skip
    with pytest.raises(RecordingError, match=r"the IMU axes of a GoPro Max are not known"):
        camera_orientation(tel, gcsv=False, override=None)


# --------------------------------------------------------------- a simulated video + .gcsv
def test_simulated_video_with_gcsv_corrects_to_the_euroc_frames(sims, tmp_path):
    seq = sims["gcsv"]
    rec = open_recording(seq / "seq1.mp4", lens=seq / "lens.json")
    ref = open_recording(sims["euroc"])
    assert rec.format == "gcsv" and rec.stamp_row == "first" and rec.truth == seq / "sim"
    np.testing.assert_array_equal(rec.frame_ns, ref.frame_ns)  # the video's clock
    np.testing.assert_array_equal(rec.imu.ns, ref.imu.ns)  # the log's own times
    w_rec = rec.imu.gyro @ rec.camera.T_cam_imu[:3, :3].T  # in the camera
    np.testing.assert_allclose(w_rec, ref.imu.gyro @ ref.camera.T_cam_imu[:3, :3].T, atol=1e-12)
    assert rec.camera.row_delay_s == pytest.approx(ref.camera.row_delay_s, rel=1e-12)
    assert rec.camera.row_delay_source == "frame_readout_time 30.152 ms in seq1.gcsv"
    for i in range(len(rec)):
        np.testing.assert_array_equal(rec.read_frame(i), ref.read_frame(i))  # lossless H.264
    rec.close()
    a = run(tmp_path / "a", [f"input={sims['euroc']}", f"out_dir={tmp_path / 'e'}", "method=gyro",
                             "score=true"])  # fmt: skip
    # input= the .gcsv finds its video; the lens profile gives the intrinsics
    b = run(tmp_path / "b", [f"input={seq / 'seq1.gcsv'}", f"lens={seq / 'lens.json'}",
                             f"out_dir={tmp_path / 'g'}", "method=gyro", "score=true",
                             "export=video"])  # fmt: skip
    fa, fb = _frames(tmp_path / "e"), _frames(tmp_path / "g")
    assert fa.keys() == fb.keys() and len(fa) == 4
    assert all(np.array_equal(fa[k], fb[k]) for k in fa)
    assert b["score"]["epe_corrected"] == a["score"]["epe_corrected"]
    assert b["score"]["epe_corrected"] < 0.5 * b["score"]["epe_input"]
    assert b["format"] == "gcsv" and b["fps"]["encode"] > 0
    # export=video: an H.264 MP4 at the input's rate, the corrected frames in order
    index = index_video(b["outputs"]["video"])
    assert index.codec == "h264" and index.rate == pytest.approx(20.0) and len(index.pts) == 4
    assert frame_gaps(index.frame_ns, index.rate) == []
    frames = VideoFrames(index)
    for i, name in enumerate(sorted(fb)):
        err = frames.read(i).astype(np.float64) - fb[name]
        assert 10 * np.log10(255.0**2 / np.mean(err**2)) > 35.0  # dB: crf 18
    frames.close()


def test_export_video_is_encoded_during_the_run_and_holds_resumed_frames(sims, tmp_path):
    seq = sims["gcsv"]
    args = [f"input={seq / 'seq1.gcsv'}", f"lens={seq / 'lens.json'}", "method=gyro",
            f"out_dir={tmp_path / 'out'}", "export=video", "video=true"]  # fmt: skip
    first = run(tmp_path / "a", [*args, "max_frames=2"])
    assert first["frames_written"] == 2
    assert len(index_video(first["outputs"]["video"]).pts) == 2
    # the side-by-side video and the corrected one are two outputs under two names
    assert Path(first["outputs"]["side_by_side"]).name == "video.mp4"
    again = run(tmp_path / "b", args)  # resumed: 2 new frames, the video holds all 4
    assert again["frames_written"] == 2 and again["frames_resumed"] == 2
    index = index_video(again["outputs"]["video"])
    assert len(index.pts) == 4 and again["fps"]["encode"] > 0
    assert again["seconds"]["end_to_end"] >= again["seconds"]["wall"]
    assert again["fps"]["end_to_end"] == pytest.approx(4 / again["seconds"]["end_to_end"])
    frames, on_disk = VideoFrames(index), _frames(tmp_path / "out")
    for i, name in enumerate(sorted(on_disk)):
        err = frames.read(i).astype(np.float64) - on_disk[name]
        assert 10 * np.log10(255.0**2 / np.mean(err**2)) > 35.0
    frames.close()
    assert not [p for p in (tmp_path / "out").iterdir() if "tmp" in p.name]


def test_corrected_video_abort_and_encoder_failure_leave_no_file(tmp_path):
    from types import SimpleNamespace

    from src.inference.video_export import VIDEO_NAME, CorrectedVideo, VideoExportError

    def frame(ns, shape=(48, 64)):
        return SimpleNamespace(out_ns=ns, corrected=np.full(shape, 100, np.uint8))

    video = CorrectedVideo(tmp_path, fps=20.0)
    video(frame(0))
    video(frame(50_000_000))
    video.abort()
    assert list(tmp_path.iterdir()) == []
    video = CorrectedVideo(tmp_path, fps=20.0)
    video(frame(0))
    with pytest.raises(VideoExportError, match=r"frame 50000000 is 32x48, the first \(64, 48\)"):
        video(frame(50_000_000, (48, 32)))
    video.abort()
    # libx264 refuses the preset
    bad = CorrectedVideo(tmp_path, 20.0, VideoEncoder(preset="no-such-preset"))
    with pytest.raises(VideoExportError, match="encoding failed"):
        for i in range(40):  # the encoder fails on its first frame; the stream learns of it
            bad(frame(i * 50_000_000))
        bad.close()
    assert not (tmp_path / VIDEO_NAME).exists() and list(tmp_path.iterdir()) == []
    assert CorrectedVideo(tmp_path, fps=20.0).close() is None  # no frame, no file


class _FullDisk:
    """A real PyAV container whose writes fail as on a full disk: every ``mux`` (``at="mux"``) or
    only the closing write of the file's index (``at="close"``, after the encoder took its end
    marker: the issue's hang)."""

    def __init__(self, container, at: str) -> None:
        self._c, self._at = container, at

    def __getattr__(self, name):
        return getattr(self._c, name)

    def __enter__(self):
        return self

    def mux(self, packet):
        if self._at == "mux":
            raise OSError(28, "No space left on device")
        return self._c.mux(packet)

    def __exit__(self, *exc):
        self._c.__exit__(*exc)
        if self._at == "close":
            raise OSError(28, "No space left on device")


@pytest.mark.parametrize("at", ["mux", "close"])
def test_a_writer_that_fails_never_hangs_the_encoder(tmp_path, monkeypatch, at):
    import threading
    from types import SimpleNamespace

    from src.inference import video_export
    from src.inference.video_export import CorrectedVideo, VideoExportError

    real_open = av.open
    monkeypatch.setattr(video_export.av, "open", lambda *a, **k: _FullDisk(real_open(*a, **k), at))
    errors = []

    def go() -> None:
        video = CorrectedVideo(tmp_path, fps=20.0)
        try:
            for i in range(40):  # more than the queue holds
                image = np.full((48, 64), i, np.uint8)
                video(SimpleNamespace(out_ns=i * 50_000_000, corrected=image))
            video.close()
        except VideoExportError as err:
            errors.append(str(err))
            video.abort()

    worker = threading.Thread(target=go, daemon=True)
    worker.start()
    worker.join(timeout=60)
    assert not worker.is_alive(), "the encoder hung"
    assert len(errors) == 1 and "encoding failed: [Errno 28] No space left on device" in errors[0]
    assert list(tmp_path.iterdir()) == []  # the temporary file is gone


def test_frames_false_writes_the_video_alone(sims, tmp_path):
    seq = sims["gcsv"]
    args = [f"input={seq / 'seq1.gcsv'}", f"lens={seq / 'lens.json'}", "method=gyro",
            f"out_dir={tmp_path / 'out'}", "export=video"]  # fmt: skip
    s = run(tmp_path, [*args, "frames=false", "score=false"])
    assert s["status"] == "complete" and s["frames_written"] == 4
    assert not (tmp_path / "out" / "frames").exists()
    assert len(index_video(s["outputs"]["video"]).pts) == 4
    times = (tmp_path / "out" / "times.txt").read_text().splitlines()[1:]
    assert len(times) == 4
    with pytest.raises(
        CorrectError,
        match=r"frames=false writes no PNG frames: it needs "
        r"export=video.*got export=\['video', 'euroc'\]",
    ):
        run(tmp_path, [*args[:-1], "export=[video,euroc]", "frames=false"])


@pytest.mark.slow
def test_a_full_disk_ends_with_a_summary_and_no_hang(sims, tmp_path):
    """The issue's probe on a real full disk: a 600 kB tmpfs (a private mount namespace), export=
    video and PNG frames filling it: one error line, exit 2, summary.json (or the console says why
    not), no temporary file, no hang."""
    import subprocess
    import sys

    if shutil.which("unshare") is None:
        pytest.skip("no unshare(1) to mount a private tmpfs")
    seq = sims["gcsv"]
    mnt = tmp_path / "small"
    mnt.mkdir()
    cmd = (f"mount -t tmpfs -o size=600k tmpfs {mnt} && {sys.executable} -m src.correct "
           f"input={seq / 'seq1.gcsv'} lens={seq / 'lens.json'} method=gyro out_dir={mnt / 'out'} "
           f"export=video size=[640,512] progress=false hydra.run.dir={tmp_path / 'h'}; rc=$?; "
           f"ls -a {mnt / 'out'}; cat {mnt / 'out' / 'summary.json'}; exit $rc")  # fmt: skip
    probe = subprocess.run(["unshare", "-rm", "sh", "-c", "true"], capture_output=True)
    if probe.returncode != 0:
        pytest.skip(f"cannot mount a private tmpfs here: {probe.stderr.decode()[:200]}")
    out = subprocess.run(["unshare", "-rm", "sh", "-c", cmd], cwd=ROOT, capture_output=True,
                         text=True, timeout=300)  # fmt: skip
    errors = [ln for ln in out.stderr.splitlines() if ln.startswith("error:")]
    assert out.returncode == 2, out.stderr[-3000:]
    assert len(errors) == 1 and "No space left on device" in errors[0], out.stderr[-3000:]
    assert "free space in (or give another) out_dir=" in errors[0]
    assert "Traceback" not in out.stderr
    assert ".tmp-" not in out.stdout
    if "summary.json not written" not in out.stderr:  # else the console said why
        summary = json.loads(out.stdout[out.stdout.index("{") :])
        assert summary["status"] == "failed" and "No space left" in summary["error"]


def test_dropped_frames_are_corrected_at_their_times_and_reported(sims, tmp_path):
    seq = _gcsv_copy(sims, tmp_path)
    meta = json.loads((seq / "sim" / "meta.json").read_text())
    ns = np.array(meta["frame_ns"])
    staging = tmp_path / "frames"
    staging.mkdir()
    rec = open_recording(seq / "seq1.mp4", lens=seq / "lens.json")
    keep = [0, 1, 3]
    paths = []
    for i in keep:
        cv2.imwrite(str(staging / f"{i}.png"), rec.read_frame(i))
        paths.append(staging / f"{i}.png")
    rec.close()
    (seq / "seq1.mp4").unlink()
    write_sim_video(seq / "seq1.mp4", ns[keep], paths, 20.0)
    s = run(tmp_path, [f"input={seq / 'seq1.mp4'}", f"lens={seq / 'lens.json'}",
                       f"out_dir={tmp_path / 'o'}", "method=gyro"])  # fmt: skip
    assert s["frames_written"] == 3
    gaps = s["input_info"]["frame_gaps"]
    assert len(gaps) == 1 and gaps[0]["after_frame"] == 1 and gaps[0]["missing_frames"] == 1
    assert gaps[0]["gap_s"] == pytest.approx(0.1)
    ref = run(tmp_path / "r", [f"input={sims['gcsv'] / 'seq1.mp4'}",
                               f"lens={sims['gcsv'] / 'lens.json'}", f"out_dir={tmp_path / 'f'}",
                               "method=gyro"])  # fmt: skip
    assert ref["input_info"]["frame_gaps"] == []
    got, want = _frames(tmp_path / "o"), _frames(tmp_path / "f")
    assert set(got) < set(want)
    assert all(np.array_equal(got[k], want[k]) for k in got)  # each frame at its own time


# ------------------------------------------------------------------------------ bad inputs
def _plain_video(path: Path, frames: int = 3) -> Path:
    with av.open(str(path), mode="w", format="mp4") as c:
        s = c.add_stream("libx264", rate=20)
        s.width, s.height, s.pix_fmt = RAW[0], RAW[1], "yuv420p"
        for i in range(frames):
            f = av.VideoFrame.from_ndarray(np.full((RAW[1], RAW[0]), 40 * i, np.uint8),
                                           format="gray").reformat(format="yuv420p")  # fmt: skip
            for p in s.encode(f):
                c.mux(p)
        for p in s.encode():
            c.mux(p)
    return path


def _expect(tmp_path: Path, overrides: list[str], pattern: str) -> None:
    """``src.correct`` refuses with one line matching ``pattern``; nothing is written."""
    out = tmp_path / "out"
    out.mkdir(exist_ok=True)
    (out / "keep.txt").write_text("mine")
    with pytest.raises(RecordingError) as err:
        run(tmp_path, [*overrides, f"out_dir={out}", "method=gyro"])
    assert "\n" not in str(err.value)
    assert re.search(pattern, str(err.value)), str(err.value)
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]


def test_bad_video_inputs(sims, tmp_path):
    seq = _gcsv_copy(sims, tmp_path)
    lens = seq / "lens.json"
    # a video without a gyro stream (no telemetry, no .gcsv beside it)
    plain = _plain_video(tmp_path / "plain.mp4")
    _expect(tmp_path, [f"input={plain}", f"lens={lens}"],
            r"plain\.mp4: no gyroscope data: telemetry-parser finds no motion metadata in it .*"
            r"needs a Gyroflow \.gcsv log beside it \(plain\.gcsv\)")  # fmt: skip
    # a truncated MP4 (its index is at the end: nothing to read)
    data = (seq / "seq1.mp4").read_bytes()
    trunc = tmp_path / "trunc.mp4"
    trunc.write_bytes(data[: len(data) * 3 // 4])
    shutil.copy(seq / "seq1.gcsv", tmp_path / "trunc.gcsv")
    _expect(
        tmp_path,
        [f"input={trunc}", f"lens={lens}"],
        r"trunc\.mp4: cannot be read as a video \(.*a truncated or corrupt file\?\)",
    )
    # gyro times that go backwards
    lines = (seq / "seq1.gcsv").read_text().splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("t,")) + 1
    lines[head + 20], lines[head + 21] = lines[head + 21], lines[head + 20]
    (seq / "seq1.gcsv").write_text("\n".join(lines) + "\n")
    _expect(
        tmp_path,
        [f"input={seq / 'seq1.mp4'}", f"lens={lens}"],
        r"seq1\.gcsv: gyroscope sample times go backwards \(or repeat\) at sample 21",
    )
    # a readout direction other than top to bottom
    text = (sims["gcsv"] / "seq1.gcsv").read_text()
    (seq / "seq1.gcsv").write_text(
        text.replace("frame_readout_direction,0", "frame_readout_direction,1")
    )
    _expect(
        tmp_path,
        [f"input={seq / 'seq1.mp4'}", f"lens={lens}"],
        r"seq1\.gcsv: frame_readout_direction is bottom to top; only a top-to-bottom readout",
    )
    # an IMU log that stops early: the frames it does not cover are skipped with the reason
    lines = text.splitlines()
    head = next(i for i, line in enumerate(lines) if line.startswith("t,")) + 1
    meta = json.loads((seq / "sim" / "meta.json").read_text())
    last = meta["frame_ns"][2]
    kept = [line for line in lines[head:] if int(line.split(",")[0]) < last]
    (seq / "seq1.gcsv").write_text("\n".join(lines[:head] + kept) + "\n")
    s = run(tmp_path, [f"input={seq / 'seq1.mp4'}", f"lens={lens}", f"out_dir={tmp_path / 'c'}",
                       "method=gyro"])  # fmt: skip
    assert s["frames_written"] == 2
    assert [f["reason"] for f in s["frames_skipped"]] == ["IMU does not cover the readout"] * 2
    (seq / "seq1.gcsv").write_text(text)
    # no lens calibration at all
    _expect(
        tmp_path,
        [f"input={seq / 'seq1.mp4'}"],
        r"seq1\.mp4: a video has no lens calibration; give lens=<Gyroflow lens profile JSON>",
    )
    # a lens profile of another aspect ratio
    doc = json.loads(lens.read_text())
    doc["calib_dimension"] = {"w": 160, "h": 90}
    other = tmp_path / "lens_16by9.json"
    other.write_text(json.dumps(doc))
    _expect(tmp_path, [f"input={seq / 'seq1.mp4'}", f"lens={other}"],
            r"lens=.*lens_16by9\.json: calibrated at 160x90 \(aspect 1\.7778\), but .*seq1\.mp4 "
            r"is 160x128 \(aspect 1\.2500, 29\.7% off, more than 1%\)")  # fmt: skip
    (tmp_path / "broken.json").write_text("{not json")
    _expect(
        tmp_path,
        [f"input={seq / 'seq1.mp4'}", f"lens={tmp_path / 'broken.json'}"],
        r"lens=.*broken\.json: not a Gyroflow lens profile \(JSON\)",
    )
    # an unknown readout: neither the log nor the lens profile states one
    (seq / "seq1.gcsv").write_text(
        text.replace("frame_readout_time,30.151595099999998\nframe_readout_direction,0\n", "")
    )
    doc = json.loads(lens.read_text())
    doc["frame_readout_time"] = None
    (tmp_path / "lens_noreadout.json").write_text(json.dumps(doc))
    _expect(tmp_path, [f"input={seq / 'seq1.mp4'}", f"lens={tmp_path / 'lens_noreadout.json'}"],
            r"no rolling-shutter row delay \(readout\) for .*seq1\.mp4: give readout_s=<s, first "
            r"row to last> \(or row_delay_s=<s per row>\), a lens profile with a "
            r"frame_readout_time \(lens=<Gyroflow lens JSON>, videos\), or a Kalibr camchain "
            r"with line_delay \(calib=")  # fmt: skip
    no_readout = tmp_path / "lens_noreadout.json"
    args = [f"input={seq / 'seq1.mp4'}", f"lens={no_readout}", f"out_dir={tmp_path / 'r'}"]
    s = run(tmp_path, [*args, "method=gyro", "readout_s=0.0301516"])
    assert s["frames_written"] == 4 and s["timing"]["row_delay_source"].startswith("readout_s=")


@needs_karma
def test_karma_bad_lens_and_truncated_clip(tmp_path):
    doc = json.loads(LENS.read_text())
    doc["calib_dimension"] = {"w": 4000, "h": 3000}  # a 4:3 mode
    other = tmp_path / "lens_4by3.json"
    other.write_text(json.dumps(doc))
    _expect(tmp_path, [f"input={KARMA}", f"lens={other}"],
            r"lens_4by3\.json: calibrated at 4000x3000 \(aspect 1\.3333\), but .*karma\.mp4 is "
            r"854x480 \(aspect 1\.7792, 33\.4% off")  # fmt: skip
    trunc = tmp_path / "karma.mp4"
    data = KARMA.read_bytes()
    trunc.write_bytes(data[: len(data) // 2])
    _expect(tmp_path, [f"input={trunc}", f"lens={LENS}"], r"karma\.mp4: cannot be read as a video")


@pytest.mark.slow
@needs_karma
def test_karma_is_corrected(tmp_path):
    """The issue's command without quality=true (about a minute on 2 cores)."""
    out = tmp_path / "karma"
    s = run(tmp_path, [f"input={KARMA}", f"lens={LENS}", "method=gyro", f"out_dir={out}",
                       "export=video"])  # fmt: skip
    assert s["frames_total"] == 362 and s["frames_written"] == 361
    assert s["frames_skipped"] == [{"stamp_ns": 12045366667, "cause": "imu",
                                    "reason": "IMU does not cover the readout"}]  # fmt: skip
    assert s["camera"]["size"] == [854, 480]
    assert cv2.imread(str(next((out / "frames").glob("*.png"))), 0).shape == (480, 854)
    with av.open(s["outputs"]["video"]) as c:
        assert c.streams.video[0].frames == 361
