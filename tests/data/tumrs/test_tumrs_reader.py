"""Raw TUM-RS reader: exact round trip with the simulator's writer, leniency, and bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from src.data.tumrs import RawFormatError, find_sequences, read_sequence
from src.formats.sensor import TUM_READOUT_S
from src.sim.config import SimConfig
from src.sim.record import plan_sequence
from src.sim.rig import scaled_rig


def test_round_trip_is_exact(recorded_seq: Path, tumrs_settings: dict):
    seq = read_sequence(recorded_seq)
    cfg = SimConfig.from_mapping({**tumrs_settings, "out_dir": str(recorded_seq.parent)})
    plan = plan_sequence(cfg, 4)
    assert seq.seq_id == 4 and seq.root == recorded_seq
    np.testing.assert_array_equal(seq.frame_ns, plan.truth.frame_ns)
    np.testing.assert_array_equal(seq.exposure_ms, np.full(3, cfg.exposure_ms))
    np.testing.assert_array_equal(seq.imu_ns, plan.imu.ns)
    np.testing.assert_array_equal(seq.gyro, plan.imu.gyro)
    np.testing.assert_array_equal(seq.acc, plan.imu.acc)
    np.testing.assert_array_equal(seq.mocap_ns, plan.mocap.ns)
    np.testing.assert_array_equal(seq.mocap_t, plan.mocap.t)
    np.testing.assert_array_equal(seq.mocap_q_wxyz, plan.mocap.q_wxyz)
    rig = scaled_rig((160, 128))
    for name in ("cam0", "cam1"):
        got, want = getattr(seq.calib, name), getattr(rig, name)
        np.testing.assert_array_equal(got.intrinsics, want.intrinsics)
        np.testing.assert_array_equal(got.distortion, want.distortion)
        np.testing.assert_array_equal(got.T_cam_imu, want.T_cam_imu)
        assert got.resolution == (160, 128)
        assert (got.camera_model, got.distortion_model) == ("pinhole", "equidistant")
    np.testing.assert_array_equal(seq.calib.T_cn_cnm1, rig.T_cn_cnm1)
    assert seq.row_delay_s == TUM_READOUT_S / 127
    assert [p.name for p in seq.cam0_images] == [f"{t}.png" for t in seq.frame_ns]
    assert [p.parent.parent.name for p in seq.cam1_images] == ["cam1"] * 3
    assert seq.gyro.dtype == np.float64 and seq.imu_ns.dtype == np.int64


def test_scaled_intrinsics_keep_pixel_centres():
    full, half = scaled_rig((1280, 1024)), scaled_rig((640, 512))
    k, k2 = full.cam1.intrinsics, half.cam1.intrinsics
    np.testing.assert_allclose(k2[:2], k[:2] / 2)
    np.testing.assert_allclose(k2[2:], (k[2:] + 0.5) / 2 - 0.5)
    # T_cam1_imu inv(T_cam0_imu) reproduces T_cn_cnm1 (spec: ~1e-10)
    rel = full.cam1.T_cam_imu @ np.linalg.inv(full.cam0.T_cam_imu)
    np.testing.assert_allclose(rel, full.T_cn_cnm1, atol=1e-9)


def test_find_sequences(recorded_seq: Path, tmp_path: Path):
    assert find_sequences(recorded_seq.parent) == {4: recorded_seq}
    with pytest.raises(FileNotFoundError, match="folder not found"):
        find_sequences(tmp_path / "nope")


def test_lenient_two_column_times_and_header_lines(seq_copy: Path):
    times = seq_copy / "dso/cam0/times.txt"
    lines = times.read_text().splitlines()
    two = ["filename timestamp"] + [" ".join(line.split()[:2]) for line in lines[1:]]
    times.write_text("\n".join(two) + "\n")
    gt = seq_copy / "dso/gt_imu.csv"
    gt_lines = gt.read_text().splitlines()
    gt.write_text("\n".join(["timestamp,tx,ty,tz,qw,qx,qy,qz", *gt_lines[1:]]) + "\n")
    imu = seq_copy / "dso/imu.txt"
    imu.write_text("# a second comment\n" + imu.read_text() + "\n\n")
    seq = read_sequence(seq_copy)
    assert seq.exposure_ms is None and len(seq.frame_ns) == 3


def _edit_line(path: Path, lineno: int, new: str) -> None:
    lines = path.read_text().splitlines()
    lines[lineno - 1] = new
    path.write_text("\n".join(lines) + "\n")


def test_missing_file(seq_copy: Path):
    (seq_copy / "dso/imu.txt").unlink()
    with pytest.raises(FileNotFoundError, match=r"imu\.txt: file not found"):
        read_sequence(seq_copy)


def test_missing_folder(tmp_path: Path):
    with pytest.raises(FileNotFoundError, match=r"dataset-seq9/dso: folder not found"):
        read_sequence(tmp_path / "dataset-seq9")


def test_unparsable_camchain(seq_copy: Path):
    (seq_copy / "dso/camchain.yaml").write_text("cam0:\n  intrinsics: [1, 2\n  bad: : :\n")
    with pytest.raises(RawFormatError, match=r"camchain\.yaml:\d+: unparsable YAML"):
        read_sequence(seq_copy)


def test_camchain_missing_key(seq_copy: Path):
    path = seq_copy / "dso/camchain.yaml"
    path.write_text(path.read_text().replace("T_cn_cnm1", "T_other"))
    with pytest.raises(RawFormatError, match=r"camchain\.yaml: cam1\.T_cn_cnm1 is missing"):
        read_sequence(seq_copy)


def test_unparsable_header(seq_copy: Path):
    _edit_line(seq_copy / "dso/gt_imu.csv", 1, "timestamp tx ty tz")
    with pytest.raises(RawFormatError, match=r"gt_imu\.csv:1: unparsable header line"):
        read_sequence(seq_copy)


def test_wrong_column_count(seq_copy: Path):
    path = seq_copy / "dso/imu.txt"
    line5 = path.read_text().splitlines()[4]
    _edit_line(path, 5, " ".join(line5.split()[:6]))
    with pytest.raises(RawFormatError, match=r"imu\.txt:5: expected 7 columns, got 6"):
        read_sequence(seq_copy)


def test_non_finite_value(seq_copy: Path):
    path = seq_copy / "dso/gt_imu.csv"
    parts = path.read_text().splitlines()[3].split(",")
    parts[2] = "nan"
    _edit_line(path, 4, ",".join(parts))
    with pytest.raises(RawFormatError, match=r"gt_imu\.csv:4: column 3 is not finite"):
        read_sequence(seq_copy)


def test_unparsable_number(seq_copy: Path):
    path = seq_copy / "dso/imu.txt"
    parts = path.read_text().splitlines()[2].split()
    parts[3] = "0.1.2"
    _edit_line(path, 3, " ".join(parts))
    with pytest.raises(RawFormatError, match=r"imu\.txt:3: unparsable number"):
        read_sequence(seq_copy)


def test_non_increasing_timestamps(seq_copy: Path):
    path = seq_copy / "dso/imu.txt"
    lines = path.read_text().splitlines()
    lines[6], lines[7] = lines[7], lines[6]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RawFormatError, match=r"imu\.txt:8: timestamp .* not after the previous"):
        read_sequence(seq_copy)


def test_non_integer_timestamp(seq_copy: Path):
    path = seq_copy / "dso/cam0/times.txt"
    parts = path.read_text().splitlines()[1].split()
    _edit_line(path, 2, " ".join(["1.5e18", *parts[1:]]))
    with pytest.raises(RawFormatError, match=r"times\.txt:2: bad timestamp"):
        read_sequence(seq_copy)


def test_cam0_cam1_names_differ(seq_copy: Path):
    imgs = sorted((seq_copy / "dso/cam1/images").iterdir())
    imgs[0].rename(imgs[0].with_name("123.png"))
    imgs[1].unlink()
    with pytest.raises(RawFormatError, match=r"names differ: only in cam0: \[\d+\.png, \d+\.png\]; "
                       r"only in cam1: \[123\.png\]"):  # fmt: skip
        read_sequence(seq_copy)


def test_listed_frame_without_images(seq_copy: Path):
    for cam in ("cam0", "cam1"):
        sorted((seq_copy / f"dso/{cam}/images").iterdir())[2].unlink()
    with pytest.raises(RawFormatError, match=r"times\.txt: frames and images differ: listed wit"):
        read_sequence(seq_copy)


def test_bad_folder_name(recorded_seq: Path, tmp_path: Path):
    with pytest.raises(ValueError, match="folder name must be dataset-seq<N>"):
        read_sequence(tmp_path)
