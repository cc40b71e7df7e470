"""Quality of a correction without ground truth (``python -m src.correct ... quality=true``).

Measured on features tracked between consecutive frames (``src.calibration.tracks``) of the
input frames as the correction reads them (the gyro path's undistorted inputs, in the output
camera; raw frames are normalised through the raw camera, ``src.calibration.model.bearings``)
and of the corrected frames (in the output pinhole camera), per frame pair:

- ``gyro_residual_px``: the median distance between where a feature was tracked to and where the
  gyroscope's rotation between its two capture times (each feature timed by its raw row,
  ``src.calibration.model``) moves it, at the timing used by the correction and at readout 0
  (the same camera-IMU offset, every row of a frame captured at its stamp: no rolling shutter).
  The timing that fits the camera better leaves the smaller residual.
- ``homography_residual_input_px`` / ``_corrected_px``: the median residual of one robust
  homography (OpenCV, MAGSAC++) fitted to the tracks of the input pair and of the corrected pair.
  A rotating global-shutter camera maps one frame onto the next by one homography; a rolling
  shutter bends that mapping, and a good correction straightens it.
- ``epipolar_residual_input_px`` / ``_corrected_px``: the median Sampson distance of the inliers
  of one robust essential matrix (OpenCV ``findEssentialMat`` with ``UsacParams``: five-point
  samples scored by MSAC, local optimisation, a least-squares polish of the inliers; on the
  normalised coordinates of each frame's own camera, inlier threshold ``EPIPOLAR_THRESHOLD_PX``),
  in pixels of that camera's focal length. (MAGSAC++'s weighted refit lets outliers near the
  threshold pull the model: 0.19 px on exact views with 20 % movers; this fit leaves 1e-12 px,
  tests/calibration/test_quality_epipolar.py.) Two global-shutter views of a static scene obey
  one essential matrix whatever the camera's rotation and translation; a rolling shutter gives
  every row its
  own pose and breaks it. Moving objects (a bus, a cyclist) and points fixed to the camera (a
  dashboard) break it too: they are the robust fit's outliers and are left out of the median.

Each comparison is summarised by the per-pair differences (readout 0 minus timing used; input
minus corrected: positive means better), their median and interquartile range, a 95% bootstrap
interval of the median (SciPy, ``n_resamples`` resamples of the pairs) and a verdict:
``measurable`` when the interval excludes 0 (by more than ``RESOLUTION_PX``), else
``within noise``. Limits
(``docs/quality.md``): a smooth pan's skew is nearly affine, so a homography absorbs it and the
homography residual sees only changes of the rotation within a readout (shake); translation and
near scenes raise the homography residual for reasons the correction cannot remove (the
epipolar residual is the one for a translating camera); the gyro residual judges the timing,
not the warped pixels.
"""

from __future__ import annotations

import math
from typing import Any

import cv2
import numpy as np
import torch
from scipy import ndimage, stats

from src.calibration.model import Timing, bearings, problem_from_rays, tau_from_shift
from src.calibration.tracks import TrackOptions, track_pair
from src.data.undistort import Undistortion
from src.formats.recording import Recording

__all__ = [
    "EPIPOLAR_THRESHOLD_PX",
    "RESOLUTION_PX",
    "QualityMeter",
    "epipolar_residual",
    "paired_summary",
]

RESOLUTION_PX = 1e-4
"""Differences inside +-this are no effect: a correction that changes nothing (readout 0) still
resamples the frames, which moves the tracks by ~1e-6 px."""

EPIPOLAR_THRESHOLD_PX = 1.0
"""Inlier threshold of the essential matrix fit (pixels of the camera's focal length)."""


def epipolar_residual(
    ray_a: np.ndarray,
    ray_b: np.ndarray,
    focal_px: float,
    threshold_px: float = EPIPOLAR_THRESHOLD_PX,
) -> float:
    """Median Sampson distance (pixels) of the inliers of one robust essential matrix relating
    the rays ``ray_a`` ``(n, 3)`` of points in one frame to the rays ``ray_b`` of the same points
    in the next (module docstring); NaN below 8 points or when no matrix is found.

    Args:
        ray_a, ray_b: the points' rays in each frame's own camera (any length, z > 0).
        focal_px: the focal length that turns normalised distances into pixels.
        threshold_px: the fit's inlier threshold (pixels).
    """
    ok = (ray_a[:, 2] > 1e-6) & (ray_b[:, 2] > 1e-6)
    ok &= np.isfinite(ray_a).all(1) & np.isfinite(ray_b).all(1)
    a, b = ray_a[ok, :2] / ray_a[ok, 2:], ray_b[ok, :2] / ray_b[ok, 2:]
    if len(a) < 8:
        return math.nan
    params = cv2.UsacParams()
    params.threshold, params.confidence, params.maxIterations = threshold_px / focal_px, 0.999, 2000
    params.score, params.sampler = cv2.SCORE_METHOD_MSAC, cv2.SAMPLING_UNIFORM
    params.loMethod, params.final_polisher = cv2.LOCAL_OPTIM_INNER_LO, cv2.LSQ_POLISHER
    params.final_polisher_iterations, params.randomGeneratorState = 10, 0
    E, inliers = cv2.findEssentialMat(a, b, np.eye(3), np.eye(3), None, None, params=params)
    if E is None or inliers is None or int(inliers.sum()) < 8:
        return math.nan
    E = E[:3]
    inl = inliers.reshape(-1) > 0
    ha = np.concatenate([a[inl], np.ones((int(inl.sum()), 1))], 1)
    hb = np.concatenate([b[inl], np.ones((int(inl.sum()), 1))], 1)
    Ea, Etb = ha @ E.T, hb @ E
    num = np.einsum("ij,ij->i", hb, Ea) ** 2
    den = Ea[:, 0] ** 2 + Ea[:, 1] ** 2 + Etb[:, 0] ** 2 + Etb[:, 1] ** 2
    return float(np.median(np.sqrt(num / np.maximum(den, 1e-300)))) * focal_px


def paired_summary(diff: np.ndarray, n_resamples: int = 2000, seed: int = 0) -> dict[str, Any]:
    """Median, IQR and a 95% bootstrap interval of the median of per-pair differences, and the
    verdict (module docstring)."""
    d = np.asarray(diff, dtype=np.float64)
    d = d[np.isfinite(d)]
    out: dict[str, Any] = {"pairs": len(d)}
    if len(d) < 3:
        out.update(median=None, iqr=None, ci95=None, verdict="within noise",
                   note=f"{len(d)} frame pairs: too few to tell")  # fmt: skip
        return out
    q1, med, q3 = np.percentile(d, [25, 50, 75])
    res = stats.bootstrap(
        (d,), np.median, confidence_level=0.95, n_resamples=n_resamples, method="percentile",
        random_state=np.random.default_rng(seed),
    )  # fmt: skip
    lo, hi = float(res.confidence_interval.low), float(res.confidence_interval.high)
    out.update(
        median=float(med),
        iqr=[float(q1), float(q3)],
        ci95=[lo, hi],
        verdict="measurable" if (lo > RESOLUTION_PX or hi < -RESOLUTION_PX) else "within noise",
    )
    return out


class QualityMeter:
    """Callback of ``src.inference.stream.correct_recording``: collects the per-pair numbers of
    the module docstring from consecutive corrected frames; :meth:`summary` condenses them.

    Args:
        rec: the recording (its camera's timing is the timing used).
        undist: the resampling of the correction (output camera, raw row of each pixel).
        stamp_row: the stamps' row the correction used.
        exposure_ms: of ``stamp_row=exposure_start`` when the recording lists none.
        tracker: tracker settings.
    """

    def __init__(
        self,
        rec: Recording,
        undist: Undistortion,
        stamp_row: str,
        exposure_ms: float | None = None,
        tracker: TrackOptions | None = None,
    ) -> None:
        self.rec, self.undist = rec, undist
        self.stamp_row, self.exposure_ms = stamp_row, exposure_ms
        self.tracker = tracker or TrackOptions()
        self.mask = undist.valid
        self.prev = None
        self.pairs: list[dict[str, Any]] = []
        cam = rec.camera
        sign = -1.0 if cam.readout_direction == "bottom_to_top" else 1.0
        s = sign * float(cam.row_delay_s)
        tau = tau_from_shift(cam.timeshift_cam_imu_s, s, rec, stamp_row, exposure_ms)
        M = np.asarray(cam.T_cam_imu, dtype=np.float64)[:3, :3]
        self.used = Timing(tau, s, np.zeros(3), M)
        # readout 0: the same camera-IMU offset, every row captured at the stamp's instant
        tau0 = tau_from_shift(cam.timeshift_cam_imu_s, 0.0, rec, stamp_row, exposure_ms)
        self.global_shutter = Timing(tau0, 0.0, np.zeros(3), M)
        k = undist.intrinsics
        self.k = k
        self.focal = float(0.5 * (k[0] + k[1]))
        self.raw_focal = float(0.5 * (cam.intrinsics[0] + cam.intrinsics[1]))

    def _in_output_camera(self, image: np.ndarray) -> bool:
        return tuple(image.shape[::-1]) == tuple(self.undist.size)

    def _rays(self, image: np.ndarray, xy: np.ndarray) -> np.ndarray:
        """Unit rays of pixels ``xy`` of ``image`` (output camera, or the raw camera)."""
        if not self._in_output_camera(image):
            return bearings(self.rec.camera, xy)
        k = self.k
        ray = np.stack([(xy[:, 0] - k[2]) / k[0], (xy[:, 1] - k[3]) / k[1], np.ones(len(xy))], 1)
        return ray / np.linalg.norm(ray, axis=1, keepdims=True)

    def _raw_rows(self, image: np.ndarray, xy: np.ndarray) -> np.ndarray:
        if not self._in_output_camera(image):
            return xy[:, 1].copy()
        return ndimage.map_coordinates(self.undist.raw_row, [xy[:, 1], xy[:, 0]], order=1)

    @staticmethod
    def _homography_residual(a: np.ndarray, b: np.ndarray) -> float:
        if len(a) < 8:
            return math.nan
        H, _ = cv2.findHomography(a, b, cv2.USAC_MAGSAC, 1.0)
        if H is None:
            return math.nan
        pa = np.concatenate([a, np.ones((len(a), 1))], 1) @ H.T
        pred = pa[:, :2] / pa[:, 2:3]
        return float(np.median(np.linalg.norm(pred - b, axis=1)))

    def __call__(self, frame) -> None:
        prev, self.prev = self.prev, frame
        if prev is None or frame.index != prev.index + 1:
            return
        mask_in = self.mask if self._in_output_camera(frame.rs) else None
        a_in, b_in = track_pair(prev.rs, frame.rs, self.tracker, mask_in)
        a_out, b_out = track_pair(prev.corrected, frame.corrected, self.tracker, self.mask)
        r_in_a, r_in_b = self._rays(frame.rs, a_in), self._rays(frame.rs, b_in)
        f_in = self.focal if mask_in is not None else self.raw_focal
        entry: dict[str, Any] = {
            "frames": [int(prev.index), int(frame.index)],
            "points_input": len(a_in),
            "points_corrected": len(a_out),
            "homography_residual_input_px": self._homography_residual(a_in, b_in),
            "homography_residual_corrected_px": self._homography_residual(a_out, b_out),
            "epipolar_residual_input_px": epipolar_residual(r_in_a, r_in_b, f_in),
            "epipolar_residual_corrected_px": epipolar_residual(
                self._rays(frame.corrected, a_out), self._rays(frame.corrected, b_out), self.focal
            ),
        }
        if len(a_in) >= 8:
            problem = problem_from_rays(
                self.rec, np.zeros(len(a_in), dtype=np.int64), r_in_a, r_in_b,
                self._raw_rows(frame.rs, a_in), self._raw_rows(frame.rs, b_in),
                np.array([[prev.index, frame.index]]), self.stamp_row, self.exposure_ms,
                focal_px=self.focal,
            )  # fmt: skip
            with torch.inference_mode():
                used = problem.residuals(self.used).norm(dim=-1)
                gs = problem.residuals(self.global_shutter).norm(dim=-1)
            entry["gyro_residual_px"] = float(used.median())
            entry["gyro_residual_readout0_px"] = float(gs.median())
        else:
            entry["gyro_residual_px"] = entry["gyro_residual_readout0_px"] = math.nan
        self.pairs.append(entry)

    def summary(self) -> dict[str, Any]:
        """The numbers for ``summary.json`` (module docstring)."""

        def col(key: str) -> np.ndarray:
            return np.array([p[key] for p in self.pairs], dtype=np.float64)

        def med(x: np.ndarray) -> float | None:
            x = x[np.isfinite(x)]
            return float(np.median(x)) if len(x) else None

        g_used, g0 = col("gyro_residual_px"), col("gyro_residual_readout0_px")
        h_in, h_out = col("homography_residual_input_px"), col("homography_residual_corrected_px")
        e_in, e_out = col("epipolar_residual_input_px"), col("epipolar_residual_corrected_px")
        return {
            "pairs": len(self.pairs),
            "gyro_residual_px": med(g_used),
            "gyro_residual_readout0_px": med(g0),
            "gyro_residual_gain": paired_summary(g0 - g_used),
            "homography_residual_input_px": med(h_in),
            "homography_residual_corrected_px": med(h_out),
            "homography_residual_gain": paired_summary(h_in - h_out),
            "epipolar_residual_input_px": med(e_in),
            "epipolar_residual_corrected_px": med(e_out),
            "epipolar_residual_gain": paired_summary(e_in - e_out),
            "timing_used": {
                "timeshift_cam_imu_s": float(self.rec.camera.timeshift_cam_imu_s),
                "row_delay_s": float(self.rec.camera.row_delay_s),
                "readout_direction": self.rec.camera.readout_direction,
            },
            "per_pair": self.pairs,
        }
