"""Reader of a WHU-style sequence folder described by a ``WhuLayout`` (conf/data/whu.yaml):
``src.data.whu.recording``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

from src.data.readers import Reader


@dataclass(frozen=True)
class WhuOptions:
    """``whu_layout``: a YAML file with a ``layout:`` block, or its mapping (null:
    conf/data/whu.yaml)."""

    whu_layout: Any = None


def detect(path: Path, options: WhuOptions) -> Path | None:
    from src.formats.whu import load_layout

    lay = load_layout(options.whu_layout)
    if path.is_dir() and (path / lay.calib_file).is_file() and (path / lay.frames_file).is_file():
        return path
    return None


def open_whu(path: Path, options: WhuOptions):
    from src.data.whu.recording import read_whu_recording

    return read_whu_recording(path, options.whu_layout)


READER = Reader(
    "whu", WhuOptions, "the calibration + frame list of whu_layout (WHU-style)", detect, open_whu
)
