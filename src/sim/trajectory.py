"""6-DoF motion of the IMU body: sums of sinusoids (C-infinity, analytic derivatives), or a
recorded gyroscope replayed as the rotation (:class:`GyroReplayTrajectory`).

``p(tau) = p0 + sum_k A_k * sin(2 pi f_k tau + phi_k)`` (per world axis) and
``R(tau) = R_base @ exp(r(tau))`` with ``r(tau)`` (a rotation vector in the IMU frame) a sum of
sinusoids of the same kind plus ``rot_drift * tau`` (a steady turn, zero unless a preset asks for
one: ``walk_pan``). ``tau`` is seconds since the sequence's time origin ``t0_ns``.

Conventions
- ``T_world_imu(tau) = [[R, p], [0, 1]]`` maps IMU-frame points into the world; world z is up,
  gravity is ``(0, 0, -9.81)``.
- The body angular rate is ``omega = vee(R^T dR/dtau)`` (IMU frame); the specific force is
  ``R^T (a - g)`` with ``a = d^2 p / dtau^2``: what a noise-free gyroscope / accelerometer reads.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import torch

from src.geometry import axis_angle_to_matrix

__all__ = [
    "GRAVITY",
    "PRESETS",
    "GyroLog",
    "GyroReplayTrajectory",
    "MotionSpec",
    "SinusoidTrajectory",
    "replay_trajectory",
    "sample_trajectory",
    "trajectory_from_dict",
]

_ARRAY_FIELDS = (
    "p0", "R_base", "trans_amp", "trans_freq", "trans_phase", "rot_amp", "rot_freq", "rot_phase",
)  # fmt: skip
GRAVITY = (0.0, 0.0, -9.81)
"""Gravity in the world frame (m/s^2)."""


@dataclass(frozen=True)
class MotionSpec:
    """Statistics of a motion preset.

    Attributes:
        rot_rate_rms: RMS magnitude of the body angular rate (rad/s); 0 = no rotation.
        trans_speed_rms: RMS speed (m/s); 0 = no translation.
        rot_freq_hz, trans_freq_hz: frequency band ``(lo, hi)`` of the sinusoids.
        rot_axis_weights: relative RMS per IMU axis (x, y, z); IMU z is ~ the optical axis.
        trans_axis_weights: relative RMS per world axis.
        n_components: sinusoids per axis.
        rot_rate_mean: a steady turn on top of the sinusoids (rad/s per IMU axis; the
            trajectory's ``rot_drift``): the same in every sequence, so the motion has a
            non-zero mean a network can learn as a prior.
    """

    rot_rate_rms: float
    trans_speed_rms: float
    rot_freq_hz: tuple[float, float] = (0.6, 2.2)
    trans_freq_hz: tuple[float, float] = (0.25, 1.2)
    rot_axis_weights: tuple[float, float, float] = (1.0, 1.0, 0.5)
    trans_axis_weights: tuple[float, float, float] = (1.0, 1.0, 0.7)
    n_components: int = 4
    rot_rate_mean: tuple[float, float, float] = (0.0, 0.0, 0.0)


PRESETS: dict[str, MotionSpec] = {
    # rotation-dominant handheld shaking, tuned to the paper's 5-7 px input EPE at 320 x 256
    "handheld": MotionSpec(rot_rate_rms=2.6, trans_speed_rms=0.3),
    "rotation": MotionSpec(rot_rate_rms=2.6, trans_speed_rms=0.0),
    "translation": MotionSpec(rot_rate_rms=0.0, trans_speed_rms=0.8),
    "slow": MotionSpec(rot_rate_rms=0.6, trans_speed_rms=0.1),
    "fast": MotionSpec(rot_rate_rms=4.5, trans_speed_rms=0.6),
    # a dominant slow yaw (the camera pans left and right, IMU x = the camera's vertical axis),
    # little pitch and roll, slow walking: the rolling shutter leans vertical edges by an amount
    # that an image shows (the cue-rich setting of docs/results/image_only.md)
    "pan": MotionSpec(
        rot_rate_rms=3.0,
        trans_speed_rms=0.1,
        rot_freq_hz=(0.3, 0.7),
        rot_axis_weights=(1.0, 0.12, 0.06),
    ),
    # a walking camera that mostly pans one way (as handheld datasets do): a steady 1.5 rad/s
    # turn about the camera's vertical axis (IMU x) in every sequence, with a handheld shake of
    # 1 rad/s RMS on top (the motion-prior experiment of docs/results/image_only.md)
    "walk_pan": MotionSpec(rot_rate_rms=1.0, trans_speed_rms=0.3, rot_rate_mean=(1.5, 0.0, 0.0)),
}


def _as_tensor(x) -> torch.Tensor:
    return torch.as_tensor(np.asarray(x, dtype=np.float64))


@dataclass(frozen=True)
class SinusoidTrajectory:
    """``T_world_imu(tau)`` as sums of sinusoids; every array is float64 numpy.

    Attributes:
        t0_ns: time origin (int ns); ``tau = (t_ns - t0_ns) * 1e-9``.
        p0: ``(3,)`` mean position (m, world).
        R_base: ``(3, 3)`` base orientation (world <- IMU).
        trans_amp, trans_freq, trans_phase: ``(3, K)`` per world axis (m, Hz, rad).
        rot_amp, rot_freq, rot_phase: ``(3, K)`` rotation-vector components (rad, Hz, rad).
        rot_drift: ``(3,)`` rate at which the rotation vector grows (rad/s, IMU frame): a turn
            that keeps its direction over the whole sequence; zero for none (written to
            ``trajectory.json`` only when non-zero, so older files read unchanged).
    """

    t0_ns: int
    p0: np.ndarray
    R_base: np.ndarray
    trans_amp: np.ndarray
    trans_freq: np.ndarray
    trans_phase: np.ndarray
    rot_amp: np.ndarray
    rot_freq: np.ndarray
    rot_phase: np.ndarray
    rot_drift: np.ndarray = field(default_factory=lambda: np.zeros(3))

    # ---- serialisation -------------------------------------------------------------------
    def to_dict(self) -> dict:
        """JSON-ready dict (floats written with full precision by ``json``)."""
        d = {"type": "sum_of_sinusoids", "t0_ns": int(self.t0_ns)}
        d.update({k: np.asarray(getattr(self, k)).tolist() for k in _ARRAY_FIELDS})
        if np.any(self.rot_drift):
            d["rot_drift"] = np.asarray(self.rot_drift, dtype=np.float64).tolist()
        return d

    @classmethod
    def from_dict(cls, d: dict) -> SinusoidTrajectory:
        """Inverse of ``to_dict``."""
        if d.get("type") != "sum_of_sinusoids":
            raise ValueError(f"trajectory type must be 'sum_of_sinusoids', got {d.get('type')!r}")
        arrays = {k: np.asarray(d[k], dtype=np.float64) for k in _ARRAY_FIELDS}
        drift = np.asarray(d.get("rot_drift", (0.0, 0.0, 0.0)), dtype=np.float64)
        return cls(t0_ns=int(d["t0_ns"]), **arrays, rot_drift=drift)

    # ---- evaluation (torch float64) ------------------------------------------------------
    @staticmethod
    def _series(tau: torch.Tensor, amp, freq, phase, order: int) -> torch.Tensor:
        """``d^order/dtau^order sum_k A sin(w tau + phi)``: ``(N,)`` -> ``(N, 3)``."""
        a, w, ph = _as_tensor(amp), 2.0 * np.pi * _as_tensor(freq), _as_tensor(phase)
        arg = tau[:, None, None] * w + ph  # (N, 3, K)
        if order == 0:
            s = torch.sin(arg)
        elif order == 1:
            s = w * torch.cos(arg)
        elif order == 2:
            s = -(w**2) * torch.sin(arg)
        else:
            raise ValueError(f"order must be 0, 1 or 2, got {order}")
        return (a * s).sum(-1)

    def position(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` seconds -> ``(N, 3)`` IMU position in the world (m)."""
        return _as_tensor(self.p0) + self._series(
            tau, self.trans_amp, self.trans_freq, self.trans_phase, 0
        )

    def velocity(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` -> ``(N, 3)`` world velocity (m/s)."""
        return self._series(tau, self.trans_amp, self.trans_freq, self.trans_phase, 1)

    def acceleration(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` -> ``(N, 3)`` world acceleration (m/s^2), gravity not included."""
        return self._series(tau, self.trans_amp, self.trans_freq, self.trans_phase, 2)

    def rotvec(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` -> ``(N, 3)`` the rotation vector ``r(tau)`` (``R = R_base exp(r)``)."""
        drift = tau[:, None] * _as_tensor(self.rot_drift)
        return self._series(tau, self.rot_amp, self.rot_freq, self.rot_phase, 0) + drift

    def rotation(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` -> ``(N, 3, 3)`` ``R_world_imu``."""
        return _as_tensor(self.R_base) @ axis_angle_to_matrix(self.rotvec(tau))

    def pose(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` -> ``(N, 4, 4)`` ``T_world_imu``."""
        T = torch.zeros(tau.shape[0], 4, 4, dtype=torch.float64)
        T[:, :3, :3] = self.rotation(tau)
        T[:, :3, 3] = self.position(tau)
        T[:, 3, 3] = 1.0
        return T

    def angular_velocity(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` -> ``(N, 3)`` body angular rate (rad/s, IMU frame) = ``vee(R^T dR/dtau)``.

        ``dR/dtau`` is the exact derivative (autograd Jacobian-vector product) of
        ``axis_angle_to_matrix`` along ``dr/dtau`` (``R_base`` is constant and cancels in
        ``R^T dR``).
        """
        r = self.rotvec(tau)
        r_dot = self._series(tau, self.rot_amp, self.rot_freq, self.rot_phase, 1)
        r_dot = r_dot + _as_tensor(self.rot_drift)
        E, E_dot = torch.autograd.functional.jvp(axis_angle_to_matrix, (r,), (r_dot,))
        W = E.transpose(-1, -2) @ E_dot
        return 0.5 * torch.stack(
            [W[:, 2, 1] - W[:, 1, 2], W[:, 0, 2] - W[:, 2, 0], W[:, 1, 0] - W[:, 0, 1]], dim=-1
        )

    def specific_force(self, tau: torch.Tensor) -> torch.Tensor:
        """``(N,)`` -> ``(N, 3)`` ``R^T (a - g)`` (m/s^2, IMU frame): a noise-free accelerometer."""
        g = torch.tensor(GRAVITY, dtype=torch.float64)
        R = self.rotation(tau)
        return ((self.acceleration(tau) - g)[:, None, :] @ R)[:, 0, :]

    def max_excursion(self) -> float:
        """Upper bound of ``|p(tau) - p0|`` over all times (m)."""
        return float(np.linalg.norm(np.abs(self.trans_amp).sum(-1)))


def _components(
    rng: np.random.Generator,
    rms: float,
    band: tuple[float, float],
    weights: tuple[float, float, float],
    k: int,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Amplitudes / frequencies / phases ``(3, K)`` whose derivative has RMS magnitude ``rms``."""
    freq = rng.uniform(band[0], band[1], size=(3, k))
    raw = rng.uniform(0.5, 1.0, size=(3, k))
    phase = rng.uniform(0.0, 2.0 * np.pi, size=(3, k))
    w = np.asarray(weights, dtype=np.float64)
    axis_rms = rms * w / np.linalg.norm(w)
    # RMS of d/dt sum_k A_k sin(2 pi f_k t + phi_k) is sqrt(sum_k (2 pi f_k A_k)^2 / 2)
    c = axis_rms[:, None] * np.sqrt(2.0 / (raw**2).sum(-1, keepdims=True))
    amp = c * raw / (2.0 * np.pi * freq)
    return amp, freq, phase


def sample_trajectory(
    rng: np.random.Generator, spec: MotionSpec, p0: np.ndarray, R_base: np.ndarray, t0_ns: int
) -> SinusoidTrajectory:
    """Draw a trajectory with the statistics of ``spec`` around ``(p0, R_base)``."""
    t_amp, t_freq, t_phase = _components(
        rng, spec.trans_speed_rms, spec.trans_freq_hz, spec.trans_axis_weights, spec.n_components
    )
    r_amp, r_freq, r_phase = _components(
        rng, spec.rot_rate_rms, spec.rot_freq_hz, spec.rot_axis_weights, spec.n_components
    )
    return SinusoidTrajectory(
        t0_ns=int(t0_ns),
        p0=np.asarray(p0, dtype=np.float64),
        R_base=np.asarray(R_base, dtype=np.float64),
        trans_amp=t_amp,
        trans_freq=t_freq,
        trans_phase=t_phase,
        rot_amp=r_amp,
        rot_freq=r_freq,
        rot_phase=r_phase,
        rot_drift=np.asarray(spec.rot_rate_mean, dtype=np.float64),
    )


@dataclass(frozen=True)
class GyroLog:
    """A recorded gyroscope, as the input layer reads it: ``ns (M,)`` int64 sample times (the
    log's clock), ``gyro_cam (M, 3)`` rad/s in the recording's camera frame (x right, y down, z
    forward), ``source`` the file (for messages)."""

    ns: np.ndarray
    gyro_cam: np.ndarray
    source: str

    def retimed(self, start_s: float = 0.0, speed: float = 1.0) -> GyroLog:
        """The log from ``start_s`` seconds after its first sample on, played ``speed`` times
        faster: sample times ``(t - t_start) / speed``, rates ``speed`` times larger, so the
        same rotations are swept in less time (``motion.gyro_log_start_s``,
        ``motion.gyro_log_speed``: a faster hand from a real one). The identity for 0 and 1."""
        if start_s == 0.0 and speed == 1.0:
            return self
        ns = np.asarray(self.ns, dtype=np.int64)
        keep = ns >= ns[0] + round(start_s * 1e9)
        t = (ns[keep] - ns[keep][0]).astype(np.float64) / speed if keep.any() else ns[:0]
        where = f"{self.source} from {start_s:g} s at {speed:g}x"
        return GyroLog(np.round(t).astype(np.int64), self.gyro_cam[keep] * speed, where)


@dataclass(frozen=True)
class GyroReplayTrajectory(SinusoidTrajectory):
    """A recorded gyroscope replayed as the rotation of the IMU body; the translation is the
    sinusoids of :class:`SinusoidTrajectory` (``rot_amp`` 0: all zeros for none).

    The body rate is constant between two log samples, the mean of their two readings (the
    trapezoid rule of the log), so the rotation is exact: ``R(tau) = R_base @ knot_R[k] @
    exp(knot_rate[k] (tau - knot_tau[k]))`` on ``[knot_tau[k], knot_tau[k + 1])``, with
    ``knot_R[k + 1] = knot_R[k] @ exp(knot_rate[k] (knot_tau[k + 1] - knot_tau[k]))``; before the
    log's first sample and after its last the camera holds still (rate 0).

    Attributes:
        knot_tau: ``(K,)`` seconds since ``t0`` of the log's samples.
        knot_rate: ``(K - 1, 3)`` body rate on each interval (rad/s, IMU frame).
        knot_R: ``(K, 3, 3)`` rotation at each sample relative to ``R_base``.
        source: the log file.
    """

    knot_tau: np.ndarray = None  # type: ignore[assignment]
    knot_rate: np.ndarray = None  # type: ignore[assignment]
    knot_R: np.ndarray = None  # type: ignore[assignment]
    source: str = ""

    def to_dict(self) -> dict:
        d = super().to_dict()
        d.update(
            type="gyro_replay",
            source=self.source,
            knot_tau=self.knot_tau.tolist(),
            knot_rate=self.knot_rate.tolist(),
            knot_R=self.knot_R.tolist(),
        )
        return d

    @classmethod
    def from_dict(cls, d: dict) -> GyroReplayTrajectory:
        if d.get("type") != "gyro_replay":
            raise ValueError(f"trajectory type must be 'gyro_replay', got {d.get('type')!r}")
        base = SinusoidTrajectory.from_dict({**d, "type": "sum_of_sinusoids"})
        knots = {k: np.asarray(d[k], dtype=np.float64) for k in ("knot_tau", "knot_rate", "knot_R")}
        return cls(**vars(base), **knots, source=str(d.get("source", "")))

    def _interval(self, tau: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
        """Per time: the interval index, the seconds since its start (0 before the log, the
        interval's length after it) and whether the time lies inside the log."""
        knots = torch.from_numpy(self.knot_tau)
        k = (torch.searchsorted(knots, tau, right=True) - 1).clamp(0, len(knots) - 2)
        inside = (tau >= knots[0]) & (tau < knots[-1])
        dt = (tau - knots[k]).clamp(min=0.0)
        dt = torch.minimum(dt, knots[k + 1] - knots[k])
        return k, dt, inside

    def rotation(self, tau: torch.Tensor) -> torch.Tensor:
        k, dt, _ = self._interval(tau)
        rate = torch.from_numpy(self.knot_rate)[k]
        rel = torch.from_numpy(self.knot_R)[k] @ axis_angle_to_matrix(rate * dt[:, None])
        return _as_tensor(self.R_base) @ rel

    def rotvec(self, tau: torch.Tensor) -> torch.Tensor:
        raise NotImplementedError("a replayed rotation has no rotation-vector series")

    def angular_velocity(self, tau: torch.Tensor) -> torch.Tensor:
        k, _, inside = self._interval(tau)
        return torch.from_numpy(self.knot_rate)[k] * inside[:, None].to(torch.float64)


def replay_trajectory(
    base: SinusoidTrajectory, log: GyroLog, R_imu_cam: np.ndarray, start_tau: float
) -> GyroReplayTrajectory:
    """``base``'s translation with ``log``'s rotation: the log's first sample at ``start_tau``
    seconds since ``t0``, its rates rotated from the camera frame into the IMU body's
    (``R_imu_cam``), integrated as :class:`GyroReplayTrajectory` says."""
    ns = np.asarray(log.ns, dtype=np.int64)
    tau = start_tau + (ns - ns[0]).astype(np.float64) * 1e-9
    w = np.asarray(log.gyro_cam, dtype=np.float64) @ np.asarray(R_imu_cam, dtype=np.float64).T
    rate = 0.5 * (w[1:] + w[:-1])
    steps = axis_angle_to_matrix(torch.from_numpy(rate * np.diff(tau)[:, None])).numpy()
    R = np.empty((len(tau), 3, 3))
    R[0] = np.eye(3)
    for k, step in enumerate(steps):  # the cumulative product of the log's steps
        R[k + 1] = R[k] @ step
    fields = {k: getattr(base, k) for k in ("t0_ns", "p0", "R_base", *_ARRAY_FIELDS[2:5])}
    zero = np.zeros_like(base.rot_amp)
    return GyroReplayTrajectory(
        **fields, rot_amp=zero, rot_freq=np.ones_like(zero), rot_phase=zero,
        knot_tau=tau, knot_rate=rate, knot_R=R, source=str(log.source),
    )  # fmt: skip


def trajectory_from_dict(d: dict) -> SinusoidTrajectory:
    """The trajectory of ``trajectory.json``: sinusoids or a replayed gyroscope."""
    if d.get("type") == "gyro_replay":
        return GyroReplayTrajectory.from_dict(d)
    return SinusoidTrajectory.from_dict(d)
