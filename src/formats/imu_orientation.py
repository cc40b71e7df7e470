"""IMU axes of cameras that record their own gyroscope: how the axes telemetry-parser reports map
onto the camera frame of this project (x right, y down, z forward, docs/conventions.md).

An orientation is written the Gyroflow way, as three letters: letter ``i`` names the IMU axis
(``X``, ``Y``, ``Z`` of the samples as telemetry-parser normalises them) that gives camera axis
``i``; a lower-case letter takes it negated. ``"YxZ"`` reads: camera x = +Y, camera y = -X,
camera z = +Z. A camera's gyroscope and accelerometer share the orientation.

The table :data:`CAMERA_IMU_ORIENTATIONS` holds the camera models whose orientation was measured
on a real recording (docs/formats.md, "Action cameras": the file and the measurement); any other
model is refused unless the user gives ``imu_orientation=``. Gyroflow ``.gcsv`` logs state their
own sensor orientation (telemetry-parser applies it), which leaves the samples in Gyroflow's
axes; :data:`GYROFLOW_AXES` maps those onto the camera.
"""

from __future__ import annotations

import numpy as np

from src.formats.recording import RecordingError

__all__ = [
    "CAMERA_IMU_ORIENTATIONS",
    "GYROFLOW_AXES",
    "orientation_matrix",
    "orientation_string",
]

CAMERA_IMU_ORIENTATIONS: dict[tuple[str, str], str] = {
    # telemetry-parser's HERO5 axes are (up, right, forward); the up axis and the pan's sign are
    # measured on samples/karma.mp4, right / forward follow from the parser's axis
    # names and its HERO6 rule (docs/formats.md "Action cameras"; tests/data/test_video.py)
    ("GoPro", "HERO5 Black"): "YxZ",
}
"""``(telemetry-parser's camera, model)`` -> orientation of its normalised IMU samples."""

GYROFLOW_AXES = CAMERA_IMU_ORIENTATIONS[("GoPro", "HERO5 Black")]
"""Gyroflow's IMU axes -> camera axes. telemetry-parser leaves a HERO5 Black's samples unrotated
and Gyroflow takes them as they are (its orientation ``XYZ`` for that camera), so Gyroflow's axes
are that camera's: the measured HERO5 Black row above."""


def orientation_matrix(spec: str, what: str = "imu_orientation") -> np.ndarray:
    """The ``(3, 3)`` rotation ``R`` with ``camera = R @ imu`` of an orientation string.

    Raises:
        RecordingError: not three letters naming each of X, Y, Z once, or a reflection (an
            odd number of sign flips of an even permutation, or the reverse).
    """
    s = str(spec).strip()
    if len(s) != 3 or sorted(s.upper()) != ["X", "Y", "Z"]:
        raise RecordingError(
            f"{what}={spec!r}: give three letters naming each IMU axis once (X, Y, Z; lower case "
            "negates), letter i the IMU axis along camera axis i (x right, y down, z forward), "
            "e.g. YxZ"
        )
    R = np.zeros((3, 3))
    for i, c in enumerate(s):
        R[i, "XYZ".index(c.upper())] = 1.0 if c.isupper() else -1.0
    if np.linalg.det(R) < 0:
        raise RecordingError(
            f"{what}={spec!r} mirrors the axes (determinant -1): flip the sign of one axis"
        )
    return R


def orientation_string(R: np.ndarray) -> str:
    """The orientation string of a signed permutation matrix (inverse of
    :func:`orientation_matrix`)."""
    R = np.asarray(R)
    out = []
    for i in range(3):
        j = int(np.argmax(np.abs(R[i])))
        out.append("XYZ"[j] if R[i, j] > 0 else "xyz"[j])
    return "".join(out)
