"""WHU-style writer/reader: layout from conf/data/whu.yaml, exact round trip, custom layouts."""

from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np
import pytest
import yaml

from src.data.whu import WhuFormatError, WhuLayout, find_sequences, load_layout, read_sequence
from src.formats.whu import default_layout_path
from src.sim import SimTruth, record_dataset
from src.sim.config import SimConfig
from src.sim.record import plan_sequence

SETTINGS = dict(seqs=[2], frames=3, seed=4, raw_resolution=[160, 128], progress=False)

CUSTOM = dict(
    seq_dir="sequence_{n}",
    rs_images="cam_rs",
    gs_images="cam_gs",
    image_name="frame_{stamp}.png",
    frames_file="times.csv",
    frames_columns=["t", "_"],
    imu_file="imu0.csv",
    imu_columns=["t", "ax", "ay", "az", "_", "wx", "wy", "wz"],
    gt_file="gt.csv",
    gt_columns=["t", "qw", "qx", "qy", "qz", "tx", "ty", "tz"],
    calib_file="camera.yaml",
    calib_keys=dict(row_delay="line_delay_us"),
    delimiter=",",
    time_unit="ns",
    gyro_unit="deg/s",
    acc_unit="g",
    row_delay_unit="us",
    gs_instant="mid_row",
)


@pytest.fixture(scope="module")
def whu_default(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("whu") / "raw"
    return record_dataset(out, fmt="whu", **SETTINGS)[0]


def test_conf_layout_block_is_the_writers_layout():
    doc = yaml.safe_load(default_layout_path().read_text())
    assert WhuLayout.from_mapping(doc["layout"]) == WhuLayout()
    assert load_layout() == WhuLayout()


def test_default_layout_round_trip_is_exact(whu_default: Path):
    seq = read_sequence(whu_default)
    cfg = SimConfig.from_mapping({**SETTINGS, "out_dir": str(whu_default.parent), "format": "whu"})
    plan = plan_sequence(cfg, 2, WhuLayout())
    assert whu_default.name == "seq02"
    assert find_sequences(whu_default.parent) == {2: whu_default}
    np.testing.assert_array_equal(seq.frame_ns, plan.truth.frame_ns)
    np.testing.assert_array_equal(seq.gs_ns, plan.truth.frame_ns)
    np.testing.assert_array_equal(seq.imu_ns, plan.imu.ns)
    np.testing.assert_array_equal(seq.gyro, plan.imu.gyro)
    np.testing.assert_array_equal(seq.acc, plan.imu.acc)
    np.testing.assert_array_equal(seq.gt_ns, plan.mocap.ns)
    np.testing.assert_array_equal(seq.gt_t, plan.mocap.t)
    np.testing.assert_array_equal(seq.gt_q_wxyz, plan.mocap.q_wxyz)
    cam = plan.truth.rig.cam1
    np.testing.assert_array_equal(seq.camera.intrinsics, cam.intrinsics)
    np.testing.assert_array_equal(seq.camera.distortion, cam.distortion)
    np.testing.assert_array_equal(seq.camera.T_cam_imu, cam.T_cam_imu)
    assert seq.camera.resolution == (160, 128)
    assert seq.row_delay_s == plan.truth.row_delay_s
    assert [p.parent for p in seq.rs_images] == [whu_default / "rs/images"] * 3
    assert [p.name for p in seq.rs_images] == [p.name for p in seq.gs_images]
    assert (whu_default / "sim/scene.json").is_file()


def test_gs_images_are_cam1_global_shutter_at_the_frame_time(whu_default: Path):
    import cv2
    import torch

    from src.sim.renderer import Renderer
    from src.sim.textures import texture_bank

    seq, truth = read_sequence(whu_default), SimTruth.load(whu_default)
    T = torch.from_numpy(truth.T_world_cam("cam1", seq.frame_ns[1:2]))[0]
    rend = Renderer(truth.scene, texture_bank(), truth.rig.cam1)
    gs = rend.render(T[:3, :3], T[:3, 3])
    np.testing.assert_array_equal(cv2.imread(str(seq.gs_images[1]), 0), gs)
    rs = cv2.imread(str(seq.rs_images[1]), 0)
    assert not np.array_equal(rs, gs)


def test_custom_layout_round_trip(tmp_path: Path):
    layout = WhuLayout.from_mapping(CUSTOM)
    root = record_dataset(tmp_path / "raw", fmt="whu", layout=layout, **SETTINGS)[0]
    assert root.name == "sequence_2"
    lines = (root / "imu0.csv").read_text().splitlines()
    assert lines[0].startswith("#") and lines[1].count(",") == 7
    # an ignored column may hold anything (e.g. a file name)
    times = root / "times.csv"
    rows = times.read_text().splitlines()
    times.write_text("\n".join([rows[0]] + [r.replace(",0", ",img.png") for r in rows[1:]]) + "\n")
    yaml_path = tmp_path / "whu.yaml"
    yaml_path.write_text(yaml.safe_dump({"layout": CUSTOM}))
    seq = read_sequence(root, yaml_path)
    cfg = SimConfig.from_mapping({**SETTINGS, "out_dir": str(tmp_path / "raw"), "format": "whu"})
    plan = plan_sequence(cfg, 2, layout)
    np.testing.assert_array_equal(seq.frame_ns, plan.truth.frame_ns)
    np.testing.assert_allclose(seq.gyro, plan.imu.gyro, rtol=1e-14)  # via deg/s
    np.testing.assert_allclose(seq.acc, plan.imu.acc, rtol=1e-14)  # via g
    np.testing.assert_array_equal(seq.gt_q_wxyz, plan.mocap.q_wxyz)
    np.testing.assert_array_equal(seq.gt_t, plan.mocap.t)
    np.testing.assert_allclose(seq.row_delay_s, plan.truth.row_delay_s, rtol=1e-14)
    mid = round(plan.truth.row_delay_s * 127 / 2 * 1e9)
    np.testing.assert_array_equal(seq.gs_ns, plan.truth.frame_ns + mid)
    assert seq.rs_images[0].name == f"frame_{plan.truth.frame_ns[0]}.png"


def test_images_that_differ_are_listed(whu_default: Path, tmp_path: Path):
    root = tmp_path / "seq02"
    shutil.copytree(whu_default, root)
    sorted((root / "gs/images").iterdir())[0].unlink()
    with pytest.raises(WhuFormatError, match=r"names differ: only RS: \[\d+\.\d{9}\.png\]"):
        read_sequence(root)


def test_bad_input(whu_default: Path, tmp_path: Path):
    root = tmp_path / "seq02"
    shutil.copytree(whu_default, root)
    lines = (root / "imu.txt").read_text().splitlines()
    lines[3] = " ".join(lines[3].split()[:-1])
    (root / "imu.txt").write_text("\n".join(lines) + "\n")
    with pytest.raises(WhuFormatError, match=r"imu\.txt:4: expected 7 columns, got 6"):
        read_sequence(root)
    (root / "calib.yaml").unlink()
    with pytest.raises(FileNotFoundError, match=r"calib\.yaml: file not found"):
        read_sequence(root)


@pytest.mark.parametrize(
    ("block", "match"),
    [
        (dict(time_unit="minutes"), r"time_unit must be one of"),
        (dict(imu_columns=["t", "wx", "wy", "wz", "ax", "ay"]), r"imu_columns must start"),
        (dict(gt_columns=["tx", "t", "ty", "tz", "qw", "qx", "qy", "qz"]), r"gt_columns must"),
        (dict(image_name="img.png"), r"image_name must contain \{stamp\}"),
        (dict(calib_keys=dict(focal="f")), r"unknown calib_keys \['focal'\]"),
        (dict(folder="x"), r"unknown key\(s\) \['folder'\]"),
    ],
)
def test_bad_layouts(block, match):
    with pytest.raises(ValueError, match=match):
        WhuLayout.from_mapping(block)


def test_recording_reader_reads_the_processing_readers_parts(whu_default: Path, tmp_path: Path):
    """src.correct's WHU recording and the processing's reader read one sequence alike, and
    refuse the same bad calibration (a T_cam_imu that is not rigid)."""
    from src.data.recording import open_recording
    from src.formats.recording import RecordingError

    seq, rec = read_sequence(whu_default), open_recording(whu_default, format="whu")
    np.testing.assert_array_equal(rec.frame_ns, seq.frame_ns)
    assert rec.images == seq.rs_images
    np.testing.assert_array_equal(rec.imu.ns, seq.imu_ns)
    np.testing.assert_array_equal(rec.imu.gyro, seq.gyro)
    np.testing.assert_array_equal(rec.imu.acc, seq.acc)
    assert rec.camera.row_delay_s == seq.row_delay_s
    np.testing.assert_array_equal(rec.camera.intrinsics, seq.camera.intrinsics)
    np.testing.assert_array_equal(rec.camera.T_cam_imu, seq.camera.T_cam_imu)
    root = tmp_path / "seq02"
    shutil.copytree(whu_default, root)
    calib = yaml.safe_load((root / "calib.yaml").read_text())
    calib["T_cam_imu"][0][0] = 2.0
    (root / "calib.yaml").write_text(yaml.safe_dump(calib))
    with pytest.raises(WhuFormatError, match=r"T_cam_imu must be a rigid transform"):
        read_sequence(root)
    with pytest.raises(RecordingError, match=r"T_cam_imu must be a rigid transform"):
        open_recording(root, format="whu")


def test_conversion_drops_a_frame_whose_readout_overlaps_an_imu_gap(tmp_path: Path):
    """The WHU conversion's coverage is gap-aware, as src.prepare's: IMU samples removed around
    frame 3's readout (a 60 ms gap, longer than max_imu_gap_s = 50 ms) drop frame 3 only."""
    import json

    from src.data.whu.convert import convert_whu_sequence
    from src.data.whu.reader import read_layout_table

    root = record_dataset(
        tmp_path / "raw", fmt="whu", seqs=[1], frames=6, seed=5, raw_resolution=[160, 128],
        progress=False,
    )[0]  # fmt: skip
    frames = read_sequence(root).frame_ns
    imu_path = root / "imu.txt"
    table = read_layout_table(root, WhuLayout(), "imu")
    t3 = int(frames[3])
    gone = set(table.lines[(table.ns > t3 - 15_000_000) & (table.ns < t3 + 45_000_000)].tolist())
    lines = imu_path.read_text().splitlines()
    imu_path.write_text("\n".join(x for i, x in enumerate(lines, 1) if i not in gone) + "\n")
    out = convert_whu_sequence(root, tmp_path / "p", 1, (64, 64))
    kept = np.loadtxt(out.cam_dir / "pose_w_cam1.txt", delimiter=",", ndmin=2)[:, 0]
    np.testing.assert_array_equal(kept, [0, 1, 2, 4, 5])
    meta = json.loads((out.cam_dir / "prepare_meta.json").read_text())
    assert meta["max_imu_gap_s"] == 0.05
    # a longer tolerated gap keeps it (into another folder: the settings differ)
    out = convert_whu_sequence(root, tmp_path / "q", 1, (64, 64), max_imu_gap_s=0.1)
    assert out.n_frames == 6
