"""Step 3: IMU samples rotated into the rectified cam1 frame, interpolated to every row time.

``g_cam1rect = R_rect R_cam1_imu g_imu`` (and the same for the accelerometer): a pure rotation of
the measured vectors, no lever-arm term, as the paper's "we rotate the IMU data to the RS camera
frame". Rotation and linear interpolation commute, so the samples are rotated once and then
interpolated linearly (``np.interp`` per channel) to each processed row's time.
"""

from __future__ import annotations

import numpy as np

__all__ = ["cam1rect_from_imu", "imu_from_cam1rect", "row_imu"]


def cam1rect_from_imu(rect, calib) -> np.ndarray:
    """``R_cam1rect_imu = R_rect R_cam1_imu`` (3, 3): rotates IMU-frame vectors into the
    rectified cam1 frame (``rect``: a :class:`src.data.rectify.StereoRectification`,
    ``calib``: the rig's ``src.formats.sensor.RigCalib``)."""
    return rect.R_rect_cam1 @ np.asarray(calib.cam1.T_cam_imu, dtype=np.float64)[:3, :3]


def imu_from_cam1rect(rect, calib) -> np.ndarray:
    """``T_imu_cam1rect = T_imu_cam1 R_rect^T`` (4, 4): maps rectified-cam1 points into the IMU
    frame (the camera of the processed row poses, :func:`src.data.row_poses.row_poses`)."""
    r4 = np.eye(4)
    r4[:3, :3] = rect.R_rect_cam1
    return np.linalg.inv(np.asarray(calib.cam1.T_cam_imu, dtype=np.float64)) @ r4.T


def row_imu(
    imu_s: np.ndarray,
    gyro: np.ndarray,
    acc: np.ndarray,
    R_cam1rect_imu: np.ndarray,
    times_s: np.ndarray,
) -> np.ndarray:
    """Row-wise IMU of the rectified cam1.

    Args:
        imu_s: ``(M,)`` increasing IMU sample times (seconds, same origin as ``times_s``).
        gyro: ``(M, 3)`` rad/s in the IMU frame.
        acc: ``(M, 3)`` m/s^2 in the IMU frame (specific force, gravity included).
        R_cam1rect_imu: ``(3, 3)`` rotates IMU-frame vectors into the rectified cam1 frame.
        times_s: ``(n, H)`` row times; must lie inside ``[imu_s[0], imu_s[-1]]`` (frames outside
            are dropped before, see :func:`src.data.row_poses.coverage_drops`).

    Returns:
        ``(n, H, 6)`` float64 (gx, gy, gz, ax, ay, az) in the rectified cam1 frame.
    """
    times = np.asarray(times_s, dtype=np.float64)
    if times.size and (times.min() < imu_s[0] or times.max() > imu_s[-1]):
        raise ValueError(
            f"row_imu: row times [{times.min():.6f}, {times.max():.6f}] s lie outside the IMU "
            f"samples [{imu_s[0]:.6f}, {imu_s[-1]:.6f}] s"
        )
    rot = np.asarray(R_cam1rect_imu, dtype=np.float64)
    samples = np.concatenate([gyro @ rot.T, acc @ rot.T], axis=1)  # (M, 6)
    flat = times.reshape(-1)
    out = np.stack([np.interp(flat, imu_s, samples[:, c]) for c in range(6)], axis=-1)
    return out.reshape(*times.shape, 6)
