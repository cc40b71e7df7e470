"""Reader of any video with a Gyroflow ``.gcsv`` gyro log (``<video stem>.gcsv`` beside it, or
``gyro_log=``; ``input=`` may name the log itself): ``src.data.video.recording``."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from src.data.readers import Reader
from src.data.readers.video import VideoOptions, open_video
from src.formats.recording import RecordingError
from src.formats.video import find_gyro_log, is_video


@dataclass(frozen=True)
class GcsvOptions(VideoOptions):
    """:class:`VideoOptions` and ``gyro_log``: the ``.gcsv`` (default ``<video stem>.gcsv``)."""

    gyro_log: str | None = None


def detect(path: Path, options: GcsvOptions) -> Path | None:
    if path.is_file() and path.suffix.lower() == ".gcsv":
        videos = [
            p for p in sorted(path.parent.glob(f"{path.stem}.*")) if p != path and is_video(p)
        ]
        if len(videos) != 1:
            raise RecordingError(
                f"input={path}: a .gcsv is a gyro log; give its video as input= (found "
                f"{len(videos)} videos named {path.stem}.* beside it)"
            )
        return videos[0]
    if is_video(path) and (options.gyro_log or find_gyro_log(path) is not None):
        return path
    if path.is_dir():  # a folder holding one video and its log (python -m src.simulate format=gcsv)
        found = [p for p in sorted(path.iterdir()) if is_video(p) and find_gyro_log(p)]
        return found[0] if len(found) == 1 else None
    return None


def open_gcsv(path: Path, options: GcsvOptions):
    log = options.gyro_log or find_gyro_log(path)
    if log is None:
        raise RecordingError(
            f"input={path}: no Gyroflow log {path.with_suffix('.gcsv').name} beside the video; "
            "give gyro_log=<file.gcsv>"
        )
    return open_video(path, options, gyro_log=str(log))


READER = Reader(
    "gcsv",
    GcsvOptions,
    "a video with a Gyroflow .gcsv log beside it (or gyro_log=), or a folder holding one",
    detect,
    open_gcsv,
)
