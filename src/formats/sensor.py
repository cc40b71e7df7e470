"""Camera calibration types, the TUM-RS sensor and the rolling-shutter timing rules.

Everything that decides *when* a row was read lives here (``docs/conventions.md``, "Time"):

- raw row ``r`` of a frame is read at ``t_frame + r * row_delay`` (:func:`row_time_s`), ``t_frame``
  being the frame's file-name time (the first row); a sensor read bottom-to-top
  (``readout_direction="bottom_to_top"``) reads row ``H - 1`` first, so row ``r`` at
  ``t_frame + (H - 1 - r) * row_delay``;
- the **readout** of a frame is the time from the capture of its first row to that of its last:
  ``readout = row_delay_s * (H - 1)`` (:func:`row_delay_from_readout`, :func:`readout_time_s`),
  as Kalibr, Gyroflow and VINS mean it; the simulator keeps the real sensor's readout at every
  raw size;
- processed row ``v`` (of ``H`` rows, resized from ``H_raw``) is read at
  ``t_frame + v * processed_row_delay_s(row_delay, H_raw, H)``, i.e. the first and the last
  processed rows keep the first and the last raw rows' times (:func:`processed_row_delay_s`).

Conventions of the calibration: ``T_cam_imu`` maps IMU-frame points into the camera frame;
``T_cn_cnm1`` maps cam0 points into cam1; intrinsics are in raw pixels with pixel centres at
integer coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = [
    "READOUT_DIRECTIONS",
    "TUM_RAW_RESOLUTION",
    "TUM_RAW_ROW_DELAY_S",
    "TUM_READOUT_S",
    "CameraCalib",
    "RigCalib",
    "check_readout_direction",
    "middle_row",
    "processed_row_delay_s",
    "readout_time_s",
    "resized_row_to_raw",
    "row_delay_from_readout",
    "row_time_s",
]

READOUT_DIRECTIONS = ("top_to_bottom", "bottom_to_top")
"""The order a rolling shutter reads its rows in: row 0 first (the default, every layout's
unless its calibration says otherwise) or the last row first."""

TUM_RAW_RESOLUTION: tuple[int, int] = (1280, 1024)
"""(W, H) of both cameras of the TUM-RS rig."""
TUM_RAW_ROW_DELAY_S = 29.4737e-6
"""Row delay of the real TUM-RS cam1 (seconds per raw row at its 1024 rows)."""
TUM_READOUT_S = (TUM_RAW_RESOLUTION[1] - 1) * TUM_RAW_ROW_DELAY_S
"""Readout time of one TUM-RS rolling-shutter image, first row to last (1023 x 29.4737 us =
30.15 ms)."""


@dataclass(frozen=True)
class CameraCalib:
    """Kalibr calibration of one camera.

    Attributes:
        intrinsics: ``(4,)`` fx, fy, cx, cy in raw pixels (pixel centres at integer coordinates).
        distortion: ``(4,)`` k1..k4 of the equidistant (OpenCV fisheye) model.
        resolution: ``(W, H)``.
        T_cam_imu: ``(4, 4)`` maps IMU-frame points into this camera's frame.
        camera_model: ``"pinhole"``.
        distortion_model: ``"equidistant"``.
        timeshift_cam_imu: seconds, ``t_imu = t_cam + shift`` (Kalibr; 0 when absent).
    """

    intrinsics: np.ndarray
    distortion: np.ndarray
    resolution: tuple[int, int]
    T_cam_imu: np.ndarray
    camera_model: str = "pinhole"
    distortion_model: str = "equidistant"
    timeshift_cam_imu: float = 0.0


@dataclass(frozen=True)
class RigCalib:
    """Both cameras; ``T_cn_cnm1`` ``(4, 4)`` maps cam0 points into cam1."""

    cam0: CameraCalib
    cam1: CameraCalib
    T_cn_cnm1: np.ndarray


def row_delay_from_readout(readout_s: float, rows: int) -> float:
    """Seconds between the captures of two consecutive rows of a sensor of ``rows`` rows whose
    readout (first row to last) takes ``readout_s``: ``readout_s / (rows - 1)``.

    The project's one readout rule (Kalibr's ``line_delay``, Gyroflow's ``frame_readout_time``).

    Raises:
        ValueError: ``rows < 2`` or a readout that is not a finite number > 0.
    """
    if int(rows) < 2 or not (np.isfinite(readout_s) and readout_s > 0):
        raise ValueError(
            "row_delay_from_readout: needs rows >= 2 and a readout > 0 s, got "
            f"{rows} rows, {readout_s} s"
        )
    return float(readout_s) / (int(rows) - 1)


def readout_time_s(row_delay_s: float, rows: int) -> float:
    """The readout (first row's capture to last row's) of ``rows`` rows ``row_delay_s`` seconds
    apart: ``row_delay_s * (rows - 1)`` (the inverse of :func:`row_delay_from_readout`)."""
    return float(row_delay_s) * (int(rows) - 1)


def processed_row_delay_s(row_delay_raw_s: float, raw_height: int, height: int) -> float:
    """Seconds between two processed rows: ``row_delay_raw * (H_raw - 1) / (H - 1)``.

    Processed row 0 is raw row 0 and processed row ``H - 1`` is raw row ``H_raw - 1`` (the
    corner-aligned resize of the rectification), so the processed rows span the same readout.
    """
    if height < 2 or raw_height < 2:
        raise ValueError(
            f"processed_row_delay_s: heights must be >= 2, got raw {raw_height}, processed {height}"
        )
    return float(row_delay_raw_s) * (raw_height - 1) / (height - 1)


def check_readout_direction(direction: str, what: str = "readout_direction") -> str:
    """``direction`` if it is one of :data:`READOUT_DIRECTIONS`, else ValueError naming ``what``."""
    if direction not in READOUT_DIRECTIONS:
        raise ValueError(f"{what} must be one of {list(READOUT_DIRECTIONS)}, got {direction!r}")
    return direction


def middle_row(rows: int) -> float:
    """The middle row of an image of ``rows`` rows, ``(rows - 1) / 2`` (a half row when ``rows``
    is even): the row of a ``middle`` stamp (:func:`src.formats.recording.first_row_offset_s`),
    of a WHU-style ``gs_instant: mid_row`` and, rounded down, of ``ref_row=middle``
    (``src.inference.stream``)."""
    return (int(rows) - 1) / 2


def resized_row_to_raw(y, height: int, raw_height: int):
    """Raw row of row ``y`` (fractional) of the raw image resized to ``height`` rows (pixel-area
    aligned, as ``cv2.resize``): ``(y + 0.5) * raw_height / height - 0.5`` (the rule of
    ``docs/conventions.md``); broadcasts over numpy arrays and torch tensors."""
    return (y + 0.5) * (raw_height / height) - 0.5


def row_time_s(
    frame_s, row, row_delay_s, direction: str = "top_to_bottom", rows: int | None = None
):
    """Capture time of row ``row`` of a frame whose first-read row is read at ``frame_s``.

    ``frame_s + row * row_delay_s`` (seconds) top-to-bottom, ``frame_s + (rows - 1 - row) *
    row_delay_s`` bottom-to-top (``rows`` the image height, then required); broadcasts over
    numpy arrays and torch tensors (``row`` may be fractional: the unrounded raw row of a
    rectified pixel).
    """
    if direction == "top_to_bottom":
        return frame_s + row * row_delay_s
    check_readout_direction(direction)
    if rows is None:
        raise ValueError("row_time_s: a bottom-to-top readout needs rows (the image height)")
    return frame_s + ((rows - 1) - row) * row_delay_s
