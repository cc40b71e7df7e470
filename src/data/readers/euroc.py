"""Reader of an EuRoC / ASL sequence (``<seq>/mav0/cam0/data.csv``, ``mav0/imu0/data.csv``) with
a Kalibr camchain: ``src.data.euroc.reader``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from src.data.readers import Reader


@dataclass(frozen=True)
class EurocOptions:
    """``calib``: the camchain (default the one ``*camchain*.yaml`` beside ``mav0``); ``camera``:
    the ``mav0/<camera>`` folder and the camchain block of the same name."""

    calib: str | None = None
    camera: str = "cam0"


def detect(path: Path, options: EurocOptions) -> Path | None:
    return path if (path / "mav0").is_dir() or path.name == "mav0" else None


def open_euroc(path: Path, options: EurocOptions):
    from src.data.euroc.reader import read_euroc_recording

    return read_euroc_recording(path, calib=options.calib, camera=options.camera)


READER = Reader("euroc", EurocOptions, "mav0/ (EuRoC / ASL)", detect, open_euroc)
