"""Reader of a TUM-RS ``dso/`` export (``dataset-seqN/dso/camchain.yaml``, ``dso/cam1/images``,
``dso/imu.txt``): ``src.data.tumrs.recording``."""

from __future__ import annotations

from pathlib import Path

from src.data.readers import Reader
from src.data.readers.options import NoOptions


def detect(path: Path, options: NoOptions) -> Path | None:
    if (path / "dso" / "camchain.yaml").is_file() or (
        path.name == "dso" and (path / "camchain.yaml").is_file()
    ):
        return path
    return None


def open_tumrs(path: Path, options: NoOptions):
    from src.data.tumrs.recording import read_tumrs_recording

    return read_tumrs_recording(path)


READER = Reader("tumrs", NoOptions, "dso/camchain.yaml (a TUM-RS dso export)", detect, open_tumrs)
