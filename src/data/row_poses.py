"""Step 2: row times, readout coverage and row-wise poses of the rectified cam1.

Row times (``docs/conventions.md``): processed row ``v`` of a frame is read at
``t_frame + v * row_delay_raw * (H_raw - 1) / (H - 1)`` (row 0 at the frame's file-name time;
:func:`src.formats.sensor.processed_row_delay_s`, :func:`src.formats.sensor.row_time_s`).
Times are handled as float64 seconds relative to an integer reference (``ref_ns``), which keeps
nanosecond resolution for sequences of any length.

The motion-capture poses ``T_world_imu`` are (optionally, by default) denoised by cubic smoothing
splines, then interpolated by a cubic spline per translation axis
(``scipy.interpolate.CubicSpline``) and a rotation spline (``scipy.spatial.transform.
RotationSpline``), moved to the rectified cam1 frame,
``T_world_cam1rect(t) = T_world_imu(t) T_imu_cam1 R_rect^T``, and turned into row poses
``T_v = T_world_cam1rect(row 0)^-1 T_world_cam1rect(row v)`` (maps row-v camera points into the
row-0 camera frame; row 0 is the identity).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
import torch
from scipy.interpolate import CubicSpline, make_smoothing_spline
from scipy.spatial.transform import Rotation, RotationSpline

from src.formats.sensor import row_time_s
from src.geometry import matrix_to_pose6, se3_compose, se3_inverse
from src.utils.errors import UserError

__all__ = [
    "PoseSpline",
    "coverage_drops",
    "readout_drops",
    "row_poses",
    "row_times_s",
]


def row_times_s(frame_ns: np.ndarray, height: int, row_delay_s: float, ref_ns: int) -> np.ndarray:
    """Capture time of every processed row.

    Args:
        frame_ns: ``(n,)`` int64 frame times (first row).
        height: processed rows H.
        row_delay_s: processed row delay (:func:`src.formats.sensor.processed_row_delay_s`).
        ref_ns: integer time origin.

    Returns:
        ``(n, H)`` float64 seconds since ``ref_ns``.
    """
    start = (np.asarray(frame_ns, dtype=np.int64) - np.int64(ref_ns)).astype(np.float64) * 1e-9
    return row_time_s(start[:, None], np.arange(height, dtype=np.float64)[None, :], row_delay_s)


def _seconds(ns: np.ndarray, ref_ns: int) -> np.ndarray:
    return (np.asarray(ns, dtype=np.int64) - np.int64(ref_ns)).astype(np.float64) * 1e-9


def coverage_drops(
    start_s: np.ndarray,
    end_s: np.ndarray,
    sample_s: np.ndarray,
    max_gap_s: float,
    source: str,
    span: str = "the readout",
) -> list[str | None]:
    """Why each readout window is not covered by a sensor's samples (None = covered).

    A window ``[start, end]`` is covered when ``sample[0] <= start``, ``end <= sample[-1]`` and no
    interval between consecutive samples that overlaps the window is longer than ``max_gap_s``.

    Args:
        start_s, end_s: ``(n,)`` readout windows (seconds).
        sample_s: ``(M,)`` increasing sample times of the sensor (seconds).
        max_gap_s: longest tolerated interval between samples.
        source: sensor name for the reason text (e.g. ``"mocap"``).
        span: what the windows are, for the reason text (``src.correct``'s IMU window of an
            ImuWindowPoseNet says so).

    Returns:
        ``n`` entries: None or the reason, e.g. ``"mocap does not cover the readout"``.
    """
    reasons: list[str | None] = [None] * len(start_s)
    if len(sample_s) < 2:
        return [f"{source} has fewer than 2 samples"] * len(start_s)
    outside = (start_s < sample_s[0]) | (end_s > sample_s[-1])
    gaps = np.diff(sample_s)
    big = np.nonzero(gaps > max_gap_s)[0]
    gap_hit = np.zeros(len(start_s), dtype=bool)
    if len(big):
        g0, g1 = sample_s[big], sample_s[big + 1]
        gap_hit = ((g0[None, :] < end_s[:, None]) & (g1[None, :] > start_s[:, None])).any(axis=1)
    for i in np.nonzero(outside)[0]:
        reasons[i] = f"{source} does not cover {span}"
    for i in np.nonzero(gap_hit & ~outside)[0]:
        reasons[i] = f"{source} gap > {max_gap_s * 1e3:g} ms in {span}"
    return reasons


def readout_drops(
    frame_ns: np.ndarray,
    height: int,
    row_delay_s: float,
    ref_ns: int,
    sensors: Mapping[str, tuple[np.ndarray, float]],
) -> list[str | None]:
    """Why each frame is dropped (None = kept): its readout, processed row 0 to ``height - 1``
    (:func:`row_times_s`), not covered by one of ``sensors`` (:func:`coverage_drops`, gaps
    included); the first sensor that fails names the reason. Used by ``src.prepare`` and the
    WHU conversion.

    Args:
        frame_ns: ``(n,)`` int64 frame times (first row).
        height, row_delay_s: processed rows and their delay.
        ref_ns: integer time origin.
        sensors: name -> ``(sample ns (M,) int64 on the camera clock, longest tolerated gap s)``.
    """
    start = row_times_s(frame_ns, 1, row_delay_s, ref_ns)[:, 0]
    end = row_time_s(start, height - 1, row_delay_s)
    reasons: list[str | None] = [None] * len(start)
    for name, (sample_ns, max_gap_s) in sensors.items():
        sample_s = (np.asarray(sample_ns, dtype=np.int64) - np.int64(ref_ns)) * 1e-9
        for i, why in enumerate(coverage_drops(start, end, sample_s, max_gap_s, name)):
            reasons[i] = reasons[i] or why
    return reasons


@dataclass(frozen=True)
class PoseSpline:
    """Cubic-spline interpolation of the motion-capture pose ``T_world_imu(t)``.

    Attributes:
        ref_ns: time origin of the spline's seconds.
        knots_s: ``(K,)`` sample times (seconds since ``ref_ns``).
        translation: per-axis ``CubicSpline`` of the translation (m).
        rotation: ``RotationSpline`` of the rotation.
    """

    ref_ns: int
    knots_s: np.ndarray
    translation: CubicSpline
    rotation: RotationSpline

    @classmethod
    def fit(
        cls,
        mocap_ns: np.ndarray,
        t: np.ndarray,
        q_wxyz: np.ndarray,
        ref_ns: int,
        smoothing: str | float | None = 3e-5,
    ) -> PoseSpline:
        """Fit to ``(K,)`` int64 times, ``(K, 3)`` translations and ``(K, 4)`` wxyz quaternions.

        Args:
            mocap_ns, t, q_wxyz: the motion-capture samples of ``T_world_imu``.
            ref_ns: time origin of the spline's seconds.
            smoothing: denoising of the samples before interpolation. ``None``: none (the
                interpolating splines pass through every noisy sample, as the paper's scripts).
                A float ``lam`` (default 3e-5) or ``"gcv"``: each translation axis and each
                component of the sign-aligned quaternion is replaced by a cubic smoothing spline
                (``scipy.interpolate.make_smoothing_spline``, ``lam`` chosen by generalised
                cross-validation for ``"gcv"``) evaluated at the sample times, quaternions
                renormalised. Mocap noise of a few mrad per sample otherwise dominates the row
                poses: the relative rotation over a 30 ms readout is only ~0.05 rad.
        """
        s = _seconds(mocap_ns, ref_ns)
        if len(s) < 4:
            raise UserError(f"PoseSpline.fit: need at least 4 mocap samples, got {len(s)}")
        if not np.all(np.diff(s) > 0):
            raise UserError("PoseSpline.fit: mocap times must be strictly increasing")
        if not (np.isfinite(t).all() and np.isfinite(q_wxyz).all()):
            raise ValueError("PoseSpline.fit: mocap translation and quaternion must be finite")
        t = np.asarray(t, dtype=np.float64)
        q = np.asarray(q_wxyz, dtype=np.float64) / np.linalg.norm(q_wxyz, axis=1, keepdims=True)
        if smoothing is not None:
            if smoothing != "gcv" and not (isinstance(smoothing, float | int) and smoothing > 0):
                raise ValueError(
                    f"PoseSpline.fit: smoothing must be None, 'gcv' or a float > 0, got "
                    f"{smoothing!r}"
                )
            lam = None if smoothing == "gcv" else float(smoothing)
            # one sign per sample so that neighbouring quaternions are close (q and -q agree)
            flips = np.concatenate([[1.0], np.sign(np.sum(q[1:] * q[:-1], axis=1))])
            q = q * np.cumprod(np.where(flips == 0, 1.0, flips))[:, None]
            t = np.stack([make_smoothing_spline(s, t[:, c], lam=lam)(s) for c in range(3)], -1)
            q = np.stack([make_smoothing_spline(s, q[:, c], lam=lam)(s) for c in range(4)], -1)
            q /= np.linalg.norm(q, axis=1, keepdims=True)
        rot = Rotation.from_quat(q, scalar_first=True)
        return cls(
            ref_ns=int(ref_ns),
            knots_s=s,
            translation=CubicSpline(s, t, axis=0),
            rotation=RotationSpline(s, rot),
        )

    def matrices(self, times_s: np.ndarray) -> np.ndarray:
        """``T_world_imu`` at ``times_s`` (shape ``S``, s since ``ref_ns``): ``S + (4, 4)``."""
        flat = np.asarray(times_s, dtype=np.float64).reshape(-1)
        out = np.zeros((len(flat), 4, 4))
        out[:, :3, :3] = self.rotation(flat).as_matrix()
        out[:, :3, 3] = self.translation(flat)
        out[:, 3, 3] = 1.0
        return out.reshape(*np.shape(times_s), 4, 4)


def row_poses(
    spline: PoseSpline, times_s: np.ndarray, T_imu_cam1rect: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Row poses of the rectified cam1.

    Args:
        spline: the mocap spline.
        times_s: ``(n, H)`` row times (seconds since ``spline.ref_ns``).
        T_imu_cam1rect: ``(4, 4)`` maps rectified-cam1 points into the IMU frame
            (``T_imu_cam1 R_rect^T``).

    Returns:
        ``(pose6, T_world_cam1rect_row0)``: ``(n, H, 6)`` float64 row poses ``T_v`` (row 0 =
        identity, see module docstring) and ``(n, 4, 4)`` the first row's camera pose in the world.
    """
    t_w_imu = torch.from_numpy(spline.matrices(times_s))
    t_w_cam = se3_compose(t_w_imu, torch.from_numpy(np.asarray(T_imu_cam1rect, dtype=np.float64)))
    rel = se3_compose(se3_inverse(t_w_cam[:, :1]), t_w_cam)
    return matrix_to_pose6(rel).numpy(), t_w_cam[:, 0].numpy()
