"""Camera calibration types, the TUM-RS sensor and the rolling-shutter timing rules.

Everything that decides *when* a row was read lives here (``docs/conventions.md``, "Time"):

- raw row ``r`` of a frame is read at ``t_frame + r * row_delay`` (:func:`row_time_s`), ``t_frame``
  being the frame's file-name time (the first row);
- a sensor's raw row delay is its readout divided by its raw rows (:func:`raw_row_delay_s`); the
  simulator keeps the real sensor's readout at every raw size;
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
    "TUM_RAW_RESOLUTION",
    "TUM_RAW_ROW_DELAY_S",
    "TUM_READOUT_S",
    "CameraCalib",
    "RigCalib",
    "processed_row_delay_s",
    "raw_row_delay_s",
    "row_time_s",
    "span_row_delay_s",
]

TUM_RAW_RESOLUTION: tuple[int, int] = (1280, 1024)
"""(W, H) of both cameras of the TUM-RS rig."""
TUM_RAW_ROW_DELAY_S = 29.4737e-6
"""Row delay of the real TUM-RS cam1 (seconds per raw row at its 1024 rows)."""
TUM_READOUT_S = TUM_RAW_RESOLUTION[1] * TUM_RAW_ROW_DELAY_S
"""Readout time of one TUM-RS rolling-shutter image (~30.18 ms)."""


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


def raw_row_delay_s(raw_height: int, readout_s: float = TUM_READOUT_S) -> float:
    """Seconds per raw row of a sensor of ``raw_height`` rows: ``readout_s / raw_height``.

    The default readout is the TUM-RS sensor's, so a smaller simulated sensor reads its rows in
    the same total time as the real one.
    """
    if not raw_height > 0 or not readout_s > 0:
        raise ValueError(
            f"raw_row_delay_s: raw_height and readout_s must be > 0, got {raw_height}, {readout_s}"
        )
    return float(readout_s) / int(raw_height)


def span_row_delay_s(readout_s: float, rows: int) -> float:
    """Seconds per row of a readout that spans the first to the last of ``rows`` rows (Kalibr's
    ``readout_s = line_delay * (rows - 1)``): ``readout_s / (rows - 1)``. (The simulator's and the
    TUM sensor's readout covers ``rows`` row periods instead: :func:`raw_row_delay_s`.) The
    caller validates ``readout_s``."""
    return float(readout_s) / (int(rows) - 1)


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


def row_time_s(frame_s, row, row_delay_s):
    """Capture time of row ``row`` of a frame whose first row is read at ``frame_s``.

    ``frame_s + row * row_delay_s`` (seconds); broadcasts over numpy arrays and torch tensors
    (``row`` may be fractional: the unrounded raw row of a rectified pixel).
    """
    return frame_s + row * row_delay_s
