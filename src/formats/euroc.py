"""Text files of the EuRoC / ASL layout (the simulator's ``format=euroc`` and the corrected
sequence's ``export=euroc`` write them; ``src.data.euroc.reader`` reads them back).

Floats are written with Python's shortest round-trip repr (exact when read back).
"""

from __future__ import annotations

import numpy as np
import yaml

from src.formats.recording import RsCamera

__all__ = ["images_csv_text", "imu_csv_text", "sensor_yaml_text"]

IMU_HEADER = (
    "#timestamp [ns],w_RS_S_x [rad s^-1],w_RS_S_y [rad s^-1],w_RS_S_z [rad s^-1],"
    "a_RS_S_x [m s^-2],a_RS_S_y [m s^-2],a_RS_S_z [m s^-2]"
)


def images_csv_text(frame_ns: np.ndarray) -> str:
    """``camN/data.csv``: ``<ns>,<ns>.png`` per frame under EuRoC's header."""
    lines = ["#timestamp [ns],filename"] + [f"{int(t)},{int(t)}.png" for t in frame_ns]
    return "\n".join(lines) + "\n"


def imu_csv_text(ns: np.ndarray, gyro: np.ndarray, acc: np.ndarray) -> str:
    """``imuN/data.csv``: ``ns,wx,wy,wz,ax,ay,az`` (rad/s, m/s^2, IMU frame)."""
    rows = [
        ",".join([str(int(t)), *(repr(float(x)) for x in (*g, *a))])
        for t, g, a in zip(ns, gyro, acc, strict=True)
    ]
    return "\n".join([IMU_HEADER, *rows]) + "\n"


def sensor_yaml_text(camera: RsCamera, rate_hz: float, comment: str) -> str:
    """EuRoC's ``camN/sensor.yaml``: ``T_BS`` (the camera pose in the IMU/body frame,
    ``inv(T_cam_imu)``), rate, resolution and the pinhole model."""
    T_bs = np.linalg.inv(camera.T_cam_imu) if camera.T_cam_imu is not None else np.eye(4)
    model = {"radtan": "radial-tangential", "equidistant": "equidistant", "none": "none"}
    doc = {
        "sensor_type": "camera",
        "comment": comment,
        "T_BS": {"cols": 4, "rows": 4, "data": [float(x) for x in T_bs.reshape(-1)]},
        "rate_hz": float(rate_hz),
        "resolution": [int(camera.resolution[0]), int(camera.resolution[1])],
        "camera_model": "pinhole",
        "intrinsics": [float(x) for x in camera.intrinsics],
        "distortion_model": model[camera.distortion_model],
        "distortion_coefficients": [float(x) for x in camera.distortion],
    }
    return "# General sensor definitions.\n" + yaml.safe_dump(
        doc, default_flow_style=None, sort_keys=False, width=200
    )
