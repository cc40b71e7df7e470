"""Orientation of a rigid body at any instant from its gyroscope samples (batched, float64).

The rotation between two arbitrary instants is what the camera-IMU calibration
(``src.calibration``) compares with tracked image motion: each tracked point has its own capture
time (its row's), so the gyroscope must be integrated to arbitrary times, not to rows of one image
(``src.geometry.imu`` does that).

Conventions
- Samples ``t_k`` (seconds, strictly increasing) and body angular rates ``w_k`` (rad/s, body
  frame). Between two samples the rate is the trapezoidal mean ``(w_k + w_{k+1}) / 2``, the rule
  of ``src.geometry.imu.gyro_row_rotation_matrices``; before the first sample and after the last
  the nearest interval's rate is extended (callers keep their times inside).
- ``Q(t)`` is the body orientation relative to the body at ``t_0`` (``Q(t_0) = I``), with
  ``dQ/dt = Q [w]_x``: ``Q(t_{k+1}) = Q(t_k) exp([w_k,k+1] dt)``, products right-multiplied.
- :func:`relative_rotations` returns ``Q(t_a)^T Q(t_b)``: it maps a direction in the body frame
  at ``t_b`` into the body frame at ``t_a`` (a ray seen at ``t_b`` as ``f_b`` is seen at ``t_a``
  as ``Q(t_a)^T Q(t_b) f_b`` when the body only rotates).
"""

from __future__ import annotations

import torch

from .imu import prefix_matmul
from .so3 import axis_angle_to_matrix

__all__ = ["interval_rates", "orientations_at", "relative_rotations", "sample_orientations"]


def interval_rates(t: torch.Tensor, gyro: torch.Tensor) -> torch.Tensor:
    """``(M - 1, 3)`` trapezoidal rate of each interval between samples ``t (M,)``,
    ``gyro (M, 3)``."""
    if t.ndim != 1 or gyro.shape != (t.shape[0], 3) or t.shape[0] < 2:
        raise ValueError(
            f"interval_rates: t must be (M,) with M >= 2 and gyro (M, 3), got {tuple(t.shape)} "
            f"and {tuple(gyro.shape)}"
        )
    if not bool((t[1:] > t[:-1]).all()):
        raise ValueError("interval_rates: sample times must be strictly increasing")
    return 0.5 * (gyro[1:] + gyro[:-1])


def sample_orientations(t: torch.Tensor, gyro: torch.Tensor) -> torch.Tensor:
    """``Q(t_k)`` at every sample ``(M, 3, 3)`` (module Conventions); differentiable in ``gyro``."""
    rates = interval_rates(t, gyro)
    steps = axis_angle_to_matrix(rates * (t[1:] - t[:-1])[:, None])  # (M-1, 3, 3)
    prods = prefix_matmul(steps[None])[0]
    eye = torch.eye(3, dtype=gyro.dtype, device=gyro.device)[None]
    return torch.cat([eye, prods], dim=0)


def orientations_at(
    times: torch.Tensor, t: torch.Tensor, gyro: torch.Tensor, q: torch.Tensor | None = None
) -> torch.Tensor:
    """``Q(times)`` ``(..., 3, 3)`` for any ``times (...)`` (seconds, the clock of ``t``).

    Args:
        times: query instants.
        t, gyro: the samples (module Conventions).
        q: :func:`sample_orientations` of the samples when already computed.
    """
    if q is None:
        q = sample_orientations(t, gyro)
    rates = interval_rates(t, gyro)
    flat = times.reshape(-1)
    k = (torch.searchsorted(t, flat, right=True) - 1).clamp(0, t.shape[0] - 2)
    step = axis_angle_to_matrix(rates[k] * (flat - t[k])[:, None])
    return (q[k] @ step).reshape(*times.shape, 3, 3)


def relative_rotations(
    t_a: torch.Tensor,
    t_b: torch.Tensor,
    t: torch.Tensor,
    gyro: torch.Tensor,
    q: torch.Tensor | None = None,
) -> torch.Tensor:
    """``Q(t_a)^T Q(t_b)`` ``(..., 3, 3)`` for instants ``t_a``, ``t_b`` of one shape ``(...)``."""
    if t_a.shape != t_b.shape:
        raise ValueError(
            f"relative_rotations: t_a and t_b must have one shape, got {tuple(t_a.shape)} and "
            f"{tuple(t_b.shape)}"
        )
    if q is None:
        q = sample_orientations(t, gyro)
    qa = orientations_at(t_a, t, gyro, q)
    qb = orientations_at(t_b, t, gyro, q)
    return qa.transpose(-1, -2) @ qb
