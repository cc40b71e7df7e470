"""The units a recording's files may state, and their factors to the project's units (rad/s,
m/s^2, integer ns): one table for every reader that reads a unit from a file (the EuRoC
``imu0/data.csv`` header, the description file ``recording.yaml``: docs/formats.md). A unit
not listed here is refused, never guessed.
"""

from __future__ import annotations

import math

from src.formats.gcsv import G
from src.formats.recording import RecordingError

__all__ = ["ACC_UNITS", "GYRO_UNITS", "TIME_UNITS", "unit_factor"]

GYRO_UNITS = {
    "rad/s": 1.0,
    "rad s^-1": 1.0,
    "deg/s": math.pi / 180.0,
    "deg s^-1": math.pi / 180.0,
}
"""Angular-rate unit -> rad/s per unit."""

ACC_UNITS = {"m/s^2": 1.0, "m s^-2": 1.0, "g": G}
"""Acceleration unit -> m/s^2 per unit."""

TIME_UNITS = {"s": 1_000_000_000, "ms": 1_000_000, "us": 1_000, "ns": 1}
"""Time unit -> ns per unit (the units of ``src.formats.textio.time_parser``)."""


def unit_factor(table: dict[str, float], unit: object, where: str) -> float:
    """The factor of ``unit`` in ``table``.

    Raises:
        RecordingError: ``unit`` is not a key of ``table`` (``where`` names the file and key).
    """
    key = " ".join(str(unit).strip().split())
    if key not in table:
        raise RecordingError(f"{where}: unit {unit!r} is not one of {list(table)}")
    return table[key]
