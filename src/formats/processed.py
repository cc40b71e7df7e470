"""Facts of the processed layout that the networks, the losses and the evaluation depend on.

- Row poses are stored in metres / radians; the pose networks predict them scaled by
  :data:`POSE_SCALE` (the paper's factor, which keeps poses inside tanh's range).
- The row IMU has six channels ``gx, gy, gz, ax, ay, az`` (:data:`IMU_CHANNELS`, rad/s and m/s^2 in
  the rectified cam1 frame); each sensor setting of the paper's ablation feeds the channels of
  :data:`SENSOR_CHANNELS`.
- The networks' ResNet body has stride 32, so a processed image's width and height must be
  multiples of :data:`SIZE_MULTIPLE` (:func:`check_size`).
"""

from __future__ import annotations

from collections.abc import Sequence

from src.utils.errors import UserError

__all__ = [
    "IMU_CHANNELS",
    "POSE_SCALE",
    "SENSOR_CHANNELS",
    "SIZE_MULTIPLE",
    "check_sensors",
    "check_size",
    "select_imu",
]

POSE_SCALE = 10.0
"""The pose networks predict ``POSE_SCALE * (tx, ty, tz, rx, ry, rz)``."""

IMU_CHANNELS = ("gx", "gy", "gz", "ax", "ay", "az")
"""Channel order of the processed row IMU (``imu_cam1_v1.npy``)."""

SENSOR_CHANNELS: dict[str, tuple[int, ...]] = {
    "none": (),
    "acc": (3, 4, 5),
    "gyr": (0, 1, 2),
    "full": (0, 1, 2, 3, 4, 5),
}
"""IMU channels (indices into :data:`IMU_CHANNELS`) that each sensor setting feeds."""

SIZE_MULTIPLE = 32
"""Processed width and height must be multiples of this (the networks' stride)."""


def check_sensors(sensors: str, name: str = "sensors") -> str:
    """``sensors`` if it is a key of :data:`SENSOR_CHANNELS`, else a UserError naming ``name``."""
    if sensors not in SENSOR_CHANNELS:
        raise UserError(f"{name} must be one of {list(SENSOR_CHANNELS)}, got {sensors!r}")
    return sensors


def select_imu(row_imu, sensors: str):
    """The channels of ``row_imu (..., 6)`` (tensor or array) that ``sensors`` selects.

    Returns:
        ``(..., C)`` with C = 0, 3 or 6.
    """
    return row_imu[..., list(SENSOR_CHANNELS[check_sensors(sensors)])]


def check_size(size: Sequence[int], name: str = "resolution") -> tuple[int, int]:
    """``(W, H)`` of a processed image, checked to be positive multiples of :data:`SIZE_MULTIPLE`.

    Raises:
        UserError: naming the setting ``name``, with the nearest sizes that work.
    """
    try:
        w, h = (int(x) for x in size)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be [W, H] integers, got {size!r}") from None
    if w % SIZE_MULTIPLE or h % SIZE_MULTIPLE or w <= 0 or h <= 0:

        def near(x: int) -> int:
            return max(SIZE_MULTIPLE, SIZE_MULTIPLE * round(x / SIZE_MULTIPLE))

        raise UserError(
            f"{name}={[w, h]}: width and height must be positive multiples of {SIZE_MULTIPLE} "
            f"(the networks' stride), e.g. {[near(w), near(h)]}"
        )
    return w, h
