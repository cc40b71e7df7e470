"""The one atomic writer (src.utils.io) and its stray-temp cleanup."""

from __future__ import annotations

import os
import re
from pathlib import Path

import cv2
import numpy as np
import pytest

from src.utils.io import (
    atomic_path,
    atomic_write,
    remove_stray_temps,
    save_json_atomic,
    save_png_atomic,
    temp_path,
)

SRC = Path(__file__).resolve().parents[1] / "src"


def test_temp_name_keeps_the_suffix_and_is_cleaned(tmp_path):
    target = tmp_path / "sub" / "chart.png"
    target.parent.mkdir()
    tmp = temp_path(target)
    # hidden and without the suffix: no reader listing *.png picks a half-written file up
    assert tmp.parent == target.parent and tmp.name == f".chart.png.tmp-{os.getpid()}"
    with atomic_path(target) as t:
        t.write_bytes(cv2.imencode(".png", np.full((4, 6), 7, np.uint8))[1].tobytes())
        assert not list(target.parent.glob("*.png"))
    assert cv2.imread(str(target), cv2.IMREAD_GRAYSCALE).shape == (4, 6)
    # what an interrupted writer leaves is found (recursively) and only that
    tmp.write_bytes(b"half")
    (tmp_path / ".keep.txt").write_text("not a temp")
    assert remove_stray_temps(tmp_path) == 1
    assert sorted(p.name for p in tmp_path.rglob("*")) == [".keep.txt", "chart.png", "sub"]
    assert remove_stray_temps(tmp_path / "missing") == 0
    # a writer that needs the suffix (OpenCV's VideoWriter) gets a name the cleanup finds too
    video = temp_path(tmp_path / "video.mp4", keep_suffix=True)
    assert video.name == f".video.tmp-{os.getpid()}.mp4"
    video.write_bytes(b"half")
    assert remove_stray_temps(tmp_path) == 1 and not video.exists()


def test_failure_keeps_the_old_file_and_leaves_no_temp(tmp_path):
    path = tmp_path / "a.json"
    save_json_atomic(path, {"x": 1})

    def broken(f):
        f.write(b"{half")
        raise RuntimeError("disk full")

    with pytest.raises(RuntimeError, match="disk full"):
        atomic_write(path, broken)
    assert path.read_text() == '{\n  "x": 1\n}\n'
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]
    with pytest.raises(ValueError, match="could not encode"):
        save_png_atomic(tmp_path / "b.png", np.zeros((0, 3), np.uint8))
    assert [p.name for p in tmp_path.iterdir()] == ["a.json"]


def test_no_writer_makes_its_own_temporary_names():
    """Every writer goes through src.utils.io, so the cleanup knows every temporary name."""
    pattern = re.compile(r"\.tmp\{|\.tmp-|\.tmp\"|os\.getpid\(\)")
    offenders = [
        f"{p.relative_to(SRC.parent)}:{i}"
        for p in sorted(SRC.rglob("*.py"))
        if p.name != "io.py"
        for i, line in enumerate(p.read_text().splitlines(), start=1)
        if pattern.search(line)
    ]
    assert offenders == []
