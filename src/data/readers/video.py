"""Reader of a video with its gyroscope in the file's metadata (an MP4 / MOV with GoPro GPMF,
read by telemetry-parser): ``src.data.video.recording``."""

from __future__ import annotations

import logging
from dataclasses import dataclass
from pathlib import Path

from src.data.readers import Reader
from src.formats.imu_orientation import orientation_matrix
from src.formats.video import VIDEO_SUFFIXES, find_gyro_log, is_video

__all__ = ["VideoOptions", "open_video"]


@dataclass(frozen=True)
class VideoOptions:
    """``lens``: a Gyroflow lens profile JSON, or ``calib`` a Kalibr camchain (block
    ``camera``); ``imu_orientation``: the IMU axes -> camera axes (3 letters, e.g. ``YxZ``; null:
    the camera model's); ``allow_stabilized``: correct a video the camera stabilised."""

    lens: str | None = None
    calib: str | None = None
    camera: str = "cam0"
    imu_orientation: str | None = None
    allow_stabilized: bool = False


def open_video(path: Path, options, gyro_log: str | None = None):
    """The recording (``gyro_log``: the ``.gcsv`` reader's log); checks ``imu_orientation``
    before any file is read."""
    if options.imu_orientation is not None:
        orientation_matrix(options.imu_orientation)
    if gyro_log is None and (log := find_gyro_log(path)) is not None:
        logging.getLogger(__name__).info(
            f"{path}: the .gcsv log beside the video gives the gyro ({log})"
        )
    from src.data.video.recording import read_video_recording

    return read_video_recording(
        path,
        lens=options.lens,
        calib=options.calib,
        camera=options.camera,
        gyro_log=gyro_log,
        imu_orientation=options.imu_orientation,
        allow_stabilized=options.allow_stabilized,
    )


READER = Reader(
    "video",
    VideoOptions,
    f"a video (an MP4 / MOV 'ftyp' box or a suffix {'/'.join(VIDEO_SUFFIXES)}) with embedded "
    "telemetry",
    lambda path, options: path if is_video(path) else None,
    open_video,
)
