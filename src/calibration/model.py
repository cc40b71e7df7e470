"""The calibration's cost: how well the gyroscope's rotation between the capture times of a
tracked point in two frames explains where the point moved.

A point tracked from raw pixel ``(x_a, y_a)`` of frame ``i`` to ``(x_b, y_b)`` of frame ``j`` is
seen along the unit rays ``f_a`` and ``f_b`` (the camera model, ``bearings``). Row ``y`` of frame
``i`` is captured at ``t_i + o_i + k(y) * row_delay_s`` on the camera clock (``t_i`` the stamp,
``o_i`` the stamp's offset to the first-read row, ``src.data.undistort.first_row_offset_s``;
``k(y) = y`` top-to-bottom, ``H - 1 - y`` bottom-to-top: ``src.formats.sensor.row_time_s``), that
is at ``t_imu = t_cam + shift`` on the IMU clock. If the camera only rotates,
``f_a = Q(t_a)^T Q(t_b) f_b`` with ``Q`` the camera orientation integrated from the gyroscope
rotated into the camera (``w_cam = M (g - b)``, ``M`` the rotation of ``T_cam_imu``, ``b`` the
gyro bias; ``src.geometry.orientation``). The residual of a point is the component of the
predicted ray ``Q(t_a)^T Q(t_b) f_b`` orthogonal to ``f_a``, in pixels (times the focal length):
two numbers per point. Translation and near scenes break the model; the robust loss of the
estimation (``src.calibration.estimate``) keeps them from dominating.

Parametrisation. The row delay and its direction are one signed number ``s`` (seconds per row;
``s > 0`` top-to-bottom, ``s < 0`` bottom-to-top) and the offset enters as ``tau``, the IMU-clock
time of the middle row ``c = (H - 1) / 2`` after the stamp (averaged over frames), so a point of
row ``y`` of frame ``i`` is at ``t_i + d_i + tau + s (y - c)`` on the IMU clock (``d_i`` the
frame's deviation of ``o_i`` from the mean, from a per-frame exposure). Offset and row delay are
nearly independent in these coordinates (the middle row's time does not depend on the readout),
and ``s`` moves continuously through 0 between the two directions;
:meth:`Timing.shift_s` converts back: ``shift = tau - mean(o) - |s| c``.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import cv2
import numpy as np
import torch

from src.data.undistort import first_row_offset_s
from src.formats.recording import Recording, RsCamera
from src.formats.sensor import row_time_s
from src.geometry import axis_angle_to_matrix, fisheye_unproject
from src.geometry.orientation import orientations_at, sample_orientations

__all__ = [
    "DIRECTIONS",
    "Problem",
    "Timing",
    "axis_candidates",
    "bearings",
    "build_problem",
    "middle_row_lever",
    "middle_row_s",
    "problem_from_rays",
    "shift_from_tau",
    "tau_from_shift",
]

DIRECTIONS = ("top_to_bottom", "bottom_to_top")


def bearings(camera: RsCamera, xy: np.ndarray) -> np.ndarray:
    """Unit rays ``(N, 3)`` in the camera frame of raw pixels ``xy (N, 2)`` (NaN rows where the
    camera model has no inverse)."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    k = camera.intrinsics
    if camera.distortion_model == "equidistant":
        ray = fisheye_unproject(
            torch.from_numpy(xy),
            torch.as_tensor(k, dtype=torch.float64),
            torch.as_tensor(camera.distortion, dtype=torch.float64),
        ).numpy()
    elif camera.distortion_model == "radtan" and len(xy):
        K = np.array([[k[0], 0, k[2]], [0, k[1], k[3]], [0, 0, 1]], dtype=np.float64)
        und = cv2.undistortPoints(xy.reshape(-1, 1, 2), K, camera.distortion).reshape(-1, 2)
        ray = np.concatenate([und, np.ones((len(und), 1))], axis=1)
    else:
        ray = np.stack([(xy[:, 0] - k[2]) / k[0], (xy[:, 1] - k[3]) / k[1], np.ones(len(xy))], 1)
    return ray / np.linalg.norm(ray, axis=1, keepdims=True)


def axis_candidates() -> np.ndarray:
    """The 48 signed permutation matrices ``(48, 3, 3)`` (24 rotations, then 24 reflections):
    every way an IMU's axes can be the camera's, up to a small misalignment."""
    import itertools

    mats = []
    for perm in itertools.permutations(range(3)):
        for signs in itertools.product((1.0, -1.0), repeat=3):
            m = np.zeros((3, 3))
            for row, (col, sign) in enumerate(zip(perm, signs, strict=True)):
                m[row, col] = sign
            mats.append(m)
    mats.sort(key=lambda m: -np.linalg.det(m))
    return np.stack(mats)


@dataclass(frozen=True)
class Timing:
    """One hypothesis of the unknowns.

    Attributes:
        tau: IMU-clock time of the middle row after the stamp (s; module Parametrisation).
        s: signed row delay (s per row; > 0 top-to-bottom).
        bias: ``(3,)`` gyro bias (rad/s, IMU frame).
        M: ``(3, 3)`` maps IMU-frame rates into the camera frame.
    """

    tau: float
    s: float
    bias: np.ndarray
    M: np.ndarray

    @property
    def direction(self) -> str:
        return DIRECTIONS[0] if self.s >= 0 else DIRECTIONS[1]


def middle_row_s(stamp_row: str, row_delay_s: float, rows: int, exposure_ms=None) -> float:
    """Seconds from a frame's stamp to the capture of its middle raw row ``c = (H - 1) / 2``:
    the stamp's offset to the first-read row (``src.data.undistort.first_row_offset_s``) plus
    ``c`` rows (``src.formats.sensor.row_time_s``; the same in both directions)."""
    first = first_row_offset_s(stamp_row, row_delay_s, rows, exposure_ms)
    return float(first + row_time_s(0.0, 0.5 * (rows - 1), row_delay_s))


def middle_row_lever(stamp_row: str, rows: int) -> float:
    """``d middle_row_s / d row_delay_s`` (rows): how far the middle row moves from the stamp per
    second of row delay (``c`` for a first-row or exposure-start stamp, 0 for a middle-row
    one); what ties the offset's uncertainty to the row delay's."""
    return middle_row_s(stamp_row, 1.0, rows, 0.0) - middle_row_s(stamp_row, 0.0, rows, 0.0)


def _mean_offset(rec: Recording, row_delay_s: float, stamp_row: str, exposure_ms) -> np.ndarray:
    """``o_i`` of every frame (seconds from the stamp to the middle row, :func:`middle_row_s`)."""
    h = rec.camera.resolution[1]
    expo = rec.exposure_ms
    return np.array(
        [
            middle_row_s(stamp_row, row_delay_s, h, expo[i] if expo is not None else exposure_ms)
            for i in range(len(rec))
        ]
    )


def shift_from_tau(tau: float, s: float, rec: Recording, stamp_row: str, exposure_ms=None) -> float:
    """Kalibr's ``timeshift_cam_imu`` of the hypothesis ``(tau, s)``: ``tau`` minus the mean
    time from the stamp to the middle row (:func:`middle_row_s`, ``mean(o) + |s| c``)."""
    return float(tau - _mean_offset(rec, abs(float(s)), stamp_row, exposure_ms).mean())


def tau_from_shift(
    shift: float, s: float, rec: Recording, stamp_row: str, exposure_ms=None
) -> float:
    """The inverse of :func:`shift_from_tau`."""
    return float(shift + _mean_offset(rec, abs(float(s)), stamp_row, exposure_ms).mean())


@dataclass
class Problem:
    """The tracked points and the gyroscope of one recording (or window), as torch float64.

    Attributes:
        f_a, f_b: ``(N, 3)`` unit rays of each point in its two frames.
        e1, e2: ``(N, 3)`` orthonormal basis orthogonal to ``f_a``.
        y_a, y_b: ``(N,)`` raw rows minus the middle row ``c``.
        base_a, base_b: ``(N,)`` stamp + per-frame deviation ``d`` of each point's two frames
            (seconds since the recording's first stamp, camera clock).
        pair: ``(N,)`` frame-pair index of each point.
        pair_frames: ``(P, 2)`` frame indices of the pairs.
        imu_t: ``(M,)`` IMU sample times (seconds since the first stamp, IMU clock).
        imu_g: ``(M, 3)`` gyroscope (rad/s, IMU frame).
        focal_px: pixels per radian near the image centre.
        rows: raw image height ``H``.
        frame_dt: median frame interval (s).
    """

    f_a: torch.Tensor
    f_b: torch.Tensor
    e1: torch.Tensor
    e2: torch.Tensor
    y_a: torch.Tensor
    y_b: torch.Tensor
    base_a: torch.Tensor
    base_b: torch.Tensor
    pair: torch.Tensor
    pair_frames: np.ndarray
    imu_t: torch.Tensor
    imu_g: torch.Tensor
    focal_px: float
    rows: int
    frame_dt: float

    @property
    def n_pairs(self) -> int:
        return len(self.pair_frames)

    def subset(self, pairs: np.ndarray) -> Problem:
        """The points of the pairs ``pairs`` (indices into ``pair_frames``), renumbered."""
        pairs = np.asarray(pairs, dtype=np.int64)
        new = -torch.ones(self.n_pairs, dtype=torch.long)
        new[torch.from_numpy(pairs)] = torch.arange(len(pairs))
        sel = new[self.pair] >= 0
        return Problem(
            f_a=self.f_a[sel], f_b=self.f_b[sel], e1=self.e1[sel], e2=self.e2[sel],
            y_a=self.y_a[sel], y_b=self.y_b[sel], base_a=self.base_a[sel],
            base_b=self.base_b[sel], pair=new[self.pair[sel]], pair_frames=self.pair_frames[pairs],
            imu_t=self.imu_t, imu_g=self.imu_g, focal_px=self.focal_px, rows=self.rows,
            frame_dt=self.frame_dt,
        )  # fmt: skip

    def crop_imu(self, t_lo: float, t_hi: float) -> Problem:
        """The problem with only the IMU samples that times ``base + t`` for ``t`` in
        ``[t_lo, t_hi]`` can reach (one sample beyond each end kept)."""
        lo = float(torch.minimum(self.base_a.min(), self.base_b.min())) + t_lo
        hi = float(torch.maximum(self.base_a.max(), self.base_b.max())) + t_hi
        i0 = max(int(torch.searchsorted(self.imu_t, torch.tensor(lo, dtype=torch.float64))) - 1, 0)
        i1 = int(torch.searchsorted(self.imu_t, torch.tensor(hi, dtype=torch.float64))) + 1
        if i1 - i0 < 2:
            return self
        return replace(self, imu_t=self.imu_t[i0:i1], imu_g=self.imu_g[i0:i1])

    # ---- the gyroscope ---------------------------------------------------------------------
    def camera_rates(self, bias: np.ndarray, M: np.ndarray) -> torch.Tensor:
        """``(M, 3)`` angular rate in the camera frame: ``M (g - b)``."""
        b = torch.as_tensor(np.asarray(bias, dtype=np.float64))
        m = torch.as_tensor(np.asarray(M, dtype=np.float64))
        return (self.imu_g - b) @ m.T

    def point_times(self, tau: float, s: float) -> tuple[torch.Tensor, torch.Tensor]:
        """IMU-clock times of every point in its two frames."""
        return self.base_a + tau + s * self.y_a, self.base_b + tau + s * self.y_b

    def _orientations(self, timing: Timing) -> tuple[torch.Tensor, torch.Tensor]:
        w = self.camera_rates(timing.bias, timing.M)
        q = sample_orientations(self.imu_t, w)
        t_a, t_b = self.point_times(timing.tau, timing.s)
        return orientations_at(t_a, self.imu_t, w, q), orientations_at(t_b, self.imu_t, w, q)

    def predicted(self, timing: Timing) -> torch.Tensor:
        """``(N, 3)`` the ray ``f_b`` rotated into frame ``a``'s camera at the point's time by
        the gyroscope: ``Q(t_a)^T Q(t_b) f_b``."""
        qa, qb = self._orientations(timing)
        return (qa.transpose(-1, -2) @ (qb @ self.f_b[:, :, None]))[:, :, 0]

    def residuals(
        self, timing: Timing, model: str = "rotation", t_ref: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Residual of every point in pixels (module docstring).

        ``model="rotation"``: ``(N, 2)``, the predicted ray's offset from ``f_a``.
        ``model="epipolar"``: ``(N, 1)``, the distance of ``f_a`` from the epipolar plane of the
        predicted ray and the pair's translation direction, which is solved for in closed form
        (:meth:`translations`, signs aligned with ``t_ref (P, 3)``): what is left when each pair
        may also translate, by any amount, at any depth.
        """
        if model not in ("rotation", "epipolar"):
            raise ValueError(f"residuals: model must be rotation or epipolar, got {model!r}")
        qa, qb = self._orientations(timing)
        p = (qa.transpose(-1, -2) @ (qb @ self.f_b[:, :, None]))[:, :, 0]
        if model == "rotation":
            return self.focal_px * torch.stack([(p * self.e1).sum(-1), (p * self.e2).sum(-1)], -1)
        t = self.translations(p, t_ref)
        return self.focal_px * self._epipolar(p, t[self.pair])[:, None]

    def _epipolar(self, p: torch.Tensor, t: torch.Tensor) -> torch.Tensor:
        n = torch.cross(t, p, dim=-1)
        return (self.f_a * n).sum(-1) / n.norm(dim=-1).clamp(min=1e-12)

    def translations(
        self, p: torch.Tensor, t_ref: torch.Tensor | None = None, iters: int = 3,
        scale_px: float = 1.0,
    ) -> torch.Tensor:  # fmt: skip
        """``(P, 3)`` unit translation direction of every pair that best puts ``f_a`` on the
        epipolar planes of the predicted rays ``p (N, 3)``, sign-aligned with ``t_ref``.

        Each round solves ``sum_j w_j c_j c_j^T`` (``c_j = p_j x f_a,j``; ``w_j`` Sampson-style
        normalisation and Cauchy weights of the geometric residual) and keeps, per pair, the
        candidate of lowest robust geometric cost: in the first round all three eigenvectors,
        then the smallest one and the previous direction. The smallest eigenvector of the
        unweighted (algebraic) system alone can be far off: its error ``c . t`` shrinks for
        directions near the rays themselves, and on simulated pure rotation through a 7 cm
        lever arm it put some pairs' direction 70-80 degrees from the true baseline (median
        residual 0.6-0.7 px at the true timing, against 0.09 px with the true baseline),
        which pulled the offset by up to -1 ms."""
        c = torch.cross(p, self.f_a, dim=-1)
        n_p = self.n_pairs
        w = torch.ones(len(c), dtype=c.dtype)
        t = None
        for it in range(iters):
            outer = (w[:, None, None] * c[:, :, None] * c[:, None, :]).reshape(-1, 9)
            cov = torch.zeros(n_p, 9, dtype=c.dtype).index_add_(0, self.pair, outer)
            _, vec = torch.linalg.eigh(cov.reshape(n_p, 3, 3))
            cands = [vec[:, :, k] for k in range(3)] if it == 0 else [vec[:, :, 0], t]
            t = self._best_direction(p, c, cands, scale_px)
            n = torch.cross(t[self.pair], p, dim=-1).norm(dim=-1).clamp(min=1e-6)
            r = self.focal_px * (c * t[self.pair]).sum(-1) / n
            w = 1.0 / (n**2 * (1.0 + (r / scale_px) ** 2))
        ref = t_ref if t_ref is not None else t
        return t * torch.where((t * ref).sum(-1) < 0, -1.0, 1.0)[:, None]

    def _best_direction(
        self, p: torch.Tensor, c: torch.Tensor, cands: list[torch.Tensor], scale_px: float
    ) -> torch.Tensor:
        """Per pair, the direction among ``cands`` (each ``(P, 3)``) of lowest summed Cauchy
        cost of the geometric epipolar residual of :meth:`translations`."""
        costs = []
        for t in cands:
            n = torch.cross(t[self.pair], p, dim=-1).norm(dim=-1).clamp(min=1e-6)
            r = self.focal_px * (c * t[self.pair]).sum(-1) / n
            rho = torch.log1p((r / scale_px) ** 2)
            costs.append(torch.zeros(self.n_pairs, dtype=c.dtype).index_add_(0, self.pair, rho))
        best = torch.stack(costs).argmin(0)  # (P,)
        return torch.stack(cands)[best, torch.arange(self.n_pairs)]

    def pair_rotations(self, taus: np.ndarray, rates: torch.Tensor, s: float = 0.0) -> torch.Tensor:
        """``(T, P, 3)`` gyro rotation vector of every pair between the two frames' middle-row
        times (plus ``s`` times the pair's mean row) for each ``tau`` of ``taus (T,)``."""
        from src.geometry import matrix_to_axis_angle

        p = self.n_pairs
        cnt = torch.bincount(self.pair, minlength=p).clamp(min=1).double()
        base_a = torch.zeros(p, dtype=torch.float64).index_add_(0, self.pair, self.base_a) / cnt
        base_b = torch.zeros(p, dtype=torch.float64).index_add_(0, self.pair, self.base_b) / cnt
        ya = torch.zeros(p, dtype=torch.float64).index_add_(0, self.pair, self.y_a) / cnt
        yb = torch.zeros(p, dtype=torch.float64).index_add_(0, self.pair, self.y_b) / cnt
        tt = torch.as_tensor(np.asarray(taus, dtype=np.float64))[:, None]
        t_a = base_a[None] + tt + s * ya[None]
        t_b = base_b[None] + tt + s * yb[None]
        q = sample_orientations(self.imu_t, rates)
        qa = orientations_at(t_a, self.imu_t, rates, q)
        qb = orientations_at(t_b, self.imu_t, rates, q)
        return matrix_to_axis_angle(qa.transpose(-1, -2) @ qb)

    def visual_rotations(self, iters: int = 6, scale_px: float = 2.0) -> tuple[torch.Tensor, ...]:
        """Per pair, the rotation that best maps ``f_b`` onto ``f_a`` (weighted Kabsch by SVD,
        reweighted ``iters`` times with Cauchy weights of scale ``scale_px``), as a rotation
        vector ``(P, 3)``, with the pair's median residual ``(P,)`` (px) and point count."""
        from src.geometry import matrix_to_axis_angle

        p = self.n_pairs
        w = torch.ones(len(self.pair), dtype=torch.float64)
        rot = torch.eye(3, dtype=torch.float64).repeat(p, 1, 1)
        for _ in range(iters):
            outer = (w[:, None, None] * self.f_a[:, :, None] * self.f_b[:, None, :]).reshape(-1, 9)
            cov = torch.zeros(p, 9, dtype=torch.float64).index_add_(0, self.pair, outer)
            u, _, vt = torch.linalg.svd(cov.reshape(p, 3, 3))
            d = torch.sign(torch.linalg.det(u @ vt))
            fix = torch.diag_embed(torch.stack([torch.ones_like(d), torch.ones_like(d), d], -1))
            rot = u @ fix @ vt
            pred = (rot[self.pair] @ self.f_b[:, :, None])[:, :, 0]
            err = self.focal_px * (pred - self.f_a).norm(dim=-1)
            w = 1.0 / (1.0 + (err / scale_px) ** 2)
        med = torch.stack(
            [err[self.pair == k].median() if bool((self.pair == k).any()) else err.new_tensor(
                float("nan")) for k in range(p)]
        )  # fmt: skip
        return matrix_to_axis_angle(rot), med, torch.bincount(self.pair, minlength=p)


def _tangent_basis(f: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    helper = np.where(np.abs(f[:, :1]) < 0.9, [[1.0, 0.0, 0.0]], [[0.0, 1.0, 0.0]])
    e1 = np.cross(f, helper)
    e1 /= np.linalg.norm(e1, axis=1, keepdims=True)
    e2 = np.cross(f, e1)
    return e1, e2


def build_problem(
    rec: Recording,
    pair: np.ndarray,
    xy_a: np.ndarray,
    xy_b: np.ndarray,
    pair_frames: np.ndarray,
    stamp_row: str,
    exposure_ms: float | None = None,
) -> Problem:
    """The :class:`Problem` of tracked raw pixels of ``rec`` (``src.calibration.tracks``): rays
    from the camera model, capture rows the pixels' rows. Needs ``rec.imu``."""
    cam = rec.camera
    return problem_from_rays(
        rec, pair, bearings(cam, xy_a), bearings(cam, xy_b), xy_a[:, 1], xy_b[:, 1],
        pair_frames, stamp_row, exposure_ms,
    )  # fmt: skip


def problem_from_rays(
    rec: Recording,
    pair: np.ndarray,
    f_a: np.ndarray,
    f_b: np.ndarray,
    row_a: np.ndarray,
    row_b: np.ndarray,
    pair_frames: np.ndarray,
    stamp_row: str,
    exposure_ms: float | None = None,
    focal_px: float | None = None,
) -> Problem:
    """The :class:`Problem` of points given by their unit rays ``(N, 3)`` and raw capture rows
    ``(N,)`` (e.g. points tracked in undistorted frames, their rows from the resampling's
    ``raw_row``). The per-frame deviation ``d`` of the stamp's offset does not depend on the
    row delay (it comes from per-frame exposures only). ``focal_px``: pixels per radian of the
    residuals (default: the raw camera's mean focal length)."""
    cam = rec.camera
    h = cam.resolution[1]
    c = 0.5 * (h - 1)
    ref = int(rec.frame_ns[0])
    stamps = (rec.frame_ns - ref).astype(np.float64) * 1e-9
    o = _mean_offset(rec, 1e-5, stamp_row, exposure_ms)
    dev = stamps + (o - o.mean())
    ok = np.isfinite(f_a).all(1) & np.isfinite(f_b).all(1) & np.isfinite(row_a) & np.isfinite(row_b)
    pair, f_a, f_b, row_a, row_b = pair[ok], f_a[ok], f_b[ok], row_a[ok], row_b[ok]
    e1, e2 = _tangent_basis(f_a)
    fa_idx, fb_idx = pair_frames[pair, 0], pair_frames[pair, 1]
    imu_t = (rec.imu.ns - ref).astype(np.float64) * 1e-9

    def T(a: np.ndarray) -> torch.Tensor:
        return torch.from_numpy(np.ascontiguousarray(a, dtype=np.float64))

    frame_dt = float(np.median(np.diff(stamps))) if len(stamps) > 1 else float("nan")
    return Problem(
        f_a=T(f_a), f_b=T(f_b), e1=T(e1), e2=T(e2), y_a=T(row_a - c), y_b=T(row_b - c),
        base_a=T(dev[fa_idx]), base_b=T(dev[fb_idx]), pair=torch.from_numpy(pair.astype(np.int64)),
        pair_frames=np.asarray(pair_frames, dtype=np.int64), imu_t=T(imu_t),
        imu_g=T(rec.imu.gyro),
        focal_px=float(np.mean(cam.intrinsics[:2]) if focal_px is None else focal_px), rows=h,
        frame_dt=frame_dt,
    )  # fmt: skip


def small_rotation(delta: np.ndarray) -> np.ndarray:
    """``exp([delta]_x)`` ``(3, 3)`` of a rotation vector (rad)."""
    return axis_angle_to_matrix(torch.as_tensor(np.asarray(delta, dtype=np.float64))).numpy()
