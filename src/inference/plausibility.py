"""``check=on`` of ``python -m src.correct``: does the gyroscope explain the image motion at all?

A cheap test before the run (issue 31, item 1), on by default: on the first few consecutive
frame pairs of the frames to correct (read in order: a video is decoded once, no seek), corners
are tracked (``src.calibration.tracks.track_pair``) and the calibration's residual
(``src.calibration.model.Problem.residuals``: the gyro's rotation between the capture times of a
point's two rows, at the stated axes ``T_cam_imu``, time shift, row delay and direction) is
compared with the residual of no rotation at all (the tracked motion itself).
When the camera moved enough to tell (the median tracked motion >= :data:`MIN_MOTION_PX`), the
gyro should remove at least half of it (median residual <= :data:`MAX_SHARE` x the motion). When
it does not, the likely causes are tested on the same points: the gyro's units (deg/s read as
rad/s or the reverse), the IMU's axes (another of the 48 signed permutations,
``src.calibration.model.axis_candidates``), the time shift (another offset within
+-:data:`SCAN_S`); one that fits (within the share and at most :data:`BETTER` x the stated
residual) refuses the run naming it. With none, the camera may be translating (the phone clip
of ``samples/``, filmed from a car, leaves parallax no rotation removes): the epipolar residual
(``Problem.residuals(model="epipolar")``, a translation direction per pair solved for) with the
gyro's rotation must be at most :data:`EPIPOLAR_SHARE` x the one without rotation, and the run
passes with a note; else it is refused (another recording's IMU, a stabilised video).
``check=off`` skips it. A recording without enough motion or texture passes
with a note in the log and ``summary.json``.
"""

from __future__ import annotations

import logging
import time
from dataclasses import replace
from typing import Any

import cv2
import numpy as np
import torch

from src.calibration.estimate import _signed
from src.calibration.model import Problem, Timing, axis_candidates, build_problem, tau_from_shift
from src.calibration.tracks import TrackOptions, track_pair
from src.data.images import ImageReadError
from src.formats.recording import Recording
from src.inference.options import CorrectError

log = logging.getLogger(__name__)

__all__ = [
    "BETTER",
    "EPIPOLAR_SHARE",
    "MAX_SHARE",
    "MIN_EPIPOLAR_PX",
    "MIN_MOTION_PX",
    "PAIRS",
    "TRACK_WIDTH",
    "PlausibilityError",
    "check_plausible",
]

PAIRS = 3  # frame pairs tracked
MIN_MOTION_PX = 2.0  # median tracked motion below which the check cannot tell (passes)
MAX_SHARE = 0.5  # the gyro's median residual must be at most this share of the motion
SCAN_S = 0.25  # the time shifts tried when the stated one fails (+- seconds)
# with a translation allowed, the gyro's epipolar residual must be at most this share of the
# residual without rotation (measured: the phone sample 0.08 at its timing, 0.55 at readout 0;
# another recording's IMU 1.3)
EPIPOLAR_SHARE = 0.8
MIN_EPIPOLAR_PX = 0.5  # epipolar residual without rotation below which the test cannot tell
BETTER = 0.7  # an alternative is a likely cause when its residual is at most this x the stated
_TRACK = TrackOptions(max_corners=100, win=15, levels=3)
TRACK_WIDTH = 640  # tracked on images of at most this many columns (:func:`_track`)


class PlausibilityError(CorrectError):
    """The gyroscope does not explain the image motion (module docstring)."""


def _pairs(n: int, count: int) -> list[int]:
    """First frames of the ``count`` consecutive pairs ``(i, i + 1)`` at the start of ``n``
    frames."""
    return list(range(min(count, n - 1)))


def _track(a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Corners of ``a`` tracked into ``b`` (raw pixels), on copies shrunk to at most
    :data:`TRACK_WIDTH` columns: the pyramid then follows the motion of a large image too, and
    costs the same at any size."""
    s = max(1, int(np.ceil(a.shape[1] / TRACK_WIDTH)))
    if s > 1:
        size = (a.shape[1] // s, a.shape[0] // s)
        a, b = (cv2.resize(x, size, interpolation=cv2.INTER_AREA) for x in (a, b))
    p, q = track_pair(a, b, _TRACK)
    return (p + 0.5) * s - 0.5, (q + 0.5) * s - 0.5  # pixel centres back in the raw image


def _median(r: torch.Tensor) -> float:
    return float(r.norm(dim=-1).median()) if len(r) else float("nan")


def check_plausible(
    rec: Recording, stamp_row: str, exposure_ms: float | None, frames: int
) -> dict[str, Any]:
    """Refuse a recording whose gyro does not explain its tracked image motion (module
    docstring); returns what was measured (for ``summary.json``).

    Args:
        rec: the opened recording (with its IMU and ``T_cam_imu``).
        stamp_row: the stamp convention of the run. exposure_ms: the run's ``exposure_ms``.
        frames: the frames the run corrects (the pairs are the first of them).

    Raises:
        PlausibilityError: naming what was measured, the likely causes and ``check=off``.
    """
    t0 = time.perf_counter()
    info: dict[str, Any] = {"pairs": 0, "points": 0}
    cam = rec.camera
    pairs, pa, xa, xb = [], [], [], []
    read: dict[int, np.ndarray | None] = {}

    def frame(i: int) -> np.ndarray | None:
        if i not in read:  # each frame decoded once, in order
            try:
                read[i] = rec.read_frame(i)
            except (ImageReadError, FileNotFoundError):
                read[i] = None  # the stream skips it with its reason
        return read[i]

    for i in _pairs(frames, PAIRS):
        a, b = frame(i), frame(i + 1)
        if a is None or b is None:
            continue
        p, q = _track(a, b)
        pa.append(np.full(len(p), len(pairs), dtype=np.int64))
        xa.append(p)
        xb.append(q)
        pairs.append((i, i + 1))
    pair = np.concatenate(pa) if pa else np.zeros(0, np.int64)
    info.update(pairs=len(pairs), points=len(pair))
    if len(pair) < 20:
        return _inconclusive(info, t0, f"{len(pair)} points tracked in {len(pairs)} frame pairs")
    prob = build_problem(rec, pair, np.concatenate(xa), np.concatenate(xb),
                         np.asarray(pairs, dtype=np.int64), stamp_row, exposure_ms)  # fmt: skip
    prob = _imu_window(prob, rec, pairs)
    s = _signed(cam.row_delay_s, cam.readout_direction)
    tau = tau_from_shift(cam.timeshift_cam_imu_s, s, rec, stamp_row, exposure_ms)
    M = np.asarray(cam.T_cam_imu, dtype=np.float64)[:3, :3]
    zero = np.zeros(3)

    def residual(tau_: float = tau, m: np.ndarray = M) -> float:
        return _median(prob.residuals(Timing(tau_, s, zero, m)))

    # no rotation: the residual is the tracked motion itself (f_b against f_a's tangent plane)
    motion = _median(prob.focal_px * torch.stack([(prob.f_b * prob.e1).sum(-1),
                                                  (prob.f_b * prob.e2).sum(-1)], -1))  # fmt: skip
    stated = residual()
    info.update(motion_px=motion, residual_px=stated, share=stated / motion)
    if motion < MIN_MOTION_PX:
        return _inconclusive(info, t0, f"the image moves {motion:.2f} px (median) between frames")
    if stated <= MAX_SHARE * motion:
        info["seconds"] = time.perf_counter() - t0
        log.info(
            f"check: the gyro explains the image motion ({len(pairs)} frame pairs, "
            f"{len(pair)} points: {motion:.1f} px -> {stated:.2f} px median; check=off skips it)"
        )
        return info
    cause = _causes(prob, tau, s, M, motion, stated, residual)
    if cause is None:  # nothing fits better: does the gyro fit once the camera may translate?

        def epipolar(m: np.ndarray) -> float:
            return float(prob.residuals(Timing(tau, s, zero, m), model="epipolar").abs().median())

        epi_stated, epi_none = epipolar(M), epipolar(0 * M)
        info.update(epipolar_residual_px=epi_stated, epipolar_no_rotation_px=epi_none)
        if epi_none < MIN_EPIPOLAR_PX or epi_stated <= EPIPOLAR_SHARE * epi_none:
            info["seconds"] = time.perf_counter() - t0
            info["note"] = (
                f"the gyro removes {1 - stated / motion:.0%} of the image motion ({motion:.1f} px "
                f"-> {stated:.2f} px median); allowing the camera to translate, the tracks leave "
                f"{epi_none:.2f} px without rotation and {epi_stated:.2f} px with the gyro's: "
                + ("the camera translates and turns too little to tell"
                   if epi_none < MIN_EPIPOLAR_PX else "a translating camera whose gyro fits")
            )  # fmt: skip
            log.info(f"check: {info['note']}; not refused (check=off skips it)")
            return info
        cause = (
            f"Allowing the camera to translate does not help either ({epi_none:.2f} px without "
            f"rotation, {epi_stated:.2f} px with the gyro's). "
            + _unexplained(prob, tau, s, M, motion)
        )
    raise PlausibilityError(
        f"{rec.root}: the gyro does not explain the image motion: on {len(pairs)} frame pairs "
        f"the tracked points move {motion:.1f} px (median) and the gyro's rotation at the stated "
        f"axes and timing leaves {stated:.1f} px (at most {MAX_SHARE:.0%} wanted). "
        f"{cause}; check=off runs anyway"
    )


def _imu_window(prob: Problem, rec: Recording, pairs: list[tuple[int, int]]) -> Problem:
    """The problem with the IMU samples around its pairs only (the integration is then cheap
    on a long recording)."""
    t = prob.imu_t.numpy()
    span = [prob.base_a.min().item() - SCAN_S - 0.2, prob.base_b.max().item() + SCAN_S + 0.2]
    lo, hi = np.searchsorted(t, span)
    lo, hi = max(0, lo - 1), min(len(t), hi + 1)
    return replace(prob, imu_t=prob.imu_t[lo:hi], imu_g=prob.imu_g[lo:hi])


def _causes(
    prob: Problem, tau: float, s: float, M: np.ndarray, motion: float, stated: float, residual
) -> str | None:
    """The likely causes of a gyro that leaves more than :data:`MAX_SHARE` of the motion, each
    tried on the same points (a fit: within the share and at most :data:`BETTER` x the stated
    residual); None when none fits."""
    fits = []

    def fits_better(r: float) -> bool:
        return r <= MAX_SHARE * motion and r <= BETTER * stated

    for name, scale in (("deg/s read as rad/s", np.pi / 180), ("rad/s read as deg/s", 180 / np.pi)):
        r = residual(m=M * scale)
        if fits_better(r):
            fits.append(f"the gyro's units: it fits when scaled as {name} ({r:.1f} px)")
    axes = [(residual(m=c), c) for c in axis_candidates()]
    r, best = min(axes, key=lambda x: x[0])
    if fits_better(r) and not np.allclose(best, np.round(M)):
        fits.append(f"the IMU axes: the axes {np.round(best).astype(int).tolist()} fit "
                    f"({r:.1f} px; imu_orientation= or T_cam_imu)")  # fmt: skip
    taus = tau + np.linspace(-SCAN_S, SCAN_S, 51)
    r, t_best = min((residual(tau_=t), t) for t in taus)
    if fits_better(r):
        fits.append(f"the time shift: {1e3 * (t_best - tau):+.0f} ms more fits ({r:.1f} px; "
                    "timing=estimate or timeshift_cam_imu=)")  # fmt: skip
    return "Likely cause: " + "; ".join(fits) if fits else None


def _unexplained(prob: Problem, tau: float, s: float, M: np.ndarray, motion: float) -> str:
    """What is left to suspect when no unit, axis order, time shift or translation fits."""
    gyro = _median(_gyro_motion(prob, tau, s, M))
    why = "another recording's IMU, a gyro log of another clip, or a video the camera stabilised"
    if gyro > 3 * motion:
        why = (f"a video the camera stabilised (the gyro turns the view {gyro:.0f} px, the image "
               f"moves {motion:.1f} px; allow_stabilized=true only with the raw frames), or "
               "another recording's IMU")  # fmt: skip
    return (f"No unit, axis order or time shift within +-{SCAN_S:g} s fits: likely {why}; or "
            "units the reader took wrongly")  # fmt: skip


def _gyro_motion(prob: Problem, tau: float, s: float, M: np.ndarray) -> torch.Tensor:
    """``(N, 2)`` how far the gyro alone moves each point (px): its predicted ray against the
    ray in the second frame."""
    p = prob.predicted(Timing(tau, s, np.zeros(3), M))
    d = p - prob.f_b
    return prob.focal_px * torch.stack([(d * prob.e1).sum(-1), (d * prob.e2).sum(-1)], -1)


def _inconclusive(info: dict[str, Any], t0: float, why: str) -> dict[str, Any]:
    info.update(seconds=time.perf_counter() - t0, inconclusive=why)
    log.info(f"check: cannot tell whether the gyro explains the image motion ({why}); not checked")
    return info
