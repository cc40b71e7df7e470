"""A user's rolling-shutter recording, whatever its layout: frames, IMU and the RS camera (the
types; ``src.data.recording.open_recording(path, format="auto")`` reads one of the layouts below
into a :class:`Recording`). Nothing else is needed to correct it (no global-shutter images, no
motion capture, no depth):

- ``tumrs``: a TUM-RS ``dso/`` export (``dso/camchain.yaml``, ``dso/cam1/images/<ns>.png``,
  ``dso/imu.txt``; ``cam0``, ``gt_imu.csv`` may be absent), reader ``src.data.tumrs.recording``;
- ``euroc``: the EuRoC / ASL layout (``mav0/cam0/data/*.png``, ``mav0/cam0/data.csv``,
  ``mav0/imu0/data.csv``) with a Kalibr camchain YAML, reader ``src.data.euroc.reader``;
- ``whu``: a WHU-style sequence described by a ``WhuLayout`` (``conf/data/whu.yaml``), reader
  ``src.data.whu.recording``;
- ``video``: an MP4 / MOV with the gyroscope in its metadata (GoPro GPMF, read by Gyroflow's
  ``telemetry-parser``), reader ``src.data.video.recording``;
- ``gcsv``: any video with a Gyroflow ``.gcsv`` gyro log beside it, reader
  ``src.data.video.recording``;
- ``rosbag1``, ``rosbag2``, ``mcap``: a ROS 1 ``.bag``, a ROS 2 bag (sqlite3 ``.db3``) or an MCAP
  file (read with ``rosbags``), reader ``src.data.rosbag.reader``;
- ``description``: any other layout, described by a ``recording.yaml``
  (``src.formats.description``), reader ``src.data.readers.description``.

The registry of these readers is ``src.data.readers``.

Frames are read with :meth:`Recording.read_frame` (image files, video decoding or bag
messages, whatever the layout: its :class:`FrameSource`).

Conventions
- Timestamps are int64 nanoseconds of the camera's clock (images) or the IMU's clock (IMU
  samples); Kalibr's ``timeshift_cam_imu`` relates them: ``t_imu = t_cam + shift``.
- A frame's stamp is the capture time of one row, ``stamp_row``: ``first`` (the first-read row,
  row 0 of a top-to-bottom readout; TUM-RS, EuRoC/Kalibr and WHU-style recordings), ``middle``
  (row ``(H - 1) / 2``) or ``exposure_start`` (the start of the first-read row's exposure: it is
  captured half an exposure later): :func:`first_row_offset_s`. Row ``r`` of the raw image is
  captured ``r * row_delay_s`` after row 0 (``readout_direction="top_to_bottom"``, the
  default) or ``(H - 1 - r) * row_delay_s`` after row ``H - 1`` (``"bottom_to_top"``):
  ``src.formats.sensor.row_time_s``.
- ``RsCamera.T_cam_imu`` maps IMU-frame points into the camera frame; gyroscope and accelerometer
  are in the IMU frame (rad/s, m/s^2 with gravity).
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any, Protocol

import numpy as np

from src.formats.sensor import READOUT_DIRECTIONS, middle_row, row_delay_from_readout, row_time_s
from src.utils.errors import UserError

__all__ = [
    "BAG_FORMATS",
    "DISTORTION_MODELS",
    "FORMATS",
    "STAMP_ROWS",
    "FrameSource",
    "ImuSamples",
    "Recording",
    "RecordingError",
    "RsCamera",
    "camera_from_calib",
    "check_camera_model",
    "first_row_offset_s",
    "parse_T_cam_imu",
    "split_root",
    "truth_dir",
]

# the bag kinds (src.formats.rosbag tells them apart and reads them)
BAG_FORMATS = ("rosbag1", "rosbag2", "mcap")
FORMATS = ("tumrs", "euroc", "whu", "video", "gcsv", *BAG_FORMATS, "description")
STAMP_ROWS = ("first", "middle", "exposure_start")
DISTORTION_MODELS = {"radtan": (4, 5), "equidistant": (4,), "none": (0,)}


class RecordingError(UserError):
    """A recording cannot be read or used as asked; the message names the file (and line)."""


class FrameSource(Protocol):
    """Where a recording's frames come from (image files, a video, bag messages).

    ``read(i)`` returns frame ``i`` as an ``(H, W)`` uint8 grey image at the camera's resolution,
    or raises ``src.data.images.ImageReadError`` (or a subclass) naming the file and the
    frame; reading the frames in order must be cheap (each video frame is decoded once).
    """

    def read(self, i: int) -> np.ndarray: ...

    def close(self) -> None: ...


@dataclass(frozen=True)
class RsCamera:
    """The rolling-shutter camera of a recording (the Kalibr model, OpenCV conventions).

    Attributes:
        intrinsics: ``(4,)`` fx, fy, cx, cy in pixels (pixel centres at integer coordinates).
        distortion_model: ``"radtan"`` (OpenCV's k1, k2, p1, p2[, k3]), ``"equidistant"``
            (OpenCV fisheye k1..k4) or ``"none"``.
        distortion: the coefficients of that model.
        resolution: ``(W, H)`` of the raw images.
        T_cam_imu: ``(4, 4)`` maps IMU-frame points into the camera frame, or None when the
            calibration has no camera-IMU part.
        timeshift_cam_imu_s: ``t_imu = t_cam + shift`` (seconds).
        row_delay_s: seconds between the capture of two consecutive raw rows, or None (unknown).
        source: the calibration file.
        row_delay_source: where ``row_delay_s`` came from (a key of ``source``, a sensor default
            or an override), for the summary.
        readout_direction: ``top_to_bottom`` (row 0 read first) or ``bottom_to_top``
            (``src.formats.sensor.READOUT_DIRECTIONS``).
    """

    intrinsics: np.ndarray
    distortion_model: str
    distortion: np.ndarray
    resolution: tuple[int, int]
    T_cam_imu: np.ndarray | None
    timeshift_cam_imu_s: float
    row_delay_s: float | None
    source: Path
    row_delay_source: str = "calibration"
    readout_direction: str = "top_to_bottom"

    def with_overrides(
        self,
        row_delay_s: float | None = None,
        readout_s: float | None = None,
        timeshift_cam_imu_s: float | None = None,
        readout_direction: str | None = None,
    ) -> RsCamera:
        """The camera with a row delay / readout (``readout_s / (H - 1)``) / time shift /
        readout direction given by the user instead of the calibration's (None keeps the
        calibration's)."""
        cam = self
        if readout_direction is not None:
            if readout_direction not in READOUT_DIRECTIONS:
                raise RecordingError(
                    f"readout_direction={readout_direction}: must be one of "
                    f"{list(READOUT_DIRECTIONS)}"
                )
            cam = replace(cam, readout_direction=str(readout_direction))
        if row_delay_s is not None and readout_s is not None:
            raise RecordingError("give row_delay_s or readout_s, not both")
        h = self.resolution[1]
        if readout_s is not None:
            what = f"readout_s={readout_s} override"
            if not (np.isfinite(readout_s) and readout_s > 0):
                raise RecordingError(f"{what}: the readout must be a number > 0")
            row_delay_s = row_delay_from_readout(readout_s, h)
        else:
            what = f"row_delay_s={row_delay_s} override"
        if row_delay_s is not None:
            if not (np.isfinite(row_delay_s) and row_delay_s > 0):
                raise RecordingError(f"{what}: the row delay must be a number > 0")
            cam = replace(cam, row_delay_s=float(row_delay_s), row_delay_source=what)
        if timeshift_cam_imu_s is not None:
            if not np.isfinite(timeshift_cam_imu_s):
                raise RecordingError(f"timeshift_cam_imu={timeshift_cam_imu_s} must be finite")
            cam = replace(cam, timeshift_cam_imu_s=float(timeshift_cam_imu_s))
        return cam


@dataclass(frozen=True)
class ImuSamples:
    """IMU samples on the IMU's clock: ``ns (M,)`` int64, ``gyro``/``acc`` ``(M, 3)`` float64
    (rad/s, m/s^2, IMU frame); ``source`` is the file. ``has_accelerometer`` is False when the
    recording has a gyroscope only (``acc`` then holds zeros: a video's telemetry or a description
    file without one); a model that reads the accelerometer refuses it."""

    ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray
    source: Path
    has_accelerometer: bool = True


@dataclass(frozen=True)
class Recording:
    """One recording (see the module docstring for the conventions).

    Attributes:
        root: the folder given.
        format: one of :data:`FORMATS`.
        camera: the RS camera.
        camera_name: its name in the layout (``cam1`` of a TUM-RS export, ``cam0`` of EuRoC).
        frame_ns: ``(N,)`` int64 strictly increasing frame stamps.
        images: ``N`` image paths, in ``frame_ns`` order (empty for a video or a bag: their
            frames are read through ``frames``).
        imu: the IMU samples, or None when the recording has none.
        exposure_ms: ``(N,)`` exposure times, or None (unknown).
        stamp_row: the layout's stamp convention (one of :data:`STAMP_ROWS`).
        frames_source: the file (or folder) that lists the frames, for messages.
        truth: the simulator's truth folder (``<sequence>/sim``) when present, else None; the
            correction never reads it (only ``score=true`` does).
        frames: the frame source behind :meth:`read_frame` (``src.data.recording.open_recording``
            gives the folder layouts one reading ``images``).
        info: what the reader found and decided, for the log and ``summary.json`` (the camera
            model, where the readout and the IMU axes came from, gaps between frames...).
        estimate: what the recording leaves to ``python -m src.calibrate`` (``"readout"``,
            ``"T_cam_imu"``: a description file's ``estimate``, ``src.formats.description``);
            the camera's ``row_delay_s`` / ``T_cam_imu`` are then None.
    """

    root: Path
    format: str
    camera: RsCamera
    camera_name: str
    frame_ns: np.ndarray
    images: list[Path]
    imu: ImuSamples | None
    exposure_ms: np.ndarray | None
    stamp_row: str
    frames_source: Path
    truth: Path | None = None
    frames: FrameSource | None = None
    info: dict[str, Any] = field(default_factory=dict)
    estimate: tuple[str, ...] = ()

    def __len__(self) -> int:
        return len(self.frame_ns)

    def read_frame(self, i: int) -> np.ndarray:
        """Frame ``i`` as an ``(H, W)`` uint8 grey image (the :class:`FrameSource` contract)."""
        if self.frames is None:
            raise RecordingError(
                f"{self.root}: the recording has no frame source (open it with "
                "src.data.recording.open_recording)"
            )
        return self.frames.read(int(i))

    def close(self) -> None:
        """Release the frame source's files (a video or a bag kept open for reading)."""
        if self.frames is not None:
            self.frames.close()


def first_row_offset_s(
    stamp_row: str, row_delay_s: float, raw_height: int, exposure_ms: float | None = None
) -> float:
    """Seconds from a frame's stamp to the capture of its first-read row (the stamp rule of the
    module docstring): ``first`` 0, ``middle`` ``-(H_raw - 1) / 2 * row_delay_s``
    (:func:`src.formats.sensor.middle_row`), ``exposure_start`` half the exposure.

    Raises:
        RecordingError: ``exposure_start`` without a finite ``exposure_ms``, or an unknown
            ``stamp_row``.
    """
    if stamp_row == "first":
        return 0.0
    if stamp_row == "middle":
        return -row_time_s(0.0, middle_row(raw_height), row_delay_s)
    if stamp_row == "exposure_start":
        if exposure_ms is None or not np.isfinite(exposure_ms):
            raise RecordingError(
                "stamp_row=exposure_start needs the exposure time of each frame (a times.txt "
                "with an exposure column) or exposure_ms=..."
            )
        return 0.5e-3 * float(exposure_ms)  # ms -> s, halved
    raise RecordingError(f"stamp_row must be one of {list(STAMP_ROWS)}, got {stamp_row!r}")


def split_root(path: Path, folder: str, layout: str) -> tuple[Path, Path]:
    """``(sequence folder, its folder)`` of a sequence folder holding ``folder`` or of
    ``folder`` itself (``dataset-seqN`` / ``dso``, ``<seq>`` / ``mav0``)."""
    path = Path(path)
    if (path / folder).is_dir():
        return path, path / folder
    if path.name == folder and path.is_dir():
        return path.parent, path
    raise RecordingError(f"input={path}: no {folder}/ folder ({layout})")


def truth_dir(root: Path) -> Path | None:
    """``root/sim`` when it holds the simulator's truth (``meta.json``), else None."""
    sim = Path(root) / "sim"
    return sim if (sim / "meta.json").is_file() else None


def camera_from_calib(
    calib, row_delay_s: float | None, source: Path, row_delay_source: str
) -> RsCamera:
    """The ``RsCamera`` of a ``src.formats.sensor.CameraCalib`` (the simulator's, the WHU-style
    and the stereo rig's calibration)."""
    return RsCamera(
        intrinsics=np.asarray(calib.intrinsics, dtype=np.float64),
        distortion_model=str(calib.distortion_model),
        distortion=np.asarray(calib.distortion, dtype=np.float64),
        resolution=(int(calib.resolution[0]), int(calib.resolution[1])),
        T_cam_imu=np.asarray(calib.T_cam_imu, dtype=np.float64),
        timeshift_cam_imu_s=float(calib.timeshift_cam_imu),
        row_delay_s=None if row_delay_s is None else float(row_delay_s),
        source=Path(source),
        row_delay_source=row_delay_source,
    )


def check_camera_model(path: Path, name: str, model: str, coeffs: np.ndarray) -> None:
    """Raise :class:`RecordingError` unless ``model`` with ``coeffs`` is one OpenCV undistorts."""
    if model not in DISTORTION_MODELS:
        raise RecordingError(
            f"{path}: {name} distortion model {model!r} is not supported; OpenCV undistorts "
            f"{sorted(DISTORTION_MODELS)} (Kalibr's pinhole-radtan and pinhole-equi)"
        )
    if len(coeffs) not in DISTORTION_MODELS[model]:
        want = " or ".join(str(n) for n in DISTORTION_MODELS[model])
        raise RecordingError(
            f"{path}: {name} {model} distortion needs {want} coefficients, got {len(coeffs)}"
        )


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
