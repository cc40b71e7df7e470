"""Open a user's rolling-shutter recording of any supported layout: :func:`open_recording` detects
the layout (:func:`detect_format`, by content and suffix) and calls its reader; the types and
conventions are :mod:`src.formats.recording`.

- folders: TUM-RS ``dso/`` (``src.data.tumrs.recording``), EuRoC / ASL + Kalibr
  (``src.data.euroc.reader``), WHU-style (``src.data.whu.recording``);
- files: a video with embedded telemetry or with a ``.gcsv`` log (``src.data.video.recording``),
  a ROS 1 / ROS 2 / MCAP bag (``src.data.rosbag.reader``); a folder holding exactly one bag (as
  ``python -m src.simulate format=rosbag1|rosbag2|mcap`` writes it) opens that bag.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from src.data.frames import ImageFiles
from src.formats.recording import BAG_FORMATS, FORMATS, Recording, RecordingError
from src.formats.rosbag import bag_kind
from src.formats.sensor import readout_time_s

log = logging.getLogger(__name__)

__all__ = ["detect_format", "find_input", "open_recording", "parse_T_cam_imu"]

_VIDEO_SUFFIXES = (".mp4", ".mov", ".m4v", ".mkv", ".avi", ".360", ".insv", ".lrv")
_LOOKED_FOR = (
    "dso/camchain.yaml (TUM-RS dso export), mav0/ (EuRoC / ASL), {calib} + {frames} (WHU-style, "
    "the layout of conf/data/whu.yaml), a ROS bag (a file starting #ROSBAG V2.0, a folder with "
    "metadata.yaml and a .db3 / .mcap, a .db3 or .mcap file, or a folder holding one of them), a "
    "video (an MP4 / MOV 'ftyp' box or a suffix {videos}, with embedded telemetry or a .gcsv log "
    "beside it)"
)


def _is_video(path: Path) -> bool:
    if path.suffix.lower() in _VIDEO_SUFFIXES:
        return True
    try:
        with path.open("rb") as f:
            return f.read(12)[4:8] == b"ftyp"
    except OSError:
        return False


def _bags_in(folder: Path) -> list[Path]:
    out = []
    for p in sorted(folder.iterdir()):
        if p.name.startswith(".") or p.name == "sim":
            continue
        if bag_kind(p) is not None:
            out.append(p)
    return out


def _looked_for(whu_layout) -> str:
    from src.formats.whu import load_layout

    lay = load_layout(whu_layout)
    return _LOOKED_FOR.format(calib=lay.calib_file, frames=lay.frames_file,
                              videos="/".join(_VIDEO_SUFFIXES))  # fmt: skip


def find_input(path: Path, whu_layout=None) -> tuple[Path, str]:
    """``(the path to read, its layout)`` of ``path`` (a folder holding one bag gives the bag).

    Raises:
        RecordingError: nothing at ``path``, or no layout matches (naming what was looked for).
    """
    path = Path(path)
    if not path.exists():
        raise RecordingError(f"input={path}: not found")
    if path.is_file():
        if (kind := bag_kind(path)) is not None:
            return path, kind
        if path.suffix.lower() == ".gcsv":
            videos = [p for p in sorted(path.parent.glob(f"{path.stem}.*"))
                      if p != path and _is_video(p)]  # fmt: skip
            if len(videos) != 1:
                raise RecordingError(
                    f"input={path}: a .gcsv is a gyro log; give its video as input= (found "
                    f"{len(videos)} videos named {path.stem}.* beside it)"
                )
            return videos[0], "gcsv"
        if _is_video(path):
            from src.data.video.recording import find_gyro_log

            return path, "gcsv" if find_gyro_log(path) is not None else "video"
        raise RecordingError(
            f"input={path}: unknown recording file; looked for {_looked_for(whu_layout)}; give "
            f"format=<one of {list(FORMATS)}> to get that reader's message"
        )
    if (path / "dso" / "camchain.yaml").is_file() or (
        path.name == "dso" and (path / "camchain.yaml").is_file()
    ):
        return path, "tumrs"
    if (path / "mav0").is_dir() or path.name == "mav0":
        return path, "euroc"
    if (kind := bag_kind(path)) is not None:
        return path, kind
    from src.formats.whu import load_layout

    lay = load_layout(whu_layout)
    if (path / lay.calib_file).is_file() and (path / lay.frames_file).is_file():
        return path, "whu"
    bags = _bags_in(path)
    if len(bags) == 1:
        return bags[0], str(bag_kind(bags[0]))
    if len(bags) > 1:
        raise RecordingError(
            f"input={path}: {len(bags)} bags in the folder ({', '.join(b.name for b in bags)}); "
            "give one as input="
        )
    raise RecordingError(
        f"input={path}: unknown recording layout; looked for {_looked_for(whu_layout)}; give "
        f"format=<one of {list(FORMATS)}> to get that reader's message"
    )


def detect_format(path: Path, whu_layout=None) -> str:
    """The layout of ``path`` (one of :data:`FORMATS`, see :func:`find_input`).

    Raises:
        RecordingError: no layout matches, naming what was looked for.
    """
    return find_input(path, whu_layout)[1]


def parse_T_cam_imu(value: Any) -> np.ndarray:
    """``T_cam_imu=`` as a ``(4, 4)`` rigid transform (a 4 x 4 or a 3 x 3 rotation, nested
    lists), IMU points into the camera.

    Raises:
        RecordingError: not numeric, another shape, not a rotation.
    """
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise RecordingError(f"T_cam_imu={value!r}: not a 4 x 4 (or 3 x 3) matrix") from None
    if arr.shape == (3, 3):
        T = np.eye(4)
        T[:3, :3] = arr
    elif arr.shape == (4, 4):
        T = arr
    else:
        raise RecordingError(f"T_cam_imu: must be 4 x 4 or 3 x 3, got shape {arr.shape}")
    R = T[:3, :3]
    if not (np.isfinite(T).all() and np.allclose(R @ R.T, np.eye(3), atol=1e-6)
            and np.linalg.det(R) > 0 and np.allclose(T[3], [0, 0, 0, 1])):  # fmt: skip
        raise RecordingError("T_cam_imu: must be a rigid transform (a rotation, last row 0 0 0 1)")
    return T


def open_recording(
    path: str | Path,
    format: str = "auto",
    calib: str | Path | None = None,
    camera: str = "cam0",
    row_delay_s: float | None = None,
    readout_s: float | None = None,
    timeshift_cam_imu_s: float | None = None,
    whu_layout=None,
    lens: str | Path | None = None,
    gyro_log: str | Path | None = None,
    imu_orientation: str | None = None,
    allow_stabilized: bool = False,
    image_topic: str | None = None,
    imu_topic: str | None = None,
    camera_info_topic: str | None = None,
    T_cam_imu: Any = None,
    require_row_delay: bool = True,
    readout_direction: str | None = None,
) -> Recording:
    """Read a recording of any supported layout.

    Args:
        path: the recording: a folder (``dataset-seqN`` or its ``dso``; a folder holding
            ``mav0`` or ``mav0`` itself; a WHU-style sequence folder; a folder holding one bag),
            a video file, a bag file or a ROS 2 bag folder.
        format: one of :data:`FORMATS` or ``"auto"`` (:func:`detect_format`).
        calib: EuRoC, bags and videos: a Kalibr camchain YAML (EuRoC / bags default: the one
            ``*camchain*.yaml`` beside the data).
        camera: the camchain block (EuRoC: also ``mav0/<camera>``).
        row_delay_s, readout_s, timeshift_cam_imu_s, readout_direction: overrides of the
            calibration's
            (:meth:`RsCamera.with_overrides`); an override of a readout the file states is
            warned about.
        whu_layout: WHU only: a ``WhuLayout`` / mapping / YAML path (default conf/data/whu.yaml).
        lens: videos: a Gyroflow lens profile JSON.
        gyro_log: videos: a Gyroflow ``.gcsv`` (default ``<video stem>.gcsv`` beside it).
        imu_orientation: videos: the IMU axes -> camera axes string
            (``src.formats.imu_orientation``) instead of the camera model's.
        allow_stabilized: videos: correct a video stabilised in the camera.
        image_topic, imu_topic, camera_info_topic: bags: the topics (default: the only one of
            each kind).
        T_cam_imu: any layout: a 4 x 4 (or 3 x 3) camera-IMU transform replacing the
            calibration's (a bag calibrated by its CameraInfo needs it).
        require_row_delay: refuse a camera without a row delay (False: the calibration, which
            estimates it, reads such recordings; ``camera.row_delay_s`` is then None).

    Raises:
        RecordingError: an unknown layout, a missing or malformed file (named, with its line),
            an unknown readout (the message names the ways to give it).
    """
    path = Path(path).expanduser()
    if format == "auto":
        path, fmt = find_input(path, whu_layout)
    else:
        fmt = format
        if fmt in BAG_FORMATS and path.is_dir() and bag_kind(path) is None:
            bags = _bags_in(path)
            path = bags[0] if len(bags) == 1 else path
        if fmt == "gcsv" and path.suffix.lower() == ".gcsv":
            path = find_input(path, whu_layout)[0]
    if fmt == "tumrs":
        from src.data.tumrs.recording import read_tumrs_recording

        rec = read_tumrs_recording(path)
    elif fmt == "euroc":
        from src.data.euroc.reader import read_euroc_recording

        rec = read_euroc_recording(path, calib=calib, camera=camera)
    elif fmt == "whu":
        from src.data.whu.recording import read_whu_recording

        rec = read_whu_recording(path, whu_layout)
    elif fmt in ("video", "gcsv"):
        from src.data.video.recording import read_video_recording

        rec = read_video_recording(
            path, lens=lens, calib=calib, camera=camera, gyro_log=gyro_log,
            imu_orientation=imu_orientation, allow_stabilized=allow_stabilized,
        )  # fmt: skip
        if fmt == "video" and rec.format == "gcsv":
            log.info(f"{path}: a .gcsv log beside the video gives the gyro ({rec.imu.source})")
    elif fmt in BAG_FORMATS:
        from src.data.rosbag.reader import read_bag_recording

        rec = read_bag_recording(
            path, image_topic=image_topic, imu_topic=imu_topic,
            camera_info_topic=camera_info_topic, calib=calib, camera=camera,
        )  # fmt: skip
        if rec.format != fmt:
            raise RecordingError(f"input={path}: format={fmt}, but the file is a {rec.format}")
    else:
        raise RecordingError(f"format must be auto or one of {list(FORMATS)}, got {format!r}")
    stated = rec.camera.row_delay_s
    cam = rec.camera.with_overrides(row_delay_s, readout_s, timeshift_cam_imu_s, readout_direction)
    if stated is not None and cam.row_delay_s != stated and rec.camera.row_delay_source:
        log.warning(
            f"{cam.row_delay_source} replaces the readout of {rec.camera.row_delay_source} "
            f"({readout_time_s(stated, cam.resolution[1]) * 1e3:.3f} ms)"
        )
    if T_cam_imu is not None:
        cam = replace(cam, T_cam_imu=parse_T_cam_imu(T_cam_imu))
        rec.info["T_cam_imu"] = "T_cam_imu= override"
    if cam.row_delay_s is None and require_row_delay:
        rec.close()
        raise RecordingError(
            f"{cam.source}: no rolling-shutter row delay (readout) for {rec.root}: give "
            "readout_s=<s, first row to last> (or row_delay_s=<s per row>), a lens profile with a "
            "frame_readout_time (lens=<Gyroflow lens JSON>, videos), or a Kalibr camchain "
            "with line_delay (calib=<camchain-imucam.yaml>; Kalibr's rolling-shutter "
            "calibration reports it), or estimate it from the recording (timing=estimate, or "
            "python -m src.calibrate)"
        )
    if rec.frames is None:
        rec = replace(rec, frames=ImageFiles(rec.images, cam.resolution))
    return replace(rec, camera=cam)
