"""Bad raw input: a clear error naming the file (and line), and nothing already written damaged.
Also the dropping of frames whose readout mocap / IMU do not cover."""

from __future__ import annotations

import numpy as np
import pytest

from src.data.images import ImageReadError
from src.data.prepare import prepare_dataset
from src.data.tumrs import RawFormatError

SIZE = (320, 256)


def dso(raw):
    return raw / "dataset-seq1" / "dso"


def edit_line(path, line_no, fn):
    """Replace line ``line_no`` (1-based) of a text file by ``fn(line)``."""
    lines = path.read_text().splitlines()
    lines[line_no - 1] = fn(lines[line_no - 1])
    path.write_text("\n".join(lines) + "\n")


def run(raw, out, **kw):
    return prepare_dataset(raw, out, resolution=SIZE, progress=False, **kw)


def test_corrupt_image_names_the_file_and_keeps_earlier_frames(
    raw_copy, sim_processed, tmp_path, checksums
):
    bad = sorted((dso(raw_copy) / "cam1" / "images").iterdir())[2]
    bad.write_bytes(bad.read_bytes()[:100])  # truncated PNG
    out = tmp_path / "out"
    with pytest.raises(ImageReadError, match=rf"{bad.name}: cannot be decoded"):
        run(raw_copy, out)
    # frames 0 and 1 were finished before the error, byte-identical to the good run's
    got, ref = checksums(out), checksums(sim_processed)
    for i in (0, 1):
        for kind in ("images", "images_gs", "depth", "flows_rs2gs", "flows_rs2gs_cv"):
            ext = "png" if kind.startswith("images") else "npy"
            key = f"seq01/cam1/{kind}/{i}.{ext}"
            assert got[key] == ref[key], key
    assert not any(k.startswith("seq01/cam1/images_gs/2") for k in got)
    assert not list(out.rglob(".*tmp-*"))


def test_missing_image_names_the_frame(raw_copy, tmp_path):
    victim = sorted((dso(raw_copy) / "cam0" / "images").iterdir())[3]
    victim.unlink()
    with pytest.raises(RawFormatError, match=rf"names differ.*only in cam1: \[{victim.stem}"):
        run(raw_copy, tmp_path / "out")


def test_image_of_the_wrong_size(raw_copy, tmp_path):
    import cv2

    victim = sorted((dso(raw_copy) / "cam0" / "images").iterdir())[0]
    cv2.imwrite(str(victim), np.zeros((10, 12), np.uint8))
    with pytest.raises(ImageReadError, match=rf"{victim.name}: image is 12x10"):
        run(raw_copy, tmp_path / "out")


def test_nan_in_imu_names_file_and_line(raw_copy, tmp_path):
    path = dso(raw_copy) / "imu.txt"
    edit_line(path, 12, lambda line: " ".join([*line.split()[:3], "nan", *line.split()[4:]]))
    with pytest.raises(RawFormatError, match=r"imu\.txt:12: .*not finite"):
        run(raw_copy, tmp_path / "out")


def test_nan_in_mocap_names_file_and_line(raw_copy, tmp_path):
    path = dso(raw_copy) / "gt_imu.csv"
    edit_line(path, 7, lambda line: ",".join([*line.split(",")[:2], "nan", *line.split(",")[3:]]))
    with pytest.raises(RawFormatError, match=r"gt_imu\.csv:7: .*not finite"):
        run(raw_copy, tmp_path / "out")


def test_timestamps_out_of_order(raw_copy, tmp_path):
    path = dso(raw_copy) / "gt_imu.csv"
    lines = path.read_text().splitlines()
    lines[20], lines[21] = lines[21], lines[20]
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(RawFormatError, match=r"gt_imu\.csv:2[12]: "):
        run(raw_copy, tmp_path / "out")


def test_errors_leave_a_finished_output_untouched(raw_copy, sim_processed, tmp_path, checksums):
    """Rerunning over a finished set with broken raw data fails and changes nothing."""
    import shutil

    out = tmp_path / "out"
    shutil.copytree(sim_processed, out)
    before = checksums(out)
    edit_line(dso(raw_copy) / "imu.txt", 5, lambda line: line.replace(line.split()[2], "x"))
    with pytest.raises(RawFormatError, match=r"imu\.txt:5"):
        run(raw_copy, out)
    assert checksums(out) == before


def test_other_settings_are_refused(sim_raw, sim_processed, tmp_path, checksums):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(sim_processed, out)
    before = checksums(out)
    # the one differing setting is named with both values, and nothing else differs
    with pytest.raises(
        ValueError,
        match=r"seq01/cam1/prepare_meta\.json: this folder was prepared with other settings "
        r"\(options: \{[^}]*'consistency_px': 1\.0[^}]*\} -> "
        r"\{[^}]*'consistency_px': 0\.5[^}]*\}\); "
        r"use another out_dir",
    ):
        run(sim_raw, out, consistency_px=0.5)
    assert checksums(out) == before


def test_bad_arguments(sim_raw, tmp_path):
    with pytest.raises(ValueError, match=r"unknown option\(s\) \['bogus'\]"):
        run(sim_raw, tmp_path, bogus=1)
    with pytest.raises(ValueError, match=r"sequence\(s\) \[7\] not found"):
        run(sim_raw, tmp_path, seqs=[7])
    with pytest.raises(FileNotFoundError):
        run(tmp_path / "nope", tmp_path / "out")


def test_frames_without_mocap_or_imu_are_dropped(raw_copy, tmp_path):
    """Cut the mocap before the last frame's readout ends and open an IMU gap (> 50 ms) that
    overlaps frame 1's readout only: both frames are dropped, the others kept and numbered without
    gaps, the summary says why."""
    times = np.loadtxt(
        dso(raw_copy) / "cam0" / "times.txt", comments="#", usecols=0, dtype=np.int64
    )
    gt = dso(raw_copy) / "gt_imu.csv"
    lines = gt.read_text().splitlines()
    keep = [lines[0]] + [ln for ln in lines[1:] if int(ln.split(",")[0]) < times[-1] + 10_000_000]
    gt.write_text("\n".join(keep) + "\n")
    imu = dso(raw_copy) / "imu.txt"
    lines = imu.read_text().splitlines()
    t1 = times[1]
    keep = [
        ln for ln in lines if ln.startswith("#") or not (t1 - 12e6 < int(ln.split()[0]) < t1 + 42e6)
    ]
    imu.write_text("\n".join(keep) + "\n")
    out = tmp_path / "out"
    summary = run(raw_copy, out)[1]
    assert summary.frames_read == 5 and summary.frames_kept == 3
    assert summary.dropped == {
        "mocap does not cover the readout": 1,
        "IMU gap > 50 ms in the readout": 1,
    }
    table = np.loadtxt(out / "seq01" / "cam1" / "pose_w_cam1.txt", delimiter=",")
    np.testing.assert_array_equal(table[:, 0], [0, 2, 3])  # original frame indices
    assert sorted(p.name for p in (out / "seq01" / "cam1" / "depth").iterdir()) == [
        "0.npy",
        "1.npy",
        "2.npy",
    ]
    assert np.load(out / "seq01" / "cam1" / "pose_cam1_v1.npy").shape[0] == 3


@pytest.mark.parametrize("resolution", [(300, 256), (320, 250), (0, 256)])
def test_resolution_not_a_multiple_of_32_is_refused_before_any_work(raw_copy, tmp_path, resolution):
    from src.utils.errors import UserError

    out = tmp_path / "out"
    with pytest.raises(UserError, match=r"resolution=\[\d+, \d+\]: .* multiples of 32"):
        prepare_dataset(raw_copy, out, resolution=resolution, progress=False)
    assert not out.exists()
