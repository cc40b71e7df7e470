"""Row rotations of a rolling-shutter image from its row gyroscope (integration from row 0).

Used by the gyro-integration reference of the evaluation (``src.evaluation.references``) and by
the gyro prior of RsPoseNet (``src.models.components.rsposenet``), so both integrate the same way.

Conventions
- Row pose ``T_v`` maps a point from the camera frame at row ``v``'s time into the frame at row 0's
  time (``R_v = R_wc(t_0)^T R_wc(t_v)``). With the body-frame angular rate ``w`` (gyroscope in the
  camera frame), ``dR_wc/dt = R_wc [w]_x``, so
  ``R_v = exp([w_{0,1}] dt) exp([w_{1,2}] dt) ... exp([w_{v-1,v}] dt)`` (products right-multiply,
  later rows on the right), with ``w_{i,i+1} = (w_i + w_{i+1}) / 2`` (trapezoidal rule; exact
  for a constant rate, O(dt^2) per step otherwise).
"""

from __future__ import annotations

import torch

from .rolling_shutter import rotation_only_flow
from .so3 import axis_angle_to_matrix, matrix_to_axis_angle

__all__ = ["gyro_flow", "gyro_row_rotation_matrices", "gyro_row_rotations", "prefix_matmul"]


def prefix_matmul(mats: torch.Tensor) -> torch.Tensor:
    """Inclusive prefix products ``P_i = M_0 M_1 ... M_i`` along dim -3 (Hillis-Steele scan).

    ``ceil(log2(R))`` batched matrix products instead of ``R`` sequential ones.

    Args:
        mats: ``(B, R, n, n)``.

    Returns:
        ``(B, R, n, n)``.
    """
    if mats.ndim != 4 or mats.shape[-1] != mats.shape[-2]:
        raise ValueError(
            f"prefix_matmul: mats must have shape (B, R, n, n), got {tuple(mats.shape)}"
        )
    out = mats
    step = 1
    n_rows = mats.shape[1]
    while step < n_rows:
        # earlier block on the left: P[i] <- P[i - step] @ P[i]
        head = out[:, :step]
        tail = out[:, :-step] @ out[:, step:]
        out = torch.cat([head, tail], dim=1)
        step *= 2
    return out


def _row_delays(gyro: torch.Tensor, row_delay_s: float | torch.Tensor) -> torch.Tensor:
    dt = torch.as_tensor(row_delay_s, dtype=gyro.dtype, device=gyro.device)
    if dt.ndim == 0:
        dt = dt.expand(gyro.shape[0])
    if dt.shape != (gyro.shape[0],) or not bool(((dt != 0) & torch.isfinite(dt)).all()):
        low = dt.abs().min().item() if dt.numel() else None
        raise ValueError(
            f"gyro integration: row_delay_s must be a nonzero finite float or (B,) = "
            f"({gyro.shape[0]},) tensor, got {tuple(dt.shape)} with min |row_delay_s| {low}"
        )
    return dt


def gyro_row_rotation_matrices(
    gyro: torch.Tensor, row_delay_s: float | torch.Tensor
) -> torch.Tensor:
    """Row rotation matrices ``R_v`` of one RS image from its row gyroscope (module Conventions).

    Args:
        gyro: ``(B, R, 3)`` angular rate (rad/s) at each row's time, in the camera frame.
        row_delay_s: seconds from one row's time to the next's: a float or a ``(B,)`` tensor;
            negative for a bottom-to-top readout (row ``v`` is read ``v |row_delay_s|`` before
            row 0, and ``R_v`` integrates the rate backwards in time to it).

    Returns:
        ``(B, R, 3, 3)``; row 0 is the identity. Differentiable in ``gyro``.
    """
    if gyro.ndim != 3 or gyro.shape[-1] != 3 or gyro.shape[1] < 1:
        raise ValueError(
            f"gyro integration: gyro must have shape (B, R, 3), got {tuple(gyro.shape)}"
        )
    if not torch.isfinite(gyro).all():
        raise ValueError("gyro integration: gyro has non-finite values")
    dt = _row_delays(gyro, row_delay_s)
    mid = 0.5 * (gyro[:, 1:] + gyro[:, :-1]) * dt[:, None, None]  # (B, R-1, 3)
    steps = axis_angle_to_matrix(mid)
    prods = prefix_matmul(steps) if steps.shape[1] else steps
    eye = torch.eye(3, dtype=gyro.dtype, device=gyro.device).expand(gyro.shape[0], 1, 3, 3)
    return torch.cat([eye, prods], dim=1)


def gyro_row_rotations(gyro: torch.Tensor, row_delay_s: float | torch.Tensor) -> torch.Tensor:
    """Row rotations of one RS image by integrating its row gyroscope from row 0.

    Args:
        gyro: ``(B, R, 3)`` angular rate (rad/s) at each row's time, in the camera frame.
        row_delay_s: seconds from one row's time to the next's (negative bottom-to-top), as
            :func:`gyro_row_rotation_matrices`.

    Returns:
        ``(B, R, 3)`` axis-angle of ``R_v`` (row 0 is exactly zero), see module Conventions.
    """
    rot = gyro_row_rotation_matrices(gyro, row_delay_s)
    zero = torch.zeros_like(gyro[:, :1])
    return torch.cat([zero, matrix_to_axis_angle(rot[:, 1:])], dim=1)


def gyro_flow(
    gyro: torch.Tensor,
    row_delay_s: float | torch.Tensor,
    k: torch.Tensor,
    lut: torch.Tensor | None = None,
    width: int | None = None,
) -> torch.Tensor:
    """RS->GS1 flow of the gyro-integration reference (depth-independent).

    Args:
        gyro: ``(B, R, 3)`` row gyroscope in the camera frame (rad/s).
        row_delay_s: seconds between rows (float or ``(B,)``).
        k: ``(B, 4)`` intrinsics.
        lut: ``(H, W)`` or ``(B, H, W)`` scan line of each pixel, or None (``lut[v, u] = v``, then
            ``width`` is required).
        width: image width when ``lut`` is None.

    Returns:
        ``(B, H, W, 2)``.
    """
    rot = gyro_row_rotations(gyro, row_delay_s)
    return rotation_only_flow(rot, k, lut=lut, W=width if lut is None else None)
