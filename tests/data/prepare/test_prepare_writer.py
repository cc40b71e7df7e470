"""The atomic, resumable writer."""

from __future__ import annotations

import json

import numpy as np
import pytest

from src.data.images import ImageReadError, read_gray
from src.data.prepare.writer import SequenceWriter
from src.utils.io import save_npy_atomic, save_png_atomic, temp_path


def test_atomic_write_keeps_old_file_on_failure(tmp_path):
    path = tmp_path / "a.npy"
    save_npy_atomic(path, np.arange(5))
    with pytest.raises(ValueError):
        save_npy_atomic(path, np.array([object()], dtype=object))  # np.save refuses pickles
    np.testing.assert_array_equal(np.load(path), np.arange(5))
    assert sorted(p.name for p in tmp_path.iterdir()) == ["a.npy"]


def test_frame_done_and_meta(tmp_path):
    w = SequenceWriter(tmp_path, 3)
    assert w.cam_dir == tmp_path / "seq03" / "cam1"
    w.prepare_folders()
    stale = temp_path(w.cam_dir / "depth" / "0.npy")
    stale.write_bytes(b"half")
    w.prepare_folders()
    assert not stale.exists()
    assert not w.frame_done(0)
    img = np.zeros((4, 5), np.uint8)
    w.write_frame(0, img, img, np.zeros((4, 5)), np.zeros((4, 5, 2)), np.zeros((4, 5, 2)))
    assert w.frame_done(0) and not w.frame_done(1)
    assert np.load(w.path("depth", 0)).dtype == np.float32
    meta = {"a": 1, "b": [1, 2]}
    assert w.check_meta(meta) is False
    assert w.check_meta(meta) is True
    with pytest.raises(
        ValueError, match=r"prepare_meta.json.*other settings \(b: \[1, 2\] -> \[3\]"
    ):
        w.check_meta({"a": 1, "b": [3]})
    assert json.loads((w.cam_dir / "prepare_meta.json").read_text()) == meta
    # a folder recorded before the derived row_delay_s existed is completed in place (resume)...
    assert w.check_meta({**meta, "row_delay_s": 1e-4}) is True
    assert json.loads((w.cam_dir / "prepare_meta.json").read_text())["row_delay_s"] == 1e-4
    # ... but a different derived value is a different run
    with pytest.raises(ValueError, match=r"other settings \(row_delay_s: 0.0001 -> 0.0002"):
        w.check_meta({**meta, "row_delay_s": 2e-4})


def test_rows_and_sequence_files(tmp_path):
    w = SequenceWriter(tmp_path, 1)
    w.prepare_folders()
    rows = w.open_rows("row_poses", 3, 4)
    rows[:] = np.arange(72).reshape(3, 4, 6)
    assert not (w.cam_dir / "pose_cam1_v1.npy").exists()
    w.commit_rows("row_poses", rows)
    np.testing.assert_array_equal(
        np.load(w.cam_dir / "pose_cam1_v1.npy"), np.arange(72).reshape(3, 4, 6)
    )
    w.write_sequence(np.arange(5.0), np.zeros((4, 5), int), np.array([2, 5]), np.ones((2, 7)))
    lines = (w.cam_dir / "pose_w_cam1.txt").read_text().splitlines()
    assert lines[0].split(",")[0] == "2" and len(lines[1].split(",")) == 8
    assert not list(w.cam_dir.glob(".*tmp-*"))


def test_read_gray(tmp_path):
    img = (np.arange(20 * 30) % 251).astype(np.uint8).reshape(20, 30)
    save_png_atomic(tmp_path / "a.png", img)
    np.testing.assert_array_equal(read_gray(tmp_path / "a.png", (30, 20)), img)
    import cv2

    cv2.imwrite(str(tmp_path / "b.png"), img.astype(np.uint16) * 257)
    np.testing.assert_array_equal(read_gray(tmp_path / "b.png", (30, 20)), img)
    with pytest.raises(FileNotFoundError, match=r"c\.png: image file not found"):
        read_gray(tmp_path / "c.png", (30, 20))
    (tmp_path / "d.png").write_bytes(b"\x89PNG garbage")
    with pytest.raises(ImageReadError, match=r"d\.png: cannot be decoded"):
        read_gray(tmp_path / "d.png", (30, 20))
    with pytest.raises(ImageReadError, match=r"a\.png: image is 30x20, the calibration says 40x20"):
        read_gray(tmp_path / "a.png", (40, 20))
