"""The input layer (issue 27 items 1-3, the bad inputs; issue 31's reader units and messages): the
reader registry and its one shared input config, the description file ``recording.yaml``, the
camchain round trips of ``src.calibrate`` -> ``calib=``. Simulated recordings, 160 x 128 raw, 4
frames (the round trips: 320 x 256, 12 frames of the rotation preset, for the calibration).
"""

from __future__ import annotations

import json
import math
import shutil
from dataclasses import fields
from pathlib import Path

import numpy as np
import pytest
import yaml

from src.calibrate import calibrate
from src.data.readers import READERS, get_reader
from src.data.readers.options import CommonOptions, input_defaults, input_options
from src.data.recording import open_input, open_recording
from src.formats.recording import FORMATS, RecordingError
from src.sim import record_dataset
from src.utils.errors import USER_ERROR_EXIT, UserError
from tests.conftest import ROOT, compose_config, run_app

RAW = (160, 128)
PHONE = ROOT / "samples" / "phone-cc9pro-car"


@pytest.fixture(scope="module")
def sims(tmp_path_factory) -> dict[str, Path]:
    base = tmp_path_factory.mktemp("input_layer")
    return {
        fmt: record_dataset(
            base / fmt, seqs=(1,), frames=4, seed=5, raw_resolution=RAW, fmt=fmt, progress=False
        )[0]
        for fmt in ("euroc", "tumrs", "whu", "mcap", "gcsv")
    }


def _cfg(command: str, tmp_path: Path, overrides: list[str]):
    return compose_config(command, overrides, output_dir=tmp_path / f"hydra_{command}")


# ------------------------------------------------------------------------- registry and config
def test_registry_lists_every_layout_once():
    assert sorted(READERS) == sorted(FORMATS)
    for name in READERS:
        reader = get_reader(name)
        assert reader.name == name and reader.looks_for
    # one default per key, whichever readers declare it
    defaults = input_defaults()
    assert {f.name for f in fields(CommonOptions)} <= set(defaults)
    assert defaults["allow_stabilized"] is False and defaults["camera"] == "cam0"


# the commands composing the shared input node (conf/<command>.yaml: input_options)
COMMANDS = ("correct", "calibrate", "bench")


def test_every_input_key_is_accepted_by_both_commands_with_one_meaning(sims, tmp_path):
    given = {
        "format": "euroc",
        "calib": "/x/camchain.yaml",
        "camera": "cam1",
        "row_delay_s": "1e-5",
        "readout_s": "0.02",
        "timeshift_cam_imu": "0.004",
        "readout_direction": "bottom_to_top",
        "T_cam_imu": "[[0,1,0],[-1,0,0],[0,0,1]]",
        "whu_layout": "/x/layout.yaml",
        "image_topic": "/cam1/image_raw",
        "imu_topic": "/imu1",
        "camera_info_topic": "/ci",
        "lens": "/x/lens.json",
        "imu_orientation": "YxZ",
        "allow_stabilized": "true",
        "gyro_log": "/x/log.gcsv",
    }
    assert set(given) == set(input_defaults())  # a new reader's key is added here too
    overrides = [f"{k}={v}" for k, v in given.items()]
    seen = [input_options(_cfg(c, tmp_path, overrides)) for c in COMMANDS]
    assert seen[0] == seen[1] == seen[2]
    assert seen[0]["readout_s"] == 0.02 and seen[0]["allow_stabilized"] is True
    assert seen[0]["T_cam_imu"] == [[0, 1, 0], [-1, 0, 0], [0, 0, 1]]
    # the same opened recording, through either command's config
    T = "[[0,1,0,0],[-1,0,0,0],[0,0,1,0],[0,0,0,1]]"
    for fmt, extra in (
        ("euroc", ["readout_s=0.021", "timeshift_cam_imu=0.003", f"T_cam_imu={T}"]),
        ("mcap", ["image_topic=/cam0/image_raw", "readout_direction=bottom_to_top"]),
        ("gcsv", [f"lens={sims['gcsv'] / 'lens.json'}", "imu_orientation=xyZ"]),
    ):
        recs = [
            open_input(_cfg(c, tmp_path, [f"input={sims[fmt]}", *extra]), False) for c in COMMANDS
        ]
        a = recs[0].camera
        for rec in recs[1:]:
            b = rec.camera
            assert recs[0].format == rec.format == fmt
            np.testing.assert_array_equal(a.T_cam_imu, b.T_cam_imu)
            assert (a.row_delay_s, a.timeshift_cam_imu_s, a.readout_direction) == (
                b.row_delay_s,
                b.timeshift_cam_imu_s,
                b.readout_direction,
            )
            np.testing.assert_array_equal(recs[0].frame_ns, rec.frame_ns)
        for r in recs:
            r.close()
    assert a.T_cam_imu[0, 0] == -1.0  # xyZ: camera x = -IMU X


def test_bench_hands_input_and_its_keys_to_a_target_that_reads_one(tmp_path, monkeypatch, capsys):
    """src.bench input=<recording> lens=...: the target whose config has an input key gets them
    (target=calibrate: its input and open, its own interpolations still resolved); input keys
    without input=, or input= for a target of its own recordings, are one error line, exit 2."""
    from src.bench import target_config

    karma, lens = ROOT / "samples" / "karma.mp4", ROOT / "samples" / "gyroflow-lens.json"
    cfg = _cfg("bench", tmp_path, ["target=calibrate", f"input={karma}", f"lens={lens}",
                                   "imu_orientation=YxZ"])  # fmt: skip
    target = target_config(cfg)
    assert target.input == str(karma)
    assert dict(target.open) == {"lens": str(lens), "imu_orientation": "YxZ"}
    assert target.raw_dir == str(ROOT / "data" / "bench_calibrate")
    assert target_config(_cfg("bench", tmp_path, ["target=calibrate"])).input is None
    for args, message in (
        (["target=calibrate", f"lens={lens}"], "error: lens=: input keys are read with input="),
        (["target=sim", f"input={karma}"],
         "error: input=.*karma.mp4: target=sim measures its own recordings; input= is read by "
         "target=calibrate"),
    ):  # fmt: skip
        code = run_app("bench", [*args, f"hydra.run.dir={tmp_path / 'hydra_bench'}"], monkeypatch)
        err = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
        assert code == USER_ERROR_EXIT and len(err) == 1, err
        import re

        assert re.match(message, err[0]), err[0]


def test_calibrate_takes_the_options_it_refused_before(sims, tmp_path):
    """The issue's first failure: src.calibrate input=<video> lens=... said 'lens' is not in
    struct; it now reaches the reader (which finds 4 frames too few to calibrate)."""
    seq = sims["gcsv"]
    cfg = _cfg(
        "calibrate",
        tmp_path,
        [
            f"input={seq / 'seq1.mp4'}",
            f"lens={seq / 'lens.json'}",
            f"out_dir={tmp_path / 'cal'}",
            "progress=false",
        ],
    )
    with pytest.raises(UserError, match=r"seq1\.mp4: 4 frames; the calibration needs") as err:
        calibrate(cfg)
    assert "lens" not in str(err.value)
    assert not (tmp_path / "cal").exists()


def test_auto_says_what_each_reader_looked_for(tmp_path):
    (tmp_path / "empty").mkdir()
    with pytest.raises(RecordingError) as err:
        open_recording(tmp_path / "empty")
    msg = str(err.value)
    for name in READERS:
        assert f"{name}: {get_reader(name).looks_for}" in msg


def test_an_option_of_another_layout_is_refused(sims):
    with pytest.raises(RecordingError, match=r"tumrs reader, which has no option lens="):
        open_recording(sims["tumrs"], lens="x.json")
    with pytest.raises(RecordingError, match=r"euroc reader, which has no option image_topic="):
        open_recording(sims["euroc"], image_topic="/cam0/image_raw")
    with pytest.raises(RecordingError, match=r"readout_s='abc': must be a number"):
        open_recording(sims["euroc"], readout_s="abc")


def test_calib_given_to_a_layout_without_one(sims, tmp_path):
    """calib= replaces a TUM-RS / WHU camera (a camchain of src.calibrate read back)."""
    rec = open_recording(sims["tumrs"])
    from src.formats.kalibr import camchain_block, kalibr_camchain_text

    cam = rec.camera
    chain = tmp_path / "chain.yaml"
    block = camchain_block(cam.with_overrides(readout_s=0.0123, timeshift_cam_imu_s=0.002))
    chain.write_text(kalibr_camchain_text({"cam0": block}))
    back = open_recording(sims["tumrs"], calib=chain)
    assert back.camera.row_delay_s == pytest.approx(0.0123 / (RAW[1] - 1))
    assert back.camera.timeshift_cam_imu_s == 0.002
    np.testing.assert_array_equal(back.camera.T_cam_imu, cam.T_cam_imu)


# ------------------------------------------------------------------------ the description file
def _described(euroc: Path, root: Path, **changes) -> Path:
    """The EuRoC recording re-laid out as a phone logger would: frames/frame-<n>.png, frame
    times in s (one a line), the gyro in deg/s with its time last, a recording.yaml."""
    rec = open_recording(euroc)
    root.mkdir(parents=True)
    (root / "frames").mkdir()
    for n, path in enumerate(rec.images, start=1):
        shutil.copy(path, root / "frames" / f"frame-{n}.png")
    (root / "times.txt").write_text("".join(f"{t / 1e9:.9f}\n" for t in rec.frame_ns))
    rows = [
        ",".join([*(repr(float(x)) for x in g), f"{t / 1e9:.9f}"])
        for t, g in zip(rec.imu.ns, np.degrees(rec.imu.gyro), strict=True)
    ]
    (root / "gyro.csv").write_text("wx,wy,wz,t\n" + "\n".join(rows) + "\n")
    doc = {
        "frames": "frames/frame-{n}.png",
        "frame_times": {"file": "times.txt", "unit": "s", "row": "number"},
        "gyro": {
            "file": "gyro.csv",
            "columns": [0, 1, 2],
            "time_column": 3,
            "unit": "deg/s",
            "time_unit": "s",
            "skip_rows": 1,
        },
        "camera": {
            "intrinsics": rec.camera.intrinsics.tolist(),
            "distortion_model": rec.camera.distortion_model,
            "distortion": rec.camera.distortion.tolist(),
        },
        "T_cam_imu": rec.camera.T_cam_imu.tolist(),
        "readout_s": float(rec.camera.row_delay_s * (RAW[1] - 1)),
    }
    doc.update(changes)
    (root / "recording.yaml").write_text(yaml.safe_dump(doc, sort_keys=False))
    return root


def test_description_file_reads_the_recording_it_describes(sims, tmp_path):
    ref = open_recording(sims["euroc"])
    rec = open_recording(_described(sims["euroc"], tmp_path / "phone"))
    assert rec.format == "description" and len(rec) == len(ref)
    np.testing.assert_array_equal(rec.frame_ns, ref.frame_ns)
    np.testing.assert_array_equal(rec.imu.ns, ref.imu.ns)
    np.testing.assert_allclose(rec.imu.gyro, ref.imu.gyro, rtol=1e-12, atol=1e-15)
    np.testing.assert_array_equal(rec.imu.acc, 0.0)
    np.testing.assert_array_equal(rec.read_frame(2), ref.read_frame(2))
    np.testing.assert_array_equal(rec.camera.T_cam_imu, ref.camera.T_cam_imu)
    assert rec.camera.row_delay_s == pytest.approx(ref.camera.row_delay_s, rel=1e-12)
    assert rec.info["timeshift_cam_imu"].startswith("unknown: 0 assumed")
    # the file itself as input=, the same recording
    same = open_recording(tmp_path / "phone" / "recording.yaml")
    np.testing.assert_array_equal(same.frame_ns, rec.frame_ns)


def test_description_file_of_a_video(sims, tmp_path):
    """frames: one video, decoded in order; its times from the times file, not the video's."""
    seq = sims["gcsv"]
    ref = open_recording(seq / "seq1.mp4", lens=seq / "lens.json")
    root = tmp_path / "vid"
    root.mkdir()
    shutil.copy(seq / "seq1.mp4", root / "movie.mp4")
    shift = 1_000_000_000
    (root / "frame_timestamps.txt").write_text("".join(f"{t + shift}\n" for t in ref.frame_ns))
    rows = [",".join([str(t + shift), *(repr(float(x)) for x in g)])
            for t, g in zip(ref.imu.ns, ref.imu.gyro, strict=True)]  # fmt: skip
    (root / "gyro_accel.csv").write_text("Timestamp[nanosec],gx,gy,gz\n" + "\n".join(rows) + "\n")
    doc = {
        "frames": "movie.mp4",
        "frame_times": {"file": "frame_timestamps.txt", "unit": "ns"},
        "gyro": {"file": "gyro_accel.csv", "columns": [1, 2, 3], "time_column": 0,
                 "unit": "rad/s", "time_unit": "ns", "skip_rows": 1},
        "camera": {"lens": str(seq / "lens.json")},
        "T_cam_imu": "estimate",
    }  # fmt: skip
    (root / "recording.yaml").write_text(yaml.safe_dump(doc))
    rec = open_recording(root, require_row_delay=False)
    np.testing.assert_array_equal(rec.frame_ns, ref.frame_ns + shift)
    np.testing.assert_array_equal(rec.imu.gyro, ref.imu.gyro)
    np.testing.assert_array_equal(rec.read_frame(3), ref.read_frame(3))
    np.testing.assert_array_equal(rec.camera.intrinsics, ref.camera.intrinsics)
    # no readout_s: the lens profile's frame_readout_time is the readout
    from src.formats.lens_profile import read_lens_profile

    readout = read_lens_profile(seq / "lens.json").readout_s
    assert rec.estimate == ("T_cam_imu",) and readout > 0
    assert rec.camera.row_delay_s == pytest.approx(readout / (RAW[1] - 1), rel=1e-12)
    assert rec.camera.row_delay_source.startswith("frame_readout_time")


def test_description_estimate_is_said_and_refused_by_correct(sims, tmp_path):
    root = _described(sims["euroc"], tmp_path / "phone", T_cam_imu="estimate", readout_s="estimate")
    rec = open_recording(root, require_row_delay=False)
    assert rec.estimate == ("T_cam_imu", "readout")
    assert rec.camera.T_cam_imu is None and rec.camera.row_delay_s is None
    with pytest.raises(
        RecordingError,
        match=r"recording\.yaml says T_cam_imu and readout: "
        r"estimate; .*python -m src\.calibrate",
    ):
        open_recording(root)
    # what the user gives replaces the estimate
    rec = open_recording(root, readout_s=0.02, T_cam_imu=np.eye(4).tolist())
    assert rec.estimate == () and rec.camera.row_delay_s == pytest.approx(0.02 / (RAW[1] - 1))


@pytest.mark.skipif(not PHONE.is_dir(), reason="samples/phone-cc9pro-car is not here")
def test_the_phone_sample_opens_with_no_option():
    rec = open_recording(PHONE)
    assert len(rec) == 103 and rec.camera.resolution == (800, 600)
    assert rec.read_frame(0).shape == (600, 800)
    # frame N is line N of framestamp.txt (frames 99..201)
    lines = (PHONE / "framestamp.txt").read_text().split()
    assert rec.frame_ns[0] == round(float(lines[98]) * 1e9)
    assert rec.frame_ns[-1] == round(float(lines[200]) * 1e9)
    assert rec.imu.ns[0] < rec.frame_ns[0] and rec.imu.ns[-1] > rec.frame_ns[-1]


@pytest.mark.skipif(not PHONE.is_dir(), reason="samples/phone-cc9pro-car is not here")
def test_the_phone_sample_is_corrected_with_no_other_option(tmp_path):
    from tests.conftest import correct_run

    out = tmp_path / "out"
    s = correct_run(tmp_path, [f"input={PHONE}", "method=gyro", f"out_dir={out}", "max_frames=3"])
    assert s["frames_written"] == 3
    assert s["timing"]["row_delay_source"] == "readout_s 31.641 ms in recording.yaml"
    assert s["timing"]["timeshift_cam_imu_s"] == -0.002649
    # check=on: filmed from a car, the gyro removes little of the image motion (translation), but
    # with a translation allowed its rotation fits the tracks far better than none: not refused
    c = s["check"]
    assert c["share"] > 0.5 and "a translating camera whose gyro fits" in c["note"]
    assert c["epipolar_residual_px"] < 0.3 * c["epipolar_no_rotation_px"]
    # readout 0 (the no-truth metrics' reference run): the gyro still fits better than none
    s = correct_run(tmp_path, [f"input={PHONE}", "method=gyro", f"out_dir={tmp_path / 'r0'}",
                               "max_frames=3", "readout_s=1e-9"])  # fmt: skip
    c = s["check"]
    assert c["epipolar_no_rotation_px"] * 0.3 < c["epipolar_residual_px"] < 0.8 * c[
        "epipolar_no_rotation_px"]  # fmt: skip


@pytest.mark.slow
@pytest.mark.skipif(not PHONE.is_dir(), reason="samples/phone-cc9pro-car is not here")
def test_the_phone_sample_is_calibrated_with_no_other_option(tmp_path):
    out = tmp_path / "cal"
    res = calibrate(_cfg("calibrate", tmp_path, [f"input={PHONE}", f"out_dir={out}",
                                                 "progress=false", "frames=30"]))  # fmt: skip
    assert (out / "camchain-imucam.yaml").is_file() and res["row_delay_s"] > 0


def _expect_refused(tmp_path, monkeypatch, capsys, root: Path, pattern: str) -> None:
    """src.correct and src.calibrate refuse ``root`` with one ``error:`` line matching
    ``pattern`` and nothing else on the console (no config tree: extras.print_config is off by
    default in both), exit 2, no out_dir."""
    import re

    for command, extra in (("correct", ["method=gyro"]), ("calibrate", [])):
        out = tmp_path / f"out_{command}"
        args = [f"input={root}", f"out_dir={out}", *extra,
                f"hydra.run.dir={tmp_path / ('hydra_' + command)}"]  # fmt: skip
        code = run_app(command, args, monkeypatch)
        captured = capsys.readouterr()
        lines = [line for line in (captured.out + captured.err).splitlines() if line.strip()]
        assert code == USER_ERROR_EXIT and len(lines) == 1, (command, lines[:5])
        assert lines[0].startswith("error:") and re.search(pattern, lines[0]), lines[0]
        assert not out.exists()


BAD_DESCRIPTIONS = {
    "unknown_key": ({"colour": "yes"}, r"recording\.yaml: unknown key\(s\) \['colour'\]"),
    "no_frames_folder": (
        {"frames": "pictures/frame-{n}.png"},
        r"recording\.yaml: frames: folder .*pictures not found",
    ),
    "unit": (
        {
            "gyro": {
                "file": "gyro.csv",
                "columns": [0, 1, 2],
                "time_column": 3,
                "unit": "rpm",
                "time_unit": "s",
                "skip_rows": 1,
            }
        },
        r"recording\.yaml: gyro\.unit: unit 'rpm' is not one of \['rad/s'",
    ),
    "time_unit": (
        {"frame_times": {"file": "times.txt", "unit": "min"}},
        r"recording\.yaml: frame_times\.unit: unit 'min' is not one of",
    ),
}


@pytest.mark.parametrize("case", [*BAD_DESCRIPTIONS, "short_times", "gyro_text"])
def test_bad_description_files(sims, tmp_path, monkeypatch, capsys, case):
    changes, pattern = BAD_DESCRIPTIONS.get(case, ({}, ""))
    root = _described(sims["euroc"], tmp_path / "phone", **changes)
    if case == "short_times":
        lines = (root / "times.txt").read_text().splitlines()
        (root / "times.txt").write_text("\n".join(lines[:-1]) + "\n")
        pattern = r"times\.txt: 3 rows, fewer than frame 4 needs"
    elif case == "gyro_text":
        lines = (root / "gyro.csv").read_text().splitlines()
        lines[5] = "a,b,c," + lines[5].split(",")[-1]
        (root / "gyro.csv").write_text("\n".join(lines) + "\n")
        pattern = r"gyro\.csv:6: column 0 \(gyro\) is not a number: 'a'"
    _expect_refused(tmp_path, monkeypatch, capsys, root, pattern)


# ------------------------------------------------------------------------ bad inputs elsewhere
def test_camchain_block_must_match_the_topic(sims, tmp_path, monkeypatch, capsys):
    seq = tmp_path / "bag"
    shutil.copytree(sims["mcap"], seq)
    chain = seq / "camchain-imucam.yaml"
    doc = yaml.safe_load(chain.read_text())
    doc["cam0"]["rostopic"] = "/cam9/image_raw"
    chain.write_text(yaml.safe_dump(doc))
    _expect_refused(
        tmp_path,
        monkeypatch,
        capsys,
        seq,
        r"camchain-imucam\.yaml: no block with rostopic /cam0/image_raw \(blocks: "
        r"cam0: /cam9/image_raw\); give image_topic=",
    )


def test_imu_orientation_must_be_three_axis_letters(sims, tmp_path, monkeypatch, capsys):
    out = tmp_path / "out"
    seq = sims["gcsv"]
    code = run_app(
        "correct",
        [
            f"input={seq / 'seq1.mp4'}",
            f"lens={seq / 'lens.json'}",
            "imu_orientation=XYW",
            f"out_dir={out}",
            f"hydra.run.dir={tmp_path / 'hydra'}",
        ],
        monkeypatch,
    )
    err = [line for line in capsys.readouterr().err.splitlines() if line.startswith("error:")]
    assert code == USER_ERROR_EXIT and len(err) == 1
    assert "imu_orientation='XYW': give three letters" in err[0] and not out.exists()


def test_euroc_header_units_are_honoured(sims, tmp_path):
    seq = tmp_path / "euroc"
    shutil.copytree(sims["euroc"], seq)
    imu = seq / "mav0" / "imu0" / "data.csv"
    ref = open_recording(seq).imu
    lines = imu.read_text().splitlines()
    rows = [line.split(",") for line in lines[1:]]
    deg = [",".join([r[0], *(repr(math.degrees(float(x))) for x in r[1:4]), *r[4:]]) for r in rows]
    head = "#timestamp [ns],w_x [deg s^-1],w_y [deg s^-1],w_z [deg s^-1],a_x [m s^-2],a_y,a_z"
    imu.write_text("\n".join([head, *deg]) + "\n")
    np.testing.assert_allclose(open_recording(seq).imu.gyro, ref.gyro, rtol=1e-12, atol=1e-15)
    imu.write_text("\n".join([head.replace("deg s^-1", "rev/min"), *deg]) + "\n")
    with pytest.raises(RecordingError, match=r"data\.csv:1 \(header\): unit 'rev/min' is not one"):
        open_recording(seq)
    imu.write_text("\n".join([head.replace("[ns]", "[us]"), *deg]) + "\n")
    with pytest.raises(RecordingError, match=r"data\.csv:1: timestamp unit \[us\]"):
        open_recording(seq)


def _gcsv_with(sims, tmp_path: Path, edit) -> tuple[Path, Path]:
    seq = tmp_path / "gcsv"
    shutil.copytree(sims["gcsv"], seq)
    log = seq / "seq1.gcsv"
    log.write_text(edit(log.read_text()))
    return seq / "seq1.mp4", seq / "lens.json"


def test_gcsv_messages_name_the_real_cause(sims, tmp_path):
    video, lens = _gcsv_with(sims, tmp_path / "a", lambda s: s.replace("tscale,0.000000001\n", ""))
    with pytest.raises(
        RecordingError,
        match=r"seq1\.gcsv: the header needs a line tscale,"
        r"<seconds per time unit.*no such line",
    ):
        open_recording(video, lens=lens)
    video, lens = _gcsv_with(sims, tmp_path / "b", lambda s: "garbage\n" + s.split("\n", 1)[1])
    with pytest.raises(
        RecordingError,
        match=r"seq1\.gcsv: not a Gyroflow \.gcsv log: line 1 "
        r"is 'garbage'",
    ):
        open_recording(video, lens=lens)


def test_truncated_moov_first_video_says_it_is_cut_short(sims, tmp_path):
    import av

    fast = tmp_path / "fast.mp4"
    with (
        av.open(str(sims["gcsv"] / "seq1.mp4")) as src,
        av.open(str(fast), "w", options={"movflags": "faststart"}) as dst,
    ):
        stream = dst.add_stream_from_template(src.streams.video[0])
        for packet in src.demux(src.streams.video[0]):
            if packet.dts is not None:
                packet.stream = stream
                dst.mux(packet)
    data = fast.read_bytes()
    assert data[36:40] == b"moov"  # ftyp (32 bytes), then the index
    cut = tmp_path / "cut.mp4"
    cut.write_bytes(data[: len(data) * 2 // 3])
    with pytest.raises(
        RecordingError,
        match=r"cut\.mp4: the file is cut short: its 'mdat' box "
        r"at byte \d+ declares \d+ bytes",
    ):
        open_recording(cut, lens=sims["gcsv"] / "lens.json")


def test_mcap_folder_without_its_data_file(sims, tmp_path):
    seq = tmp_path / "mcap"
    shutil.copytree(sims["mcap"], seq)
    (bag,) = [p for p in seq.iterdir() if p.is_dir() and (p / "metadata.yaml").is_file()]
    for f in bag.glob("*.mcap"):
        f.unlink()
    with pytest.raises(
        RecordingError,
        match=r"a ROS 2 bag folder \(mcap storage\) whose "
        r"metadata\.yaml lists \[.*\.mcap'\]; missing",
    ):
        open_recording(seq)


# ------------------------------------------------------------------------------- round trips
# every layout the simulator writes (the description file: test_the_apply_command_carries_an_
# estimated_rotation); 2-13 s each on 2 shared cores (measured at load 7-9), so not marked slow;
# 8 frames: the calibration's least squares and jackknife are most of the time
ROUND_TRIP = {fmt: [] for fmt in ("mcap", "euroc", "rosbag1", "rosbag2", "gcsv", "tumrs", "whu")}


@pytest.mark.parametrize("fmt", [pytest.param(f, marks=m) for f, m in ROUND_TRIP.items()])
def test_calibrate_camchain_reads_back_in_both_commands(tmp_path, fmt):
    """src.calibrate's camchain names its block and rostopic as Kalibr does, and src.correct and
    src.calibrate read it back with calib=<it> (their own opening of the recording)."""
    seq = record_dataset(tmp_path / "sim", seqs=(1,), frames=8, seed=4, preset="rotation",
                         raw_resolution=(320, 256), fmt=fmt, progress=False, readout_s=0.02,
                         imu={"time_offset_s": 0.004})[0]  # fmt: skip
    lens = [f"lens={seq / 'lens.json'}"] if fmt == "gcsv" else []
    out = tmp_path / "cal"
    cfg = _cfg("calibrate", tmp_path, [f"input={seq}", f"out_dir={out}", "progress=false", *lens])
    res = calibrate(cfg)
    chain = yaml.safe_load((out / "camchain-imucam.yaml").read_text())
    assert list(chain) == ["cam0"] and chain["cam0"]["rostopic"] == "/cam0/image_raw"
    for command in ("correct", "calibrate"):
        c = _cfg(command, tmp_path, [f"input={seq}", f"calib={out / 'camchain-imucam.yaml'}"])
        rec = open_input(c)
        assert rec.camera.timeshift_cam_imu_s == pytest.approx(res["timeshift_cam_imu_s"])
        assert rec.camera.row_delay_s == pytest.approx(res["row_delay_s"])
        rec.close()
    if fmt == "gcsv":  # the lens profile it was calibrated with may stay on the command line
        c = _cfg("correct", tmp_path, [f"input={seq}", f"calib={out / 'camchain-imucam.yaml'}",
                                       *lens])  # fmt: skip
        assert open_input(c).camera.row_delay_s == pytest.approx(res["row_delay_s"])
        doc = json.loads((seq / "lens.json").read_text())
        doc["fisheye_params"]["camera_matrix"][0][0] *= 1.01
        (tmp_path / "other.json").write_text(json.dumps(doc))
        c = _cfg("correct", tmp_path, [f"input={seq}", f"calib={out / 'camchain-imucam.yaml'}",
                                       f"lens={tmp_path / 'other.json'}"])  # fmt: skip
        with pytest.raises(RecordingError, match=r"other\.json describe different lenses"):
            open_input(c)


def test_image_topic_picks_the_camchain_block_of_its_topic(tmp_path):
    """A two-camera bag: each image_topic= gets the block whose rostopic is that topic (not
    cam0 by default); a camchain without the topic is refused."""
    from tests.test_correct_bags import _bag

    stamps = [10**9 + k * 50_000_000 for k in range(3)]
    imu = [10**9 + k * 5_000_000 for k in range(40)]
    folder = tmp_path / "rig"
    folder.mkdir()
    bag = _bag(folder / "two.bag", "rosbag1", {"/a/image": stamps, "/b/image": stamps}, imu)
    block = (
        "  camera_model: pinhole\n  intrinsics: [{f}, {f}, 5, 4]\n  distortion_model: none\n"
        "  distortion_coeffs: []\n  resolution: [10, 8]\n"
        "  T_cam_imu: [[1,0,0,0],[0,1,0,0],[0,0,1,0],[0,0,0,1]]\n  line_delay: 0.0001\n"
        "  rostopic: {topic}\n"
    )
    chain = folder / "camchain-imucam.yaml"
    chain.write_text("cam0:\n" + block.format(f=10, topic="/a/image") + "cam1:\n"
                     + block.format(f=20, topic="/b/image"))  # fmt: skip
    for topic, f in (("/a/image", 10), ("/b/image", 20)):
        rec = open_recording(bag, image_topic=topic)
        assert rec.camera.intrinsics[0] == f and rec.info["calibration"].startswith(
            f"cam{f // 10 - 1} of"
        )
        rec.close()
    chain.write_text("cam0:\n" + block.format(f=10, topic="/a/image"))
    with pytest.raises(RecordingError, match=r"camchain-imucam\.yaml: no block with rostopic "
                                             r"/b/image \(blocks: cam0: /a/image\)"):  # fmt: skip
        open_recording(bag, image_topic="/b/image")


def test_T_cam_imu_estimate_and_the_apply_command_giving_the_rotation_back(tmp_path):
    """``T_cam_imu=estimate`` drops the stated rotation as a description file's ``estimate``
    does; the apply command of a calibration that estimated it states it as a 3 x 3
    ``T_cam_imu=`` that src.correct's command line reads back."""
    from types import SimpleNamespace

    from src.calibration.outputs import override_args

    rec = open_recording(PHONE, T_cam_imu="estimate", require_row_delay=False)
    assert rec.camera.T_cam_imu is None and "T_cam_imu" in rec.estimate
    assert rec.info["T_cam_imu"] == "T_cam_imu=estimate override"
    R = np.array([[0.0, -1.0, 0.0], [-1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    cal = SimpleNamespace(timeshift_cam_imu_s=-0.0027, row_delay_s=5.3e-5, rotation_estimated=True,
                          readout_direction="top_to_bottom", R_cam_imu=R)  # fmt: skip
    args = override_args(cal)
    assert args[-1] == "T_cam_imu=[[0,-1,0],[-1,0,0],[0,0,-1]]"
    cfg = compose_config("correct", [f"input={PHONE}", f"out_dir={tmp_path / 'o'}", *args])
    back = open_input(cfg, require_row_delay=True)
    np.testing.assert_array_equal(back.camera.T_cam_imu[:3, :3], R)
    assert back.camera.timeshift_cam_imu_s == -0.0027
