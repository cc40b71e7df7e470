"""ROS bags in and out: ``python -m src.simulate format=rosbag1|rosbag2|mcap`` records the same
recording as ``format=euroc``; ``src.correct`` corrects each to the same frames; ``export=rosbag``
gives back a bag ``rosbags`` reads with every input topic and message count plus the corrected
topic; the message decoding (image encodings, CameraInfo models); the bad bags of issue 17.

Recordings are 160 x 128 raw, 4 frames of the handheld preset.
"""

from __future__ import annotations

import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from rosbags.highlevel import AnyReader

from src.data.recording import detect_format, open_recording
from src.formats.recording import RecordingError
from src.formats.rosbag import (
    CAMERA_INFO,
    COMPRESSED_IMAGE,
    IMAGE,
    IMU,
    BagMessageError,
    BagWriter,
    bag_kind,
    camera_info_fields,
    camera_info_msg,
    gray_from_message,
    image_msg,
    imu_msg,
    typestore,
)
from src.inference.bag_export import BagExportError
from src.sim import record_dataset
from src.sim.record import bag_path
from tests.conftest import correct_run as run

RAW = (160, 128)
KINDS = ("rosbag1", "rosbag2", "mcap")


def _record(root: Path, fmt: str) -> Path:
    return record_dataset(root, seqs=(1,), frames=4, seed=5, raw_resolution=RAW, fmt=fmt,
                          progress=False)[0]  # fmt: skip


@pytest.fixture(scope="module")
def recordings(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("bags")
    return {fmt: _record(base / fmt, fmt) for fmt in ("euroc", *KINDS)}


def _topics(path: Path) -> dict[str, tuple[str, int]]:
    with AnyReader([path]) as r:
        out: dict[str, tuple[str, int]] = {}
        for c in r.connections:
            out[c.topic] = (c.msgtype, out.get(c.topic, ("", 0))[1] + c.msgcount)
        return out


def _frames(out: Path) -> dict[str, np.ndarray]:
    return {
        p.name: cv2.imread(str(p), cv2.IMREAD_UNCHANGED)
        for p in sorted((out / "frames").glob("*.png"))
    }


# ------------------------------------------------------------------------------- recordings
def test_simulate_writes_each_bag_kind(recordings):
    for kind in KINDS:
        seq = recordings[kind]
        bag = bag_path(seq, 1, kind)
        assert bag_kind(bag) == kind and detect_format(seq) == kind
        assert (seq / "sim" / "meta.json").is_file() and (seq / "camchain-imucam.yaml").is_file()
        assert not (seq / ".render").exists()  # the rendered frames are packed and deleted
        topics = _topics(bag)
        assert topics == {
            "/cam0/image_raw": (IMAGE, 4),
            "/cam0/camera_info": (CAMERA_INFO, 4),
            "/imu0": (IMU, topics["/imu0"][1]),
        }
        rec = open_recording(seq)
        ref = open_recording(recordings["euroc"])
        assert rec.format == kind and rec.root == bag and rec.truth == seq / "sim"
        np.testing.assert_array_equal(rec.frame_ns, ref.frame_ns)  # header stamps
        np.testing.assert_array_equal(rec.imu.ns, ref.imu.ns)
        np.testing.assert_array_equal(rec.imu.gyro, ref.imu.gyro)
        for i in range(len(rec)):
            np.testing.assert_array_equal(rec.read_frame(i), ref.read_frame(i))
        np.testing.assert_array_equal(rec.read_frame(2), ref.read_frame(2))  # random access
        assert rec.camera.row_delay_s == ref.camera.row_delay_s
        np.testing.assert_array_equal(rec.camera.T_cam_imu, ref.camera.T_cam_imu)
        rec.close()


def test_each_bag_kind_corrects_to_the_euroc_frames_and_gives_a_bag_back(recordings, tmp_path):
    ref = run(tmp_path / "euroc", [f"input={recordings['euroc']}", f"out_dir={tmp_path / 'e'}",
                                   "method=gyro", "score=true"])  # fmt: skip
    want = _frames(tmp_path / "e")
    assert len(want) == 4
    for kind in KINDS:
        out = tmp_path / kind
        s = run(tmp_path / f"h{kind}", [f"input={recordings[kind]}", f"out_dir={out}",
                                        "method=gyro", "score=true", "export=rosbag"])  # fmt: skip
        got = _frames(out)
        assert got.keys() == want.keys()
        assert all(np.array_equal(got[k], want[k]) for k in want)
        assert s["score"]["epe_corrected"] == ref["score"]["epe_corrected"]
        assert s["format"] == kind and s["input_info"]["image_topic"] == "/cam0/image_raw"
        bag_in = bag_path(recordings[kind], 1, kind)
        bag_out = Path(s["outputs"]["rosbag"])
        assert bag_kind(bag_out) == kind and bag_out.parent == out / "rosbag"
        topics_in, topics_out = _topics(bag_in), _topics(bag_out)
        assert topics_out == {
            **topics_in,
            "/cam0/image_raw/rs_corrected": (IMAGE, 4),
            "/cam0/image_raw/rs_corrected/camera_info": (CAMERA_INFO, 4),
        }
        stamps = [int(line.split()[0]) for line in (out / "times.txt").read_text().splitlines()
                  if not line.startswith("#")]  # fmt: skip
        with AnyReader([bag_out]) as r, AnyReader([bag_in]) as r_in:
            conns = [c for c in r.connections if c.topic.endswith("rs_corrected")]
            msgs = [r.deserialize(raw, c.msgtype) for c, _, raw in r.messages(connections=conns)]
            got_stamps = [m.header.stamp.sec * 10**9 + m.header.stamp.nanosec for m in msgs]
            assert got_stamps == stamps  # the reference row's time
            for m, name in zip(msgs, sorted(want), strict=True):
                assert np.array_equal(gray_from_message(m, IMAGE), want[name])
            # the input topics are copied unchanged, byte for byte
            raw_in = [(c.topic, t, bytes(d)) for c, t, d in r_in.messages()]
            raw_out = [(c.topic, t, bytes(d)) for c, t, d in r.messages()
                       if not c.topic.startswith("/cam0/image_raw/rs_corrected")]  # fmt: skip
            assert sorted(raw_in) == sorted(raw_out)


def test_export_to_another_bag_kind(recordings, tmp_path):
    s = run(tmp_path, [f"input={recordings['rosbag1']}", f"out_dir={tmp_path / 'o'}",
                       "method=gyro", "export=[mcap,rosbag2]"])  # fmt: skip
    topics_in = _topics(bag_path(recordings["rosbag1"], 1, "rosbag1"))
    for kind in ("mcap", "rosbag2"):
        out = Path(s["outputs"][kind])
        assert bag_kind(out) == kind
        topics = _topics(out)
        assert {t: n for t, (_, n) in topics.items()} == {
            **{t: n for t, (_, n) in topics_in.items()},
            "/cam0/image_raw/rs_corrected": 4,
            "/cam0/image_raw/rs_corrected/camera_info": 4,
        }
    # a recording that is no bag: export=rosbag needs a kind, a kind writes the IMU + frames
    with pytest.raises(BagExportError, match=r"export=rosbag writes a bag of the input's kind"):
        run(tmp_path, [f"input={recordings['euroc']}", f"out_dir={tmp_path / 'e'}",
                       "method=gyro", "export=rosbag"])  # fmt: skip
    s = run(tmp_path, [f"input={recordings['euroc']}", f"out_dir={tmp_path / 'e2'}",
                       "method=gyro", "export=rosbag1"])  # fmt: skip
    imu_n = len(open_recording(recordings["euroc"]).imu.ns)
    assert _topics(Path(s["outputs"]["rosbag1"])) == {
        "/imu0": (IMU, imu_n),
        "/cam0/image_raw/rs_corrected": (IMAGE, 4),
        "/cam0/image_raw/rs_corrected/camera_info": (CAMERA_INFO, 4),
    }


def test_camera_info_calibration_with_T_cam_imu_gives_the_same_frames(recordings, tmp_path):
    seq = tmp_path / "seq"
    shutil.copytree(recordings["rosbag2"], seq)
    ref = open_recording(seq)
    (seq / "camchain-imucam.yaml").unlink()
    T = ref.camera.T_cam_imu.tolist()
    with pytest.raises(RecordingError, match=r"no rolling-shutter row delay"):
        open_recording(seq)
    readout = ref.camera.row_delay_s * (RAW[1] - 1)
    rec = open_recording(seq, readout_s=readout, T_cam_imu=T)
    assert rec.info["calibration"] == "CameraInfo on /cam0/camera_info"
    np.testing.assert_allclose(rec.camera.intrinsics, ref.camera.intrinsics, rtol=1e-12)
    np.testing.assert_allclose(rec.camera.distortion, ref.camera.distortion, rtol=1e-12)
    assert rec.camera.distortion_model == "equidistant"
    s = run(tmp_path, [f"input={seq}", f"out_dir={tmp_path / 'o'}", "method=gyro",
                       f"readout_s={readout!r}", f"T_cam_imu={T}"])  # fmt: skip
    a = run(
        tmp_path, [f"input={recordings['rosbag2']}", f"out_dir={tmp_path / 'a'}", "method=gyro"]
    )
    assert s["frames_written"] == a["frames_written"] == 4
    fa, fb = _frames(tmp_path / "o"), _frames(tmp_path / "a")
    assert fa.keys() == fb.keys()
    # the readout given in seconds differs from the camchain's row delay by float rounding only
    assert max(int(np.abs(fa[k].astype(int) - fb[k]).max()) for k in fa) <= 1


# --------------------------------------------------------------------------------- messages
def test_image_encodings_and_camera_info_models():
    rng = np.random.default_rng(0)
    bgr = rng.integers(0, 256, (6, 5, 3), dtype=np.uint8)
    gray = cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY)
    for kind in ("rosbag1", "rosbag2"):
        ts = typestore(kind)
        base = image_msg(ts, kind, gray, 5, "cam")
        assert np.array_equal(gray_from_message(base, IMAGE), gray)
        colour = image_msg(ts, kind, bgr, 5, "cam")  # a colour run's export: bgr8
        assert (colour.encoding, colour.step, base.encoding) == ("bgr8", 15, "mono8")
        assert np.array_equal(gray_from_message(colour, IMAGE), gray)
        Img = ts.types[IMAGE]

        def make(enc, data, step, big=0, ts=ts, Img=Img, base=base):
            raw = np.ascontiguousarray(data).reshape(-1).view(np.uint8)
            return Img(header=base.header, height=6, width=5, encoding=enc, is_bigendian=big,
                       step=step, data=raw)  # fmt: skip

        assert np.array_equal(gray_from_message(make("bgr8", bgr, 15), IMAGE), gray)
        rgb = np.ascontiguousarray(bgr[..., ::-1])
        assert np.array_equal(gray_from_message(make("rgb8", rgb, 15), IMAGE), gray)
        g16 = gray.astype(np.uint16) * 257
        assert np.array_equal(gray_from_message(make("mono16", g16.astype("<u2"), 10), IMAGE), gray)
        assert np.array_equal(
            gray_from_message(make("16UC1", g16.astype(">u2"), 10, big=1), IMAGE), gray
        )
        padded = np.zeros((6, 8), np.uint8)
        padded[:, :5] = gray
        assert np.array_equal(gray_from_message(make("mono8", padded, 8), IMAGE), gray)
        _ok, png = cv2.imencode(".png", bgr)
        comp = ts.types[COMPRESSED_IMAGE](header=base.header, format="png", data=png.reshape(-1))
        assert np.array_equal(gray_from_message(comp, COMPRESSED_IMAGE), gray)
        with pytest.raises(BagMessageError, match=r"encoding 'bayer_rggb8' is not supported"):
            gray_from_message(make("bayer_rggb8", gray, 5), IMAGE)
        with pytest.raises(BagMessageError, match=r"needs 90 bytes"):
            gray_from_message(make("bgr8", bgr[:3], 15), IMAGE)
        k = np.array([400.0, 401.0, 80.0, 60.0])
        for model, dist in (("radtan", [0.1, -0.02, 0.001, 0.002, 0.003]),
                            ("equidistant", [0.1, 0.02, -0.01, 0.001])):  # fmt: skip
            msg = camera_info_msg(ts, kind, k, model, dist, (160, 120), 7, "cam")
            f = camera_info_fields(msg)
            np.testing.assert_array_equal(f["intrinsics"], k)
            assert f["distortion_model"] == model and f["resolution"] == (160, 120)
            np.testing.assert_array_equal(f["distortion"], dist)
        bad = camera_info_msg(ts, kind, k, "radtan", [0] * 5, (160, 120), 7, "cam")
        bad.distortion_model = "rational_polynomial"
        with pytest.raises(BagMessageError, match=r"'rational_polynomial' is not supported"):
            camera_info_fields(bad)


# -------------------------------------------------------------------------------- bad bags
def _bag(path: Path, kind: str, images: dict[str, list[int]], imu_ns: list[int] | None,
         receive_offset_ns: int = 0) -> Path:  # fmt: skip
    """A small bag: topic -> image header stamps, an IMU topic with ``imu_ns`` stamps; the bag
    (receive) times increase: the sorted stamps plus ``receive_offset_ns``."""
    with BagWriter(path, kind) as w:
        for topic, stamps in images.items():
            c = w.connection(topic, IMAGE)
            for i, (t, t_bag) in enumerate(zip(stamps, sorted(stamps), strict=True)):
                msg = image_msg(w.ts, kind, np.full((8, 10), 10 * i, np.uint8), t, "cam", i)
                w.write(c, t_bag + receive_offset_ns, msg, IMAGE)
        if imu_ns is not None:
            c = w.connection("/imu", IMU)
            for i, (t, t_bag) in enumerate(zip(imu_ns, sorted(imu_ns), strict=True)):
                msg = imu_msg(w.ts, kind, t, (0, 0, 0), (0, 0, 9.8), "imu", i)
                w.write(c, t_bag + receive_offset_ns, msg, IMU)
    return path


def test_topics_header_stamps_and_bad_bags(tmp_path):
    stamps = [10**9 + k * 50_000_000 for k in range(3)]
    imu = [10**9 + k * 5_000_000 for k in range(40)]
    bag = _bag(tmp_path / "two.bag", "rosbag1", {"/a/image": stamps, "/b/image": stamps}, imu)
    with pytest.raises(RecordingError) as err:
        open_recording(bag)
    msg = str(err.value)
    assert "two.bag: 2 Image or CompressedImage topics (/a/image, /b/image); choose one with " \
           "image_topic=<topic>" in msg  # fmt: skip
    assert "/a/image (sensor_msgs/msg/Image, 3 msgs); /b/image (sensor_msgs/msg/Image, 3 msgs); " \
           "/imu (sensor_msgs/msg/Imu, 40 msgs)" in msg and "\n" not in msg  # fmt: skip
    with pytest.raises(
        RecordingError, match=r"two\.bag: no topic /c/image \(image_topic=\); the bag has: /a/image"
    ):
        open_recording(bag, image_topic="/c/image")
    with pytest.raises(
        RecordingError,
        match=r"imu_topic=/a/image is a sensor_msgs/msg/Image topic, not sensor_msgs/msg/Imu",
    ):
        open_recording(bag, image_topic="/a/image", imu_topic="/a/image")
    # no calibration: CameraInfo missing
    with pytest.raises(RecordingError, match=r"two\.bag: no CameraInfo topic"):
        open_recording(bag, image_topic="/a/image")
    # header stamps, not receive times
    chain = tmp_path / "chain"
    chain.mkdir()
    shifted = _bag(
        chain / "late", "rosbag2", {"/cam/image": stamps}, imu, receive_offset_ns=7_000_000
    )
    (chain / "camchain-imucam.yaml").write_text(
        "cam0:\n  camera_model: pinhole\n  intrinsics: [10, 10, 5, 4]\n  distortion_model: none\n"
        "  distortion_coeffs: []\n  resolution: [10, 8]\n"
        "  T_cam_imu: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n"
        "  line_delay: 0.0001\n  rostopic: /cam/image\n"
    )
    rec = open_recording(shifted)
    np.testing.assert_array_equal(rec.frame_ns, stamps)
    np.testing.assert_array_equal(rec.imu.ns, imu)
    assert rec.read_frame(2).max() == 20 and rec.read_frame(0).max() == 0
    rec.close()
    # stamps that go backwards: images, IMU
    back = _bag(
        chain / "back_img.bag", "rosbag1", {"/cam/image": [stamps[0], stamps[2], stamps[1]]}, imu
    )
    with pytest.raises(
        RecordingError,
        match=r"back_img\.bag: image topic /cam/image: header stamps go backwards "
        r"\(or repeat\) at message 2",
    ):
        open_recording(back)
    imu_back = [*imu[:10], imu[5], *imu[11:]]
    back = _bag(chain / "back_imu.bag", "rosbag1", {"/cam/image": stamps}, imu_back)
    with pytest.raises(
        RecordingError,
        match=r"back_imu\.bag: IMU topic /imu: header stamps go backwards \(or repeat\) "
        r"at message 10",
    ):
        open_recording(back)
    # a bag without the IMU: method=gyro refuses, nothing written
    no_imu = _bag(chain / "no_imu.bag", "rosbag1", {"/cam/image": stamps}, None)
    out = tmp_path / "out"
    with pytest.raises(
        Exception, match=r"no_imu\.bag: method=gyro needs IMU samples, and the recording has none"
    ):
        run(tmp_path, [f"input={no_imu}", f"out_dir={out}", "method=gyro"])
    # a truncated bag and a file that is no bag
    trunc = chain / "trunc.bag"
    data = (chain / "back_img.bag").read_bytes()
    trunc.write_bytes(data[: len(data) // 2])
    with pytest.raises(
        RecordingError,
        match=r"trunc\.bag: cannot be read as a ROS bag|trunc\.bag: topic /cam/image breaks off",
    ):
        open_recording(trunc)
    assert shifted.is_dir()


def test_nothing_written_on_a_bad_bag(recordings, tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("mine")
    with pytest.raises(RecordingError, match=r"no topic /nope"):
        run(tmp_path, [f"input={recordings['mcap']}", f"out_dir={out}", "image_topic=/nope"])
    assert sorted(p.name for p in out.iterdir()) == ["keep.txt"]
    assert (out / "keep.txt").read_text() == "mine"
