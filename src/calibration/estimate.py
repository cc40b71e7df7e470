"""Estimate a recording's camera-IMU time offset, row delay and readout direction, gyro bias
and (when not given) the IMU-to-camera rotation from its images and gyroscope alone.

Stages (``docs/calibration.md`` describes the method and what it is based on):

1. **tracks**: corners tracked between consecutive frames (``src.calibration.tracks``), turned
   into unit rays by the camera model (``src.calibration.model.bearings``).
2. **coarse**: per frame pair the rotation that best explains its tracks (robust Kabsch), against
   the gyroscope's rotation between the two frames for every offset of a grid over
   ``offset_range_s`` (and, without ``T_cam_imu``, for each of the 48 signed axis permutations):
   the offset and axes whose gyro rotations match the image rotations best.
3. **row delay**: the point cost (``src.calibration.model``) over a grid of signed row delays
   from the frame interval bottom-to-top to the frame interval top-to-bottom.
4. **refine**: robust least squares (SciPy, Cauchy loss) of offset, signed row delay and bias
   from the best grid point, at most ``max_points_per_pair`` points per pair; with the axes
   estimated, a small rotation on top of the permutation only where the camera does not
   translate (refused otherwise, and beyond ``max_rotation_refinement_deg``); with
   translation, offset and row delay again on the epipolar cost.
5. **uncertainty**: a cluster-robust sandwich covariance (frame pairs as clusters) at the
   estimate (the offset's from the joint covariance with the row delay; an unrefined
   permutation's possible mounting error included), and the same refinement of offset and line
   delay in windows of ``window_s``: their spread, and with ``drift_min_span_s`` of recording a
   fitted clock drift.

Each unknown is reported with its uncertainty or refused with the reason (``refused``); a
recording that determines none of them (no motion, a gyroscope that does not match the images,
too few frames) raises :class:`CalibrationError`.
"""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import numpy as np
import torch
from scipy.optimize import least_squares

from src.calibration.model import (
    Problem,
    Timing,
    axis_candidates,
    build_problem,
    middle_row_lever,
    middle_row_s,
    shift_from_tau,
    small_rotation,
    tau_from_shift,
)
from src.calibration.tracks import TrackOptions, Tracks, track_frames
from src.data.row_poses import coverage_drops
from src.formats.recording import Recording
from src.formats.sensor import readout_time_s, row_delay_from_readout
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = [
    "CalibOptions",
    "Calibration",
    "CalibrationError",
    "calibrate_recording",
    "estimate_from_tracks",
    "stated_timing",
]


class CalibrationError(UserError):
    """The recording cannot determine its calibration; the message says which part and why."""


@dataclass(frozen=True)
class CalibOptions:
    """Settings of the estimation (``conf/calibrate.yaml`` documents each).

    Attributes:
        offset_range_s: the offset is searched in ``stated +- offset_range_s``.
        coarse_step_s: grid step of the coarse offset search.
        row_delay_steps: grid points of the signed row delay search.
        estimate_row_delay: estimate the row delay and direction (else the stated ones).
        estimate_bias: estimate the gyro bias (else 0).
        estimate_rotation: ``auto`` (only without ``T_cam_imu``), ``true`` (search the 48 axis
            permutations and refine) or ``false`` (use ``T_cam_imu``; refused without it).
        frames: at most this many frames (evenly spread blocks; None = all).
        first_frame: the first frame used.
        window_s: length of the windows of the per-window estimates.
        min_window_pairs: fewest frame pairs of a window.
        drift_min_span_s: a drift is fitted when the windows span at least this long.
        min_pairs: fewest usable frame pairs.
        min_points: fewest tracked points of a usable pair.
        min_motion_px: fewest pixels of image rotation per frame (median) to calibrate at all.
        min_explained: least share of the image rotation the gyroscope must explain.
        loss_scale_px: scale of the Cauchy loss (pixels).
        max_offset_sigma_s: an offset less certain than this is refused.
        max_row_delay_rel_sigma: a row delay whose uncertainty exceeds this share of it is
            refused.
        max_bias_sigma: a bias less certain than this (rad/s, any axis) is refused.
        max_rotation_sigma_rad: a refinement of the axis permutation less certain than this is
            refused (the permutation is then used as it is).
        max_rotation_refinement_deg: a refinement further than this from the axis permutation
            is refused (the permutation is then used as it is).
        max_points_per_pair: at most this many tracked points of each frame pair are used
            (evenly thinned; None: all).
        jackknife_blocks: the refinement is repeated with each of this many blocks of
            consecutive frame pairs left out; their spread enters the uncertainty (0: not).
        min_cost_depth: an offset whose cost curve dips less than this share below its median
            (or with a second minimum this close) is refused.
        model: ``rotation``, ``epipolar`` or ``auto`` (epipolar when its median residual is
            below ``translation_ratio`` times the rotation cost's: the camera translates).
        translation_ratio: see ``model``.
        stamp_row: the stamps' row (None: the recording's).
        exposure_ms: exposure for ``stamp_row=exposure_start`` when the recording lists none.
        tracker: :class:`~src.calibration.tracks.TrackOptions`.
    """

    offset_range_s: float = 0.1
    coarse_step_s: float = 0.001
    row_delay_steps: int = 41
    estimate_row_delay: bool = True
    estimate_bias: bool = True
    estimate_rotation: str = "auto"
    frames: int | None = None
    first_frame: int = 0
    window_s: float = 3.0
    min_window_pairs: int = 8
    drift_min_span_s: float = 10.0
    min_pairs: int = 5
    min_points: int = 15
    min_motion_px: float = 0.5
    min_explained: float = 0.5
    loss_scale_px: float = 1.0
    max_offset_sigma_s: float = 0.025
    max_row_delay_rel_sigma: float = 0.15
    max_bias_sigma: float = 0.01
    max_rotation_sigma_rad: float = 0.02
    max_rotation_refinement_deg: float = 2.0
    max_points_per_pair: int | None = 100
    jackknife_blocks: int = 4
    min_cost_depth: float = 0.02
    model: str = "auto"
    translation_ratio: float = 0.6
    stamp_row: str | None = None
    exposure_ms: float | None = None
    tracker: TrackOptions = field(default_factory=TrackOptions)

    def validate(self) -> None:
        if not (self.offset_range_s > 0 and math.isfinite(self.offset_range_s)):
            raise CalibrationError(f"offset_range_s must be > 0 s, got {self.offset_range_s}")
        if not (0 < self.coarse_step_s <= self.offset_range_s):
            raise CalibrationError(
                f"coarse_step_s must be in (0, offset_range_s], got {self.coarse_step_s}"
            )
        if self.estimate_rotation not in ("auto", "true", "false"):
            raise CalibrationError(
                f"estimate_rotation must be auto, true or false, got {self.estimate_rotation!r}"
            )
        if self.model not in ("auto", "rotation", "epipolar"):
            raise CalibrationError(f"model must be auto, rotation or epipolar, got {self.model!r}")
        if int(self.row_delay_steps) < 3:
            raise CalibrationError("row_delay_steps must be >= 3")
        if int(self.jackknife_blocks) == 1 or int(self.jackknife_blocks) < 0:
            raise CalibrationError(
                f"jackknife_blocks must be 0 (off) or >= 2, got {self.jackknife_blocks}"
            )
        if self.frames is not None and int(self.frames) < 2:
            raise CalibrationError(f"frames must be >= 2 or null, got {self.frames}")


@dataclass
class Calibration:
    """The estimate (see :meth:`to_json` for the file's keys).

    Attributes:
        timeshift_cam_imu_s: ``t_imu = t_cam + shift`` (s) or None (refused).
        row_delay_s: seconds between rows, or None.
        readout_direction: ``top_to_bottom`` / ``bottom_to_top`` or None.
        gyro_bias_rad_s: ``(3,)`` (IMU frame) or None.
        drift_ppm: clock drift (IMU clock runs ``1 + drift`` as fast) or None.
        R_cam_imu: ``(3, 3)`` the rotation used (estimated or given).
        rotation_estimated: whether ``R_cam_imu`` was estimated.
        uncertainty: one standard deviation per key (None where refused).
        refused: key -> why the data cannot determine it.
        windows: per-window estimates.
        cost_at_estimate, cost_at_stated: mean robust cost (px^2 units, module docstring of
            ``src.calibration.model``) at the estimate and at the recording's calibration.
        curves: ``offset`` and ``row_delay`` cost profiles for the figure.
        stats: counts and diagnostics (frames, pairs, points, motion, explained share...).
    """

    timeshift_cam_imu_s: float | None
    row_delay_s: float | None
    readout_direction: str | None
    gyro_bias_rad_s: list[float] | None
    drift_ppm: float | None
    R_cam_imu: np.ndarray
    rotation_estimated: bool
    uncertainty: dict[str, Any]
    refused: dict[str, str]
    windows: list[dict[str, Any]]
    cost_at_estimate: float
    cost_at_stated: float | None
    curves: dict[str, dict[str, list[float]]]
    stats: dict[str, Any]
    stated: dict[str, Any]
    options: dict[str, Any]

    def to_json(self) -> dict[str, Any]:
        """The content of ``calibration.json``."""
        return {
            "timeshift_cam_imu_s": self.timeshift_cam_imu_s,
            "row_delay_s": self.row_delay_s,
            "readout_s": None
            if self.row_delay_s is None
            else readout_time_s(self.row_delay_s, self.stats["rows"]),
            "readout_direction": self.readout_direction,
            "gyro_bias_rad_s": self.gyro_bias_rad_s,
            "drift_ppm": self.drift_ppm,
            "R_cam_imu": np.asarray(self.R_cam_imu).tolist(),
            "rotation_estimated": self.rotation_estimated,
            "uncertainty": {
                **self.uncertainty,
                "readout_s": None
                if self.uncertainty.get("row_delay_s") is None
                else readout_time_s(self.uncertainty["row_delay_s"], self.stats["rows"]),
            },
            "refused": self.refused,
            "windows": self.windows,
            "cost_at_estimate": self.cost_at_estimate,
            "cost_at_stated": self.cost_at_stated,
            "stated": self.stated,
            "stats": self.stats,
            "curves": self.curves,
            "options": self.options,
        }


# ---- costs ------------------------------------------------------------------------------------
def _rho(r: torch.Tensor, scale: float) -> torch.Tensor:
    """Cauchy cost ``scale^2 log(1 + (r / scale)^2)`` of each residual component."""
    return scale**2 * torch.log1p((r / scale) ** 2)


@dataclass
class Cost:
    """One cost of the estimation: the residual model (``rotation`` or ``epipolar``,
    :meth:`src.calibration.model.Problem.residuals`), the Cauchy scale (px) and, for
    ``epipolar``, the reference translation directions ``(P, 3)`` that fix their signs."""

    model: str
    scale: float
    t_ref: torch.Tensor | None = None

    def residuals(self, problem: Problem, timing: Timing) -> torch.Tensor:
        return problem.residuals(timing, self.model, self.t_ref)

    def mean(self, problem: Problem, timing: Timing) -> float:
        """Mean Cauchy cost per point (summed over its residual components)."""
        return float(_rho(self.residuals(problem, timing), self.scale).sum(-1).mean())

    def subset(self, pairs: np.ndarray) -> Cost:
        t = None if self.t_ref is None else self.t_ref[torch.from_numpy(np.asarray(pairs))]
        return Cost(self.model, self.scale, t)


def epipolar_cost(problem: Problem, timing: Timing, scale: float) -> Cost:
    """The epipolar :class:`Cost` whose translation directions' signs are those solved at
    ``timing``."""
    return Cost("epipolar", scale, problem.translations(problem.predicted(timing)))


def stated_timing(rec: Recording, stamp_row: str, exposure_ms=None) -> dict[str, Any]:
    """The recording's own calibration (what it came with): shift, row delay, direction,
    rotation (None where it states none)."""
    cam = rec.camera
    return {
        "timeshift_cam_imu_s": float(cam.timeshift_cam_imu_s),
        "row_delay_s": cam.row_delay_s,
        "readout_direction": getattr(cam, "readout_direction", "top_to_bottom"),
        "row_delay_source": cam.row_delay_source if cam.row_delay_s is not None else None,
        "R_cam_imu": None if cam.T_cam_imu is None else np.asarray(cam.T_cam_imu)[:3, :3].tolist(),
        "stamp_row": stamp_row,
    }


def _signed(row_delay: float | None, direction: str | None) -> float:
    if row_delay is None:
        return 0.0
    return float(row_delay) if direction != "bottom_to_top" else -float(row_delay)


# ---- the parameter vector of the refinement ---------------------------------------------------
# units: tau ms, s us per row, bias mrad/s, rotation mrad
_UNITS = {"tau": 1e-3, "s": 1e-6, "bias": 1e-3, "rot": 1e-3}


@dataclass
class _Layout:
    row_delay: bool
    bias: bool
    rot: bool

    def names(self) -> list[str]:
        out = ["tau"]
        if self.row_delay:
            out.append("s")
        if self.bias:
            out += ["bias_x", "bias_y", "bias_z"]
        if self.rot:
            out += ["rot_x", "rot_y", "rot_z"]
        return out

    def pack(self, t: Timing, M0: np.ndarray) -> np.ndarray:
        x = [t.tau / _UNITS["tau"]]
        if self.row_delay:
            x.append(t.s / _UNITS["s"])
        if self.bias:
            x += list(np.asarray(t.bias) / _UNITS["bias"])
        if self.rot:
            x += [0.0, 0.0, 0.0]
        return np.asarray(x, dtype=np.float64)

    def unpack(self, x: np.ndarray, base: Timing, M0: np.ndarray) -> Timing:
        i = 0
        tau = x[i] * _UNITS["tau"]
        i += 1
        s = base.s
        if self.row_delay:
            s = x[i] * _UNITS["s"]
            i += 1
        bias = base.bias
        if self.bias:
            bias = x[i : i + 3] * _UNITS["bias"]
            i += 3
        M = base.M
        if self.rot:
            M = M0 @ small_rotation(x[i : i + 3] * _UNITS["rot"])
        return Timing(float(tau), float(s), np.asarray(bias, dtype=np.float64), M)


def _refine(
    problem: Problem,
    start: Timing,
    layout: _Layout,
    cost: Cost,
    s_max: float,
    tau_bounds: tuple[float, float],
    max_nfev: int = 40,
) -> tuple[Timing, Any]:
    M0 = start.M
    x0 = layout.pack(start, M0)
    lo = np.full(len(x0), -np.inf)
    hi = np.full(len(x0), np.inf)
    lo[0], hi[0] = tau_bounds[0] / _UNITS["tau"], tau_bounds[1] / _UNITS["tau"]
    if layout.row_delay:
        lo[1], hi[1] = -s_max / _UNITS["s"], s_max / _UNITS["s"]
    fin = np.isfinite(lo) & np.isfinite(hi)
    pad = 1e-9 * (hi[fin] - lo[fin])
    x0[fin] = np.clip(x0[fin], lo[fin] + pad, hi[fin] - pad)

    def fun(x: np.ndarray) -> np.ndarray:
        return cost.residuals(problem, layout.unpack(x, start, M0)).reshape(-1).numpy()

    res = least_squares(
        fun, x0, bounds=(lo, hi), loss="cauchy", f_scale=cost.scale, max_nfev=max_nfev,
        x_scale=1.0, diff_step=1e-4, ftol=1e-6, xtol=1e-6,
    )  # fmt: skip
    return layout.unpack(res.x, start, M0), res


def _sandwich(
    problem: Problem, timing: Timing, layout: _Layout, cost: Cost,
    fixed_rot_sigma: float | None = None,
) -> tuple[np.ndarray, np.ndarray]:  # fmt: skip
    """Cluster-robust covariance ``(p, p)`` of the packed parameters (frame pairs as clusters) and
    their standard deviations in SI units, from a central-difference Jacobian.

    ``fixed_rot_sigma`` (rad, per axis; ``layout`` without the rotation): the IMU rotation is
    held at ``timing.M`` although it may be off by that much; what such an error does to the
    other parameters (``G = B_pp^-1 B_pr``, the bread's blocks: the shift of their optimum per
    unit of rotation) is added, ``G (sigma^2 I) G^T``."""
    M0 = timing.M
    full = replace(layout, rot=True) if fixed_rot_sigma is not None else layout
    x0 = full.pack(timing, M0)
    steps = np.full(len(x0), 1e-3)

    def fun(x: np.ndarray) -> np.ndarray:
        return cost.residuals(problem, full.unpack(x, timing, M0)).numpy()  # (N, k)

    r0 = fun(x0)
    J = np.zeros((*r0.shape, len(x0)))
    for j in range(len(x0)):
        d = np.zeros_like(x0)
        d[j] = steps[j]
        J[..., j] = (fun(x0 + d) - fun(x0 - d)) / (2 * steps[j])
    z = (r0 / cost.scale) ** 2
    w = 1.0 / (1.0 + z)  # rho'(z) of the Cauchy loss: IRLS weights
    Jf = J.reshape(-1, len(x0))
    wf = w.reshape(-1)
    bread_full = (Jf * wf[:, None]).T @ Jf
    n = len(layout.names())
    bread = bread_full[:n, :n]
    score = (w[..., None] * r0[..., None] * J[..., :n]).sum(1)  # (N, p)
    pair = problem.pair.numpy()
    clusters = np.zeros((problem.n_pairs, n))
    np.add.at(clusters, pair, score)
    meat = clusters.T @ clusters
    try:
        inv = np.linalg.inv(bread)
    except np.linalg.LinAlgError:
        inv = np.linalg.pinv(bread)
    g = problem.n_pairs
    cov = inv @ meat @ inv * (g / max(g - 1, 1))
    if fixed_rot_sigma is not None:
        G = inv @ bread_full[:n, n:]
        cov = cov + (fixed_rot_sigma / _UNITS["rot"]) ** 2 * (G @ G.T)
    units = np.array([_UNITS[k.split("_")[0]] for k in layout.names()])
    sd = np.sqrt(np.clip(np.diag(cov), 0, None)) * units
    return cov, sd


def _jackknife(
    problem: Problem, est: Timing, layout: _Layout, cost: Cost, s_max: float,
    tau_bounds: tuple[float, float], blocks: int, shift_of: Callable[[Timing], float],
    max_nfev: int = 20,
) -> dict[str, Any]:  # fmt: skip
    """Delete-one-block jackknife of the refinement (Quenouille-Tukey; blocks of consecutive
    frame pairs as in Kuensch's block jackknife, Annals of Statistics 1989): the pairs cut into
    ``blocks`` runs, each left out once and the rest refined from ``est``. Returns the one-sigma
    ``sqrt((B - 1) / B * sum_b (x_b - mean)^2)`` of the shift (``shift_of`` a timing) and of
    the signed row delay, and the leave-one-out values."""
    n = problem.n_pairs
    edges = np.linspace(0, n, int(blocks) + 1).round().astype(int)
    shifts, signed = [], []
    for b in range(int(blocks)):
        keep = np.r_[0 : edges[b], edges[b + 1] : n]
        t_b, _ = _refine(problem.subset(keep), est, layout, cost.subset(keep), s_max, tau_bounds,
                         max_nfev=max_nfev)  # fmt: skip
        shifts.append(shift_of(t_b))
        signed.append(t_b.s)
    k = (blocks - 1) / blocks
    sh, ss = np.array(shifts), np.array(signed)
    return {
        "blocks": int(blocks),
        "timeshift_s": float(math.sqrt(k * ((sh - sh.mean()) ** 2).sum())),
        "signed_row_delay_s": float(math.sqrt(k * ((ss - ss.mean()) ** 2).sum())),
        "timeshift_leave_one_out_s": sh.tolist(),
        "signed_row_delay_leave_one_out_s": ss.tolist(),
    }


def _shift_sigma(cov: np.ndarray, layout: _Layout, s: float, c_eff: float) -> float:
    """One sigma (s) of ``shift = tau - |s| c_eff (+ const)`` from the packed covariance
    ``cov`` of :func:`_sandwich` (tau in ms, s in us per row), their correlation included."""
    grad = np.zeros(len(cov))
    grad[0] = _UNITS["tau"]
    if layout.row_delay:
        grad[1] = -math.copysign(1.0, s) * c_eff * _UNITS["s"]
    return float(math.sqrt(max(float(grad @ cov @ grad), 0.0)))


def _angle(R: np.ndarray) -> float:
    """Rotation angle (rad) of ``R``."""
    return float(np.arccos(np.clip((np.trace(R) - 1.0) / 2.0, -1.0, 1.0)))


def _refinement_refused(
    problem: Problem, est: Timing, layout: _Layout, cost: Cost, perm: np.ndarray,
    opts: CalibOptions, stats: dict[str, Any],
) -> str:  # fmt: skip
    """Why the small rotation refined on top of the axis permutation ``perm`` (``est.M``) is not
    determined ('' when it is): it moved further than ``max_rotation_refinement_deg`` from the
    permutation, or it is less certain than ``max_rotation_sigma_rad``."""
    _, sd = _sandwich(problem, est, layout, cost)
    sig = dict(zip(layout.names(), sd, strict=True))
    sig_rot = max(float(sig[f"rot_{a}"]) for a in "xyz")
    angle = _angle(perm.T @ est.M)
    stats.update(rotation_refinement_sigma_rad=sig_rot, rotation_refinement_rad=angle)
    if np.degrees(angle) > opts.max_rotation_refinement_deg:
        return (
            f"the refinement moved {np.degrees(angle):.2f} deg from the axis permutation, more "
            f"than max_rotation_refinement_deg={opts.max_rotation_refinement_deg:g} (an IMU is "
            "mounted along the camera's axes to a degree or two): the cost trades it for "
            "something the model lacks"
        )
    if sig_rot > opts.max_rotation_sigma_rad:
        return (
            f"the refinement of the axis permutation is undetermined ({sig_rot:.3f} rad > "
            f"max_rotation_sigma_rad={opts.max_rotation_sigma_rad:g})"
        )
    return ""


# ---- stages -----------------------------------------------------------------------------------
def _thin(tracks: Tracks, most: int | None) -> Tracks:
    """At most ``most`` points of every pair, evenly spread over its list (the tracker lists a
    pair's corners strongest first; the points of a pair are contiguous)."""
    if most is None or len(tracks) == 0:
        return tracks
    counts = tracks.counts()
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    n = counts[tracks.pair]
    rank = np.arange(len(tracks)) - first[tracks.pair]
    keep = (n <= most) | ((rank + 1) * most // n > rank * most // n)
    return Tracks(tracks.pair[keep], tracks.xy_a[keep], tracks.xy_b[keep], tracks.pairs)


def _select_frames(rec: Recording, opts: CalibOptions) -> list[int]:
    n = len(rec)
    idx = list(range(int(opts.first_frame), n))
    if opts.frames is not None and len(idx) > int(opts.frames):
        idx = idx[: int(opts.frames)]
    return idx


def _coarse(
    problem: Problem,
    taus: np.ndarray,
    candidates: np.ndarray,
    scale: float,
    min_px: float = 0.0,
    pick: int | None = None,
) -> dict[str, Any]:
    """Coarse offset (and axes) search on per-pair rotations (module stage 2), over the pairs
    whose gyro rotation reaches ``min_px`` at some offset of the grid (the others carry no
    information about the offset, only noise). ``pick``: the candidate to use (the others'
    costs are still computed, ``per_candidate``); None: the best."""
    vis, med, count = problem.visual_rotations()
    f = problem.focal_px
    zero = np.zeros(3)
    rot_pos = problem.pair_rotations(taus, problem.camera_rates(zero, np.eye(3)))  # (T, P, 3)
    rot_neg = None
    costs = np.zeros((len(candidates), len(taus)))
    finite = torch.isfinite(med)
    good = finite & ((f * rot_pos.norm(dim=-1)).amax(0) >= min_px)
    if int(good.sum()) < 3:
        good = finite
    for c, M in enumerate(candidates):
        m = torch.as_tensor(M)
        if np.linalg.det(M) > 0:
            pred = rot_pos @ m.T
        else:
            if rot_neg is None:
                rot_neg = problem.pair_rotations(taus, problem.camera_rates(zero, -np.eye(3)))
            pred = -(rot_neg @ m.T)
        err = f * (pred - vis[None]).norm(dim=-1)  # (T, P)
        costs[c] = (_rho(err[:, good], scale)).mean(-1).numpy()
    if pick is None:
        best = np.unravel_index(np.argmin(costs), costs.shape)
        c_best, t_best = int(best[0]), int(best[1])
    else:  # the axes are given: only the offset is searched (the others are compared)
        c_best, t_best = int(pick), int(np.argmin(costs[pick]))
    # the gyro rotation at the best offset and how much of the image rotation it explains
    M = candidates[c_best]
    if np.linalg.det(M) > 0:
        pred = rot_pos[t_best] @ torch.as_tensor(M).T
    else:
        pred = -(rot_neg[t_best] @ torch.as_tensor(M).T)
    vis_px = f * vis.norm(dim=-1)
    err_px = f * (pred - vis).norm(dim=-1)
    gyro_px = f * pred.norm(dim=-1)
    explained = 1.0 - float(
        (err_px[finite] ** 2).sum() / max(float((vis_px[finite] ** 2).sum()), 1e-12)
    )
    per_cand = costs.min(axis=1)
    order = np.argsort(per_cand)
    return {
        "tau": float(taus[t_best]),
        "M": M,
        "candidate": c_best,
        "curve": costs[c_best],
        "second_candidate_cost": float(per_cand[order[1]]) if len(order) > 1 else None,
        "best_cost": float(per_cand[order[0]]),
        "per_candidate": per_cand,
        "visual_px": vis_px.numpy(),
        "gyro_px": gyro_px.numpy(),
        "pair_error_px": err_px.numpy(),
        "explained": explained,
        "pair_median_px": med.numpy(),
        "pair_points": count.numpy(),
        "informative_pairs": int(good.sum()),
    }


def _axes_report(
    coarse: dict[str, Any], candidates: np.ndarray, estimated: bool, cam, stats: dict[str, Any]
) -> None:
    """Log the IMU axes as ``imu_orientation=`` letters (``src.formats.imu_orientation``) and,
    where they are given, warn when another permutation explains the motion clearly better
    (its coarse cost below ``1 / 1.25`` of theirs)."""
    from src.formats.imu_orientation import orientation_string

    M = coarse["M"]
    mirror = " (a reflection: a left-handed IMU)" if np.linalg.det(M) < 0 else ""
    stats["imu_orientation"] = orientation_string(M)
    if estimated:
        log.info(f"IMU axes found: imu_orientation={stats['imu_orientation']}{mirror}")
        return
    costs = coarse["per_candidate"]
    other = 1 + int(np.argmin(costs[1:]))
    best = orientation_string(candidates[other])
    stats["imu_orientation_best"] = best
    if best != stats["imu_orientation"] and costs[0] > 1.25 * costs[other]:
        log.warning(
            f"the stated IMU axes (imu_orientation={stats['imu_orientation']}, T_cam_imu of "
            f"{cam.source}) explain the tracked motion worse than imu_orientation={best} "
            f"(coarse cost {costs[0]:.3g} vs {costs[other]:.3g}): check the orientation, or "
            "calibrate with estimate_rotation=true"
        )
    else:
        log.info(f"IMU axes: the stated imu_orientation={stats['imu_orientation']} agrees with "
                 "the data")  # fmt: skip


def _flatness(curve: np.ndarray) -> float:
    """Relative depth of the curve's minimum: ``(median - min) / median``."""
    med = float(np.median(curve))
    return (med - float(curve.min())) / med if med > 0 else 0.0


def _competing_minimum(taus: np.ndarray, curve: np.ndarray, width_s: float) -> float | None:
    """The lowest local minimum of ``curve`` farther than ``width_s`` from the global one, as
    its relative excess over the global minimum (None: there is none)."""
    i0 = int(np.argmin(curve))
    loc = [
        i
        for i in range(1, len(curve) - 1)
        if curve[i] <= curve[i - 1]
        and curve[i] <= curve[i + 1]
        and abs(taus[i] - taus[i0]) > width_s
    ]
    if not loc:
        return None
    c2 = min(curve[i] for i in loc)
    return float((c2 - curve[i0]) / max(curve[i0], 1e-12))


@dataclass
class _Run:
    """What the stages of :func:`estimate_from_tracks` share: the recording and its settings,
    the problem, the search ranges, and the statistics and refusals they collect."""

    rec: Recording
    opts: CalibOptions
    stamp_row: str
    stated: dict[str, Any]
    stats: dict[str, Any]
    problem: Problem
    want_rot: bool
    refused: dict[str, str] = field(default_factory=dict)

    @property
    def rows(self) -> int:
        return self.rec.camera.resolution[1]

    @property
    def scale(self) -> float:
        return float(self.opts.loss_scale_px)

    @property
    def s_max(self) -> float:
        """The largest row delay: the readout as long as the frame interval."""
        dt = self.problem.frame_dt
        return row_delay_from_readout(dt, self.rows) if dt > 0 else 0.0

    @property
    def stated_s(self) -> float:
        return _signed(self.stated["row_delay_s"], self.stated["readout_direction"])

    def shift(self, t: Timing) -> float:
        return shift_from_tau(t.tau, t.s, self.rec, self.stamp_row, self.opts.exposure_ms)


def estimate_from_tracks(
    rec: Recording,
    tracks: Tracks,
    opts: CalibOptions,
    progress: Callable[[str], None] | None = None,
) -> Calibration:
    """Stages 2-5 of the module docstring on tracked raw pixels of ``rec``.

    Raises:
        CalibrationError: the recording determines nothing (the message says why).
    """
    note = progress or (lambda stage: None)
    run = _prepare(rec, tracks, opts)
    note("coarse")
    coarse, taus = _coarse_stage(run)
    note("row_delay")
    start, s_grid, grid_cost = _row_delay_stage(run, coarse)
    note("refine")
    tau_bounds = (float(taus[0]), float(taus[-1]))
    fit = _refine_stage(run, coarse, start, s_grid, grid_cost, tau_bounds)
    note("uncertainty")
    est, cost = fit["est"], fit["cost"]
    cost_est = cost.mean(run.problem, est)
    shift = run.shift(est)
    curves, at0 = _curves(run, est, cost, shift, fit["sig_shift"], taus, coarse, s_grid,
                          grid_cost)  # fmt: skip
    note("windows")
    extra = run.stats.get("model_discrepancy", {})
    windows = _windows(
        rec, run.problem, est, cost, run.s_max, tau_bounds, opts, run.stamp_row,
        (extra.get("timeshift_s", 0.0), extra.get("signed_row_delay_s", 0.0)),
    )  # fmt: skip
    uncertainty = _offset_determined(run, fit["sig_shift"], taus, coarse)
    ld, direction, bias = _parts_determined(run, fit, uncertainty, at0, cost_est)
    drift, sig_drift, why = _drift(windows, opts)
    uncertainty["drift_ppm"] = sig_drift
    if drift is None:
        run.refused["drift_ppm"] = why
    # the stated calibration's cost
    cam = rec.camera
    cost_stated = None
    if run.stated["row_delay_s"] is not None and cam.T_cam_imu is not None:
        tau_stated = tau_from_shift(run.stated["timeshift_cam_imu_s"], run.stated_s, rec,
                                    run.stamp_row, opts.exposure_ms)  # fmt: skip
        st = Timing(tau_stated, run.stated_s, np.zeros(3), np.asarray(cam.T_cam_imu)[:3, :3])
        cost_stated = cost.mean(run.problem, st)
    run.stats.update(
        optimizer={"nfev": int(fit["res"].nfev), "status": int(fit["res"].status)},
        axes_candidate=int(coarse["candidate"]) if run.want_rot else None,
        bias_from=f"{cost.model} cost",
    )
    return Calibration(
        timeshift_cam_imu_s=shift, row_delay_s=None if ld is None else float(ld),
        readout_direction=direction, gyro_bias_rad_s=bias, drift_ppm=drift, R_cam_imu=est.M,
        rotation_estimated=run.want_rot, uncertainty=uncertainty, refused=run.refused,
        windows=windows, cost_at_estimate=cost_est, cost_at_stated=cost_stated, curves=curves,
        stats=run.stats, stated=run.stated, options=asdict(opts),
    )  # fmt: skip


def _prepare(rec: Recording, tracks: Tracks, opts: CalibOptions) -> _Run:
    """The usable pairs' points (thinned) as a :class:`Problem`, the counts, and which IMU
    rotation is wanted (refused: too few usable pairs, no rotation given and none wanted)."""
    stamp_row = opts.stamp_row or rec.stamp_row
    cam = rec.camera
    counts = tracks.counts()
    usable = np.nonzero(counts >= opts.min_points)[0]
    stats: dict[str, Any] = {
        "frames": len(np.unique(tracks.pairs)) if len(tracks.pairs) else 0,
        "pairs_tracked": len(tracks.pairs),
        "pairs_used": len(usable),
        "points": int(counts[usable].sum()) if len(usable) else 0,
        "median_points_per_pair": float(np.median(counts)) if len(counts) else 0.0,
        "rows": int(cam.resolution[1]),
    }
    if len(usable) < opts.min_pairs:
        raise CalibrationError(
            f"{rec.root}: only {len(usable)} frame pairs with >= {opts.min_points} tracked "
            f"features ({len(tracks.pairs)} pairs tracked, median "
            f"{stats['median_points_per_pair']:.0f} features each); the calibration needs at "
            f"least {opts.min_pairs} (more frames, or a textured scene)"
        )
    tracks = _thin(tracks.subset(usable), opts.max_points_per_pair)
    stats["points_used"] = len(tracks)
    problem = build_problem(
        rec, tracks.pair, tracks.xy_a, tracks.xy_b, tracks.pairs, stamp_row, opts.exposure_ms
    )
    # which rotation: given, or searched among the axis permutations
    want_rot = opts.estimate_rotation == "true" or (
        opts.estimate_rotation == "auto" and cam.T_cam_imu is None
    )
    if not want_rot and cam.T_cam_imu is None:
        raise CalibrationError(
            f"{cam.source}: no T_cam_imu and estimate_rotation=false; give the camera-IMU "
            "rotation or let the calibration estimate it (estimate_rotation=auto)"
        )
    stated = stated_timing(rec, stamp_row, opts.exposure_ms)
    return _Run(rec, opts, stamp_row, stated, stats, problem, want_rot)


def _coarse_stage(run: _Run) -> tuple[dict[str, Any], np.ndarray]:
    """Stage 2 (module docstring) over the offsets ``taus`` it returns (``run.problem`` cropped
    to the gyroscope samples they reach); refuses a recording without motion, whose gyroscope
    does not explain the images, or whose offset lies at the edge of the search."""
    rec, opts, stats, stated = run.rec, run.opts, run.stats, run.stated
    cam = rec.camera
    # the 48 signed axis permutations; the given axes (first) compared with them
    candidates = axis_candidates()
    if not run.want_rot:
        candidates = np.concatenate([np.asarray(cam.T_cam_imu)[None, :3, :3], candidates])
    tau_stated = tau_from_shift(stated["timeshift_cam_imu_s"], run.stated_s, rec, run.stamp_row,
                                opts.exposure_ms)  # fmt: skip
    half_readout = middle_row_s("first", abs(run.s_max), run.rows)
    lo = tau_stated - opts.offset_range_s - half_readout
    hi = tau_stated + opts.offset_range_s + half_readout
    taus = np.arange(lo, hi + 0.5 * opts.coarse_step_s, opts.coarse_step_s)
    # only the gyroscope samples any hypothesis can reach (integrating a long log is most of a
    # cost evaluation otherwise)
    frame_dt = run.problem.frame_dt
    run.problem = run.problem.crop_imu(lo - half_readout - frame_dt, hi + half_readout + frame_dt)
    coarse = _coarse(run.problem, taus, candidates, run.scale, opts.min_motion_px,
                     pick=None if run.want_rot else 0)  # fmt: skip
    _axes_report(coarse, candidates, run.want_rot, cam, stats)
    moving_image = int((coarse["visual_px"] >= opts.min_motion_px).sum())
    moving_gyro = int((coarse["gyro_px"] >= opts.min_motion_px).sum())
    stats.update(
        motion_px_per_frame=float(np.median(coarse["visual_px"])),
        gyro_px_per_frame=float(np.median(coarse["gyro_px"])),
        pairs_with_image_motion=moving_image,
        pairs_with_gyro_rotation=moving_gyro,
        explained=coarse["explained"],
        coarse_offset_depth=_flatness(coarse["curve"]),
        coarse_pairs=coarse["informative_pairs"],
    )
    edge = int(np.argmin(coarse["curve"]))
    at_edge = edge <= 1 or edge >= len(taus) - 2
    n_usable = stats["pairs_used"]
    if moving_image < opts.min_pairs:
        raise CalibrationError(
            f"{rec.root}: no motion to calibrate from: the image turns by at least "
            f"min_motion_px={opts.min_motion_px} px in {moving_image} of {n_usable} frame "
            f"pairs (median {stats['motion_px_per_frame']:.2f} px), fewer than "
            f"min_pairs={opts.min_pairs}; record while turning the camera"
        )
    if moving_gyro < opts.min_pairs:
        raise CalibrationError(
            f"{rec.imu.source}: the gyroscope shows almost no rotation (at least "
            f"{opts.min_motion_px} px in {moving_gyro} of {n_usable} frame pairs, median "
            f"{stats['gyro_px_per_frame']:.2f} px) while the image moves (median "
            f"{stats['motion_px_per_frame']:.2f} px per frame): too little rotation to "
            "calibrate (a translating camera), or a gyroscope of another recording"
        )
    widen = (
        f"widen offset_range_s (the best offset lies at the edge of the search range, stated "
        f"{stated['timeshift_cam_imu_s'] * 1e3:+.1f} ms +- {opts.offset_range_s * 1e3:g} ms)"
    )
    if coarse["explained"] < opts.min_explained:
        raise CalibrationError(
            f"{rec.imu.source}: the gyroscope does not match the images: at its best offset "
            f"and axes it explains {100 * max(coarse['explained'], 0):.0f}% of the image "
            f"rotation (min_explained={opts.min_explained:.0%}); is it this recording's IMU, and "
            "is the scene far enough for the motion to be mostly a rotation, and is the clip "
            "unstabilised (a clip stabilised in the camera has image motion that does not follow "
            "the raw gyroscope)?" + (f" If the offset may be larger, {widen}" if at_edge else "")
        )
    if at_edge:
        raise CalibrationError(f"{rec.root}: camera-IMU offset: {widen}")
    if run.want_rot and coarse["second_candidate_cost"] is not None:
        margin = coarse["second_candidate_cost"] / max(coarse["best_cost"], 1e-12) - 1.0
        stats["axes_margin"] = float(margin)
        if margin < 0.05:
            run.refused["R_cam_imu"] = (
                f"two axis assignments explain the motion almost equally well (costs within "
                f"{100 * margin:.1f}%): the recording turns about too few axes"
            )
    return coarse, taus


def _row_delay_stage(
    run: _Run, coarse: dict[str, Any]
) -> tuple[Timing, np.ndarray, np.ndarray | None]:
    """Stage 3: the rotation cost over a grid of signed row delays at the coarse offset; the
    starting timing, the grid and its costs (None: the stated row delay is used)."""
    rot_cost = Cost("rotation", run.scale)
    start = Timing(coarse["tau"], 0.0, np.zeros(3), coarse["M"])
    s_grid = np.linspace(-run.s_max, run.s_max, int(run.opts.row_delay_steps))
    if not run.opts.estimate_row_delay:
        return replace(start, s=run.stated_s), s_grid, None
    grid = np.array([rot_cost.mean(run.problem, replace(start, s=float(v))) for v in s_grid])
    return replace(start, s=float(s_grid[int(np.argmin(grid))])), s_grid, grid


def _refine_stage(
    run: _Run, coarse: dict[str, Any], start: Timing, s_grid: np.ndarray,
    grid_cost: np.ndarray | None, tau_bounds: tuple[float, float],
) -> dict[str, Any]:  # fmt: skip
    """Stage 4 on the rotation cost (both directions where the grid leaves them close; the IMU
    rotation's refinement where the model can fix it), the choice of the model, and stage 5's
    uncertainty (:func:`_uncertainty_stage`, which refines again on the epipolar cost)."""
    opts, problem, stats = run.opts, run.problem, run.stats
    rot_cost = Cost("rotation", run.scale)
    # the axis permutation first; its small refinement only where the model can fix it
    layout = _Layout(row_delay=opts.estimate_row_delay, bias=opts.estimate_bias, rot=False)
    est, res = _refine(problem, start, layout, rot_cost, run.s_max, tau_bounds)
    if grid_cost is not None:
        # the other direction, when its best grid point is nearly as good
        other = s_grid < 0 if est.s >= 0 else s_grid > 0
        if other.any() and grid_cost[other].min() < 1.1 * grid_cost.min():
            mirror = replace(est, s=float(s_grid[other][np.argmin(grid_cost[other])]))
            alt, res_alt = _refine(problem, mirror, layout, rot_cost, run.s_max, tau_bounds)
            if res_alt.cost < res.cost:
                est, res = alt, res_alt
    # like with like: the median size of one residual component in both models
    med_rot = float(rot_cost.residuals(problem, est).abs().median())
    epi = epipolar_cost(problem, est, run.scale)
    med_epi = float(epi.residuals(problem, est).abs().median())
    stats.update(median_residual_rotation_px=med_rot, median_residual_epipolar_px=med_epi)
    use_epi = opts.model == "epipolar" or (
        opts.model == "auto" and med_epi < opts.translation_ratio * med_rot
    )
    if run.want_rot:
        if use_epi:
            why = (
                f"the camera translates (the epipolar cost explains the tracks "
                f"{med_rot / max(med_epi, 1e-12):.1f}x better than a rotation): a translation "
                "direction per frame pair takes up a small rotation of the IMU axes (on a phone "
                "filming from a moving car the refinement moved 11-15 deg from the permutation "
                "while its uncertainty said 0.4-0.5 deg), so it is not determined"
            )
        else:
            rot_layout = replace(layout, rot=True)
            est_r, res_r = _refine(problem, est, rot_layout, rot_cost, run.s_max, tau_bounds)
            why = _refinement_refused(problem, est_r, rot_layout, rot_cost, coarse["M"], opts,
                                      stats)  # fmt: skip
            if not why:
                est, res, layout = est_r, res_r, rot_layout
        if why:
            # the data do not fix the small rotation: keep the axis permutation alone
            run.refused["R_cam_imu_refinement"] = why + "; the axis permutation is used as it is"
    fit = {"est": est, "res": res, "layout": layout, "cost": epi if use_epi else rot_cost,
           "rot_cost": rot_cost, "med_rot": med_rot, "med_epi": med_epi}  # fmt: skip
    stats["model"] = fit["cost"].model
    return _uncertainty_stage(run, fit, tau_bounds)


def _uncertainty_stage(
    run: _Run, fit: dict[str, Any], tau_bounds: tuple[float, float]
) -> dict[str, Any]:
    """Stage 5 (docs/calibration.md, "Uncertainty"): the sandwich covariance at the rotation
    cost's estimate; with the epipolar cost, offset, row delay and bias refined again on it,
    its sandwich and half the two costs' disagreement; then the block jackknife. Adds ``sigma``
    (per packed parameter, SI), ``sig_shift`` and, with the epipolar cost, ``bias_rot`` to
    ``fit``."""
    opts, problem, stats = run.opts, run.problem, run.stats
    est, layout, cost = fit["est"], fit["layout"], fit["cost"]
    # an unrefined permutation may be off by the mounting tolerance (max_rotation_refinement_deg
    # as two sigma per axis): its effect on the other unknowns is part of their uncertainty
    fixed = (
        math.radians(opts.max_rotation_refinement_deg) / 2
        if run.want_rot and not layout.rot
        else None
    )
    cov, sd_rot = _sandwich(problem, est, layout, fit["rot_cost"], fixed)
    sigma = dict(zip(layout.names(), sd_rot, strict=True))
    # shift = tau - mean(o) - |s| c: its uncertainty from the joint covariance of tau and s
    # (they are correlated: the stamp's row is c rows from the middle one)
    c_eff = middle_row_lever(run.stamp_row, run.rows)
    sig_shift = _shift_sigma(cov, layout, est.s, c_eff)
    if cost.model == "epipolar":
        # offset, row delay (and rotation) from the epipolar cost, the bias with them: held at
        # the rotation cost's value (biased by parallax) it pulled the offset; free, its
        # uncertainty enters theirs
        layout = replace(layout, bias=opts.estimate_bias)
        est_rot = est
        fit["bias_rot"] = est.bias
        est, fit["res"] = _refine(problem, est, layout, cost, run.s_max, tau_bounds)
        cov, sd = _sandwich(problem, est, layout, cost, fixed)
        sigma.update(dict(zip(layout.names(), sd, strict=True)))
        # the translation model's own error: half the two costs' disagreement, in quadrature
        half = {"shift": 0.5 * abs(run.shift(est) - run.shift(est_rot)),
                "s": 0.5 * abs(est.s - est_rot.s)}  # fmt: skip
        sig_shift = _shift_sigma(cov, layout, est.s, c_eff)
        stats["model_discrepancy"] = {
            "timeshift_s": half["shift"],
            "signed_row_delay_s": half["s"],
            "sandwich_sigma": {"timeshift_s": sig_shift, "s": float(sigma.get("s", 0.0))},
        }
        sig_shift = math.hypot(sig_shift, half["shift"])
        if "s" in sigma:
            sigma["s"] = math.hypot(float(sigma["s"]), half["s"])
    if opts.jackknife_blocks:
        # errors shared by neighbouring frame pairs (the model's, not the noise's): the spread
        # of the estimate with each block of consecutive pairs left out, in quadrature
        jack = _jackknife(problem, est, layout, cost, run.s_max, tau_bounds,
                          opts.jackknife_blocks, run.shift)  # fmt: skip
        stats["jackknife"] = jack
        sig_shift = math.hypot(sig_shift, jack["timeshift_s"])
        if "s" in sigma:
            sigma["s"] = math.hypot(float(sigma["s"]), jack["signed_row_delay_s"])
    fit.update(est=est, layout=layout, sigma=sigma, sig_shift=sig_shift)
    return fit


def _curves(
    run: _Run, est: Timing, cost: Cost, shift: float, sig_shift: float, taus: np.ndarray,
    coarse: dict[str, Any], s_grid: np.ndarray, grid_cost: np.ndarray | None,
) -> tuple[dict[str, dict[str, Any]], float | None]:  # fmt: skip
    """The cost profiles of the figure (against the offset; against the signed row delay
    where it was estimated) and the cost at readout 0 (None: not estimated)."""
    problem = run.problem
    near = max(0.005, 5 * sig_shift)
    prof_tau = np.unique(
        np.concatenate(
            [np.linspace(taus[0], taus[-1], 25), est.tau + np.linspace(-near, near, 11)]
        ).clip(taus[0], taus[-1])
    )
    curves: dict[str, dict[str, Any]] = {
        "offset": {
            "timeshift_s": [float(x) for x in prof_tau - (est.tau - shift)],
            "cost": [cost.mean(problem, replace(est, tau=float(x))) for x in prof_tau],
            "what": f"{cost.model} cost, other unknowns at the estimate",
        },
        "offset_coarse": {
            "timeshift_s": [float(x) for x in taus - (est.tau - shift)],
            "cost": [float(x) for x in coarse["curve"]],
            "what": "coarse stage: per-pair image rotation vs gyro rotation (row delay 0)",
        },
    }
    if grid_cost is None:
        return curves, None
    s_prof = s_grid[::2]
    prof = [cost.mean(problem, replace(est, s=float(v))) for v in s_prof]
    curves["row_delay"] = {
        "signed_row_delay_s": [float(x) for x in s_prof],
        "cost": [float(x) for x in prof],
        "what": f"{cost.model} cost, other unknowns at the estimate",
    }
    return curves, cost.mean(problem, replace(est, s=0.0))


def _offset_determined(
    run: _Run, sig_shift: float, taus: np.ndarray, coarse: dict[str, Any]
) -> dict[str, Any]:
    """The uncertainty dict with the offset's sigma, or :class:`CalibrationError` when the
    offset is not determined (a flat coarse cost, too uncertain, two equal minima)."""
    opts, refused = run.opts, run.refused
    depth = run.stats["coarse_offset_depth"]
    if depth < opts.min_cost_depth:
        refused["timeshift_cam_imu_s"] = (
            f"the cost changes only {100 * depth:.1f}% over the offsets searched: the motion "
            "does not fix the offset"
        )
    elif sig_shift > opts.max_offset_sigma_s:
        refused["timeshift_cam_imu_s"] = (
            f"uncertainty {sig_shift * 1e3:.1f} ms exceeds max_offset_sigma_s="
            f"{opts.max_offset_sigma_s * 1e3:g} ms"
        )
    else:
        width = max(5 * opts.coarse_step_s, 0.01, 3 * sig_shift)
        comp = _competing_minimum(taus, coarse["curve"], width)
        run.stats["competing_minimum"] = comp
        if comp is not None and comp < opts.min_cost_depth:
            refused["timeshift_cam_imu_s"] = (
                f"two offsets explain the motion equally well (a second minimum of the cost "
                f"within {100 * comp:.1f}%)"
            )
    if "timeshift_cam_imu_s" in refused:
        raise CalibrationError(
            f"{run.rec.root}: camera-IMU offset: {refused['timeshift_cam_imu_s']}"
        )
    return {"timeshift_cam_imu_s": sig_shift}


def _parts_determined(
    run: _Run, fit: dict[str, Any], uncertainty: dict[str, Any], at0: float | None,
    cost_est: float,
) -> tuple[float | None, str | None, list[float] | None]:  # fmt: skip
    """Row delay, direction and bias as reported (None where refused, with the reason in
    ``run.refused``); their sigmas (and the rotation's) go into ``uncertainty``."""
    opts, refused, stated, h = run.opts, run.refused, run.stated, run.rows
    est, sigma = fit["est"], fit["sigma"]
    ld = abs(est.s) if opts.estimate_row_delay else stated["row_delay_s"]
    direction = est.direction if opts.estimate_row_delay else stated["readout_direction"]
    if opts.estimate_row_delay:
        sig_s = float(sigma["s"])
        uncertainty["row_delay_s"] = sig_s
        # kept where it is refused: too uncertain to use, it may still show a stated one wrong
        run.stats["row_delay_estimate_s"] = float(ld)
        gain = (at0 - cost_est) / max(at0, 1e-12) if at0 is not None else 0.0
        run.stats["row_delay_cost_gain"] = float(gain)
        if sig_s > opts.max_row_delay_rel_sigma * max(ld, 1e-12):
            refused["row_delay_s"] = (
                f"undetermined: {ld * 1e6:.2f} +- {sig_s * 1e6:.2f} us per row (readout "
                f"{readout_time_s(ld, h) * 1e3:.1f} +- {readout_time_s(sig_s, h) * 1e3:.1f} ms, "
                f"relative uncertainty above max_row_delay_rel_sigma="
                f"{opts.max_row_delay_rel_sigma:g}); the cost changes {100 * gain:.1f}% from "
                "readout 0 to the estimate: too little rotation during the readouts"
            )
            refused["readout_direction"] = "the row delay is undetermined"
            ld, direction = None, None
        elif ld < 3 * sig_s:
            refused["readout_direction"] = (
                f"the row delay {ld * 1e6:.2f} us is within 3 sigma of 0 ({sig_s * 1e6:.2f} us)"
            )
            direction = None
    bias = [float(x) for x in est.bias] if opts.estimate_bias else None
    if opts.estimate_bias:
        sb = [float(sigma[f"bias_{a}"]) for a in "xyz"]
        uncertainty["gyro_bias_rad_s"] = sb
        if fit["cost"].model == "epipolar":
            run.stats["gyro_bias_epipolar"] = {"rad_s": bias, "sigma_rad_s": sb}
            refused["gyro_bias_rad_s"] = (
                "the camera translates (the epipolar cost explains the tracks "
                f"{fit['med_rot'] / max(fit['med_epi'], 1e-12):.1f}x better than a rotation): "
                "the rotation cost takes parallax for a rate and the epipolar cost hardly sees a "
                "constant rate (a translation direction per pair takes up most of it), so the "
                f"bias ({', '.join(f'{x * 1e3:+.1f}' for x in fit['bias_rot'])} mrad/s from the "
                f"rotation cost, {', '.join(f'{x * 1e3:+.1f}' for x in est.bias)} +- "
                f"{', '.join(f'{x * 1e3:.1f}' for x in sb)} mrad/s from the epipolar one) is not "
                "determined"
            )
            bias = None
            uncertainty["gyro_bias_rad_s"] = None
        elif max(sb) > opts.max_bias_sigma:
            refused["gyro_bias_rad_s"] = (
                f"uncertainty {max(sb) * 1e3:.2f} mrad/s exceeds max_bias_sigma="
                f"{opts.max_bias_sigma * 1e3:g} mrad/s"
            )
            bias = None
    if run.want_rot:
        uncertainty["R_cam_imu_rad"] = (
            [float(sigma[f"rot_{a}"]) for a in "xyz"] if fit["layout"].rot else None
        )
    return ld, direction, bias


def _windows(
    rec: Recording,
    problem: Problem,
    est: Timing,
    cost: Cost,
    s_max: float,
    tau_bounds: tuple[float, float],
    opts: CalibOptions,
    stamp_row: str,
    model_sigma: tuple[float, float] = (0.0, 0.0),
) -> list[dict[str, Any]]:
    """Offset and row delay refined in windows of ``window_s`` (bias and rotation fixed at the
    global estimate); ``model_sigma``: the global model term of tau and the signed row delay,
    added to each window's uncertainty in quadrature (the offset's: of the shift)."""
    ref = int(rec.frame_ns[0])
    t_pair = (rec.frame_ns[problem.pair_frames[:, 0]] - ref) * 1e-9
    span = float(t_pair[-1] - t_pair[0]) if len(t_pair) else 0.0
    n_win = max(1, round(span / opts.window_s))
    edges = np.linspace(t_pair[0], t_pair[-1] + 1e-9, n_win + 1)
    out = []
    layout = _Layout(row_delay=opts.estimate_row_delay, bias=False, rot=False)
    taus = np.arange(tau_bounds[0], tau_bounds[1] + 1e-12, opts.coarse_step_s)
    for w in range(n_win):
        sel = np.nonzero((t_pair >= edges[w]) & (t_pair < edges[w + 1]))[0]
        entry: dict[str, Any] = {
            "start_s": float(edges[w]),
            "end_s": float(edges[w + 1]),
            "pairs": len(sel),
        }
        if len(sel) < opts.min_window_pairs:
            entry["refused"] = f"{len(sel)} frame pairs < min_window_pairs={opts.min_window_pairs}"
            out.append(entry)
            continue
        sub, sub_cost = problem.subset(sel), cost.subset(sel)
        # the window's own coarse curve: is its offset determined at all?
        depth = _flatness(
            _coarse(sub, taus, est.M[None], sub_cost.scale, opts.min_motion_px)["curve"]
        )
        entry["offset_cost_depth"] = depth
        if n_win == 1:
            t_w = est
        else:
            t_w, _ = _refine(sub, est, layout, sub_cost, s_max, tau_bounds, max_nfev=30)
        cov, sd = _sandwich(sub, t_w, layout, sub_cost)
        sig = dict(zip(layout.names(), sd, strict=True))
        c_eff = middle_row_lever(stamp_row, problem.rows)
        entry.update(
            timeshift_cam_imu_s=shift_from_tau(t_w.tau, t_w.s, rec, stamp_row, opts.exposure_ms),
            timeshift_sigma_s=math.hypot(_shift_sigma(cov, layout, t_w.s, c_eff), model_sigma[0]),
            mid_s=float(0.5 * (edges[w] + edges[w + 1])),
        )
        if opts.estimate_row_delay:
            entry.update(
                signed_row_delay_s=float(t_w.s),
                row_delay_sigma_s=math.hypot(float(sig["s"]), model_sigma[1]),
            )
        if depth < opts.min_cost_depth:
            entry["refused"] = (
                f"the offset cost changes only {100 * depth:.1f}% over the offsets searched"
            )
        out.append(entry)
    return out


def _drift(windows: list[dict[str, Any]], opts: CalibOptions) -> tuple[Any, Any, str]:
    ok = [w for w in windows if "refused" not in w and "timeshift_cam_imu_s" in w]
    if len(ok) < 3:
        return None, None, f"{len(ok)} windows with a determined offset (a drift needs >= 3)"
    t = np.array([w["mid_s"] for w in ok])
    y = np.array([w["timeshift_cam_imu_s"] for w in ok])
    s = np.array([max(w["timeshift_sigma_s"], 1e-7) for w in ok])
    if t.max() - t.min() < opts.drift_min_span_s:
        return (
            None,
            None,
            f"the windows span {t.max() - t.min():.1f} s < drift_min_span_s="
            f"{opts.drift_min_span_s:g} s",
        )
    A = np.stack([np.ones_like(t), t - t.mean()], 1) / s[:, None]
    coef, *_ = np.linalg.lstsq(A, y / s, rcond=None)
    cov = np.linalg.inv(A.T @ A)
    return float(coef[1] * 1e6), float(math.sqrt(cov[1, 1]) * 1e6), ""


def _check_imu(rec: Recording, frames: list[int], opts: CalibOptions) -> list[int]:
    """The frames whose search window the IMU covers (the others are left out, said once)."""
    if rec.imu is None or len(rec.imu.ns) < 2:
        raise CalibrationError(f"{rec.root}: the recording has no IMU samples to calibrate with")
    ref = int(rec.frame_ns[0])
    t = (rec.frame_ns[frames] - ref) * 1e-9
    frame_dt = float(np.median(np.diff(rec.frame_ns))) * 1e-9 if len(rec) > 1 else 0.0
    imu_s = (rec.imu.ns - ref) * 1e-9 - rec.camera.timeshift_cam_imu_s
    reach = opts.offset_range_s + 2 * frame_dt
    reasons = coverage_drops(t - reach, t + reach, imu_s, 0.05, "IMU")
    keep = [f for f, r in zip(frames, reasons, strict=True) if r is None]
    if len(keep) < len(frames):
        log.warning(
            f"{len(frames) - len(keep)} of {len(frames)} frames left out: the IMU does not cover "
            f"them +- {reach * 1e3:.0f} ms (offset_range_s + 2 frames)"
        )
    return keep


def calibrate_recording(
    rec: Recording,
    opts: CalibOptions | None = None,
    frames: list[int] | None = None,
    progress: bool = True,
) -> Calibration:
    """Track the frames of ``rec`` and estimate its calibration (module docstring).

    Args:
        rec: the recording (its row delay may be unknown).
        opts: the settings.
        frames: the frame indices to use (None: :attr:`CalibOptions.frames` from
            :attr:`CalibOptions.first_frame`).
        progress: show a progress bar.

    Raises:
        CalibrationError: the recording determines nothing (the message says why).
    """
    from tqdm import tqdm

    opts = opts or CalibOptions()
    opts.validate()
    frames = _select_frames(rec, opts) if frames is None else list(frames)
    if len(frames) < opts.min_pairs + 1:
        raise CalibrationError(
            f"{rec.root}: {len(frames)} frames; the calibration needs at least "
            f"{opts.min_pairs + 1} consecutive frames (min_pairs={opts.min_pairs} frame pairs)"
        )
    frames = _check_imu(rec, frames, opts)
    if len(frames) < opts.min_pairs + 1:
        raise CalibrationError(
            f"{rec.imu.source}: the IMU covers only {len(frames)} frames (with the offset search "
            f"range +-{opts.offset_range_s * 1e3:g} ms); at least {opts.min_pairs + 1} needed"
        )
    seconds: dict[str, float] = {"read": 0.0}

    def images():
        for i in frames:
            t0 = time.perf_counter()
            image = rec.read_frame(i)
            seconds["read"] += time.perf_counter() - t0
            yield i, image

    bar = tqdm(total=len(frames), desc="calibrate: track", unit="frame", disable=not progress)
    t0 = time.perf_counter()
    tracks = track_frames(images(), opts.tracker, progress=bar.update)
    seconds["track"] = time.perf_counter() - t0 - seconds["read"]
    bar.close()
    stages = tqdm(total=5, desc="calibrate: estimate", disable=not progress)
    last = ["coarse", time.perf_counter()]

    def note(stage: str) -> None:
        now = time.perf_counter()
        if stage != "coarse":
            seconds[last[0]] = now - last[1]
        last[:] = [stage, now]
        stages.set_postfix_str(stage)
        stages.update(1)

    try:
        cal = estimate_from_tracks(rec, tracks, opts, progress=note)
    finally:
        stages.close()
    seconds[last[0]] = time.perf_counter() - last[1]
    cal.stats["seconds"] = seconds
    return cal
