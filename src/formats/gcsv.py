"""Gyroflow ``.gcsv`` gyro logs (docs.gyroflow.xyz, "GCSV format"): written here, read by
telemetry-parser (``src.data.video.telemetry``).

A log starts with ``GYROFLOW IMU LOG``, then ``key,value`` header lines (``version``, ``id``,
``orientation``, ``vendor``, ``frame_readout_time`` in ms, ``frame_readout_direction`` 0..3,
``tscale`` s per time unit, ``gscale`` rad/s per gyro unit, ``ascale`` g per accelerometer unit),
then the column line ``t,gx,gy,gz,ax,ay,az`` and one sample per line. ``orientation`` maps the
sensor's axes onto Gyroflow's (three letters, lower case negated: ``src.formats.imu_orientation``);
telemetry-parser applies it, so the samples it returns are in Gyroflow's axes.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from src.formats.imu_orientation import GYROFLOW_AXES, orientation_matrix
from src.formats.recording import RecordingError

__all__ = ["G", "camera_imu_gcsv_text", "gcsv_text", "read_gcsv_header"]

G = 9.80665
"""m/s^2 per g (the unit of a gcsv accelerometer column times ``ascale``)."""


def gcsv_text(
    t_ns: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    readout_s: float | None,
    orientation: str = "XYZ",
    logger_id: str = "src_simulate",
    vendor: str = "simulator",
) -> str:
    """A ``.gcsv`` of samples at ``t_ns`` (integer ns on the video's clock), ``gyro`` (rad/s) and
    ``acc`` (m/s^2) in the sensor axes ``orientation`` maps onto Gyroflow's; times in ns
    (``tscale`` 1e-9), rates and accelerations as exact floats (``gscale`` 1, ``ascale`` 1)."""
    lines = [
        "GYROFLOW IMU LOG",
        "version,1.3",
        f"id,{logger_id}",
        f"orientation,{orientation}",
        f"vendor,{vendor}",
    ]
    if readout_s is not None:
        lines += [f"frame_readout_time,{readout_s * 1e3!r}", "frame_readout_direction,0"]
    lines += ["tscale,0.000000001", "gscale,1.0", "ascale,1.0", "t,gx,gy,gz,ax,ay,az"]
    ns = np.asarray(t_ns, dtype=np.int64)
    a_g = np.asarray(acc, dtype=np.float64) / G
    for t, g, a in zip(ns, np.asarray(gyro, dtype=np.float64), a_g, strict=True):
        lines.append(",".join([str(int(t)), *(repr(float(x)) for x in (*g, *a))]))
    return "\n".join(lines) + "\n"


def camera_imu_gcsv_text(
    t_ns: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    R_cam_imu: np.ndarray,
    readout_s: float | None,
) -> str:
    """:func:`gcsv_text` of an IMU whose samples ``R_cam_imu`` rotates into the camera frame,
    written in Gyroflow's axes (``orientation`` XYZ: camera = ``R_gyroflow @ log``), the log a
    camera's own gyro would give (no lever arm)."""
    R = orientation_matrix(GYROFLOW_AXES).T @ np.asarray(R_cam_imu, dtype=np.float64)
    return gcsv_text(t_ns, np.asarray(gyro) @ R.T, np.asarray(acc) @ R.T, readout_s)


_MAGIC = ("GYROFLOW IMU LOG", "CAMERA IMU LOG")  # the spec allows either first line
_SCALES = {"tscale": "seconds per time unit", "gscale": "rad/s per gyro unit"}


def read_gcsv_header(path: Path, key: str = "gyro_log") -> dict[str, str]:
    """The ``key,value`` header of a ``.gcsv`` (up to its column line), checked before
    telemetry-parser reads it: the first line (``GYROFLOW IMU LOG`` or ``CAMERA IMU LOG``), the
    column line, ``tscale`` and ``gscale`` as numbers > 0 (``ascale`` too when the log has
    accelerometer columns).

    Raises:
        RecordingError: any of those missing or malformed (the file and the line named).
    """
    try:
        with Path(path).open("r", encoding="utf-8", errors="replace") as f:
            lines = [f.readline().strip() for _ in range(64)]
    except OSError as err:
        raise RecordingError(f"{key}={path}: cannot be read ({err})") from None
    if lines[0] not in _MAGIC:
        raise RecordingError(
            f"{key}={path}: not a Gyroflow .gcsv log: line 1 is {lines[0][:40]!r}, not "
            f"{' or '.join(repr(m) for m in _MAGIC)}"
        )
    header: dict[str, str] = {}
    for line in lines[1:]:
        if line.startswith("t,"):
            columns = line.split(",")
            break
        name, _, value = line.partition(",")
        header[name.strip()] = value.strip()
    else:
        raise RecordingError(f"{key}={path}: no column line (t,gx,gy,gz,...) in its header")
    need = dict(_SCALES)
    if any(c.startswith("a") for c in columns):
        need["ascale"] = "g per accelerometer unit"
    for name, what in need.items():
        try:
            ok = float(header[name]) > 0
        except (KeyError, ValueError):
            ok = False
        if not ok:
            got = f"{name},{header[name]}" if name in header else "no such line"
            raise RecordingError(
                f"{key}={path}: the header needs a line {name},<{what}, a number > 0> (got "
                f"{got}); without it the samples' units are unknown"
            )
    return header
