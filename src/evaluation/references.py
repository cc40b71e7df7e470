"""Reference methods that need no training: gyroscope integration and oracle poses.

- **Gyro integration** (rotation-only): the row gyroscope (already in the rectified cam1 frame in
  the processed set) is integrated from row 0 over the row times; the row poses are pure rotations
  and the flow is the depth-independent homography flow ``K R_v K^-1``
  (``src.geometry.rotation_only_flow``). Exact for a rotating camera with noise-free gyro; blind
  to translation.
- **Oracle poses**: the ground-truth row poses with the *predicted* depth, i.e.
  ``src.geometry.rs_to_gs_flow(depth_pred, row_poses_gt, k, lut)``: the EPE that the depth errors
  alone cost (used directly by ``src.evaluation.pipeline``).

The integration itself (trapezoidal rule from row 0, conventions) is
:mod:`src.geometry.imu`, shared with the gyro prior of RsPoseNet.
"""

from __future__ import annotations

import torch

from src.geometry import rotation_only_flow
from src.geometry.imu import gyro_row_rotations

__all__ = ["gyro_flow", "gyro_row_rotations"]


def gyro_flow(
    gyro: torch.Tensor,
    row_dt: float | torch.Tensor,
    k: torch.Tensor,
    lut: torch.Tensor | None = None,
    width: int | None = None,
) -> torch.Tensor:
    """RS->GS1 flow of the gyro-integration reference (depth-independent).

    Args:
        gyro: ``(B, R, 3)`` row gyroscope in the camera frame (rad/s).
        row_dt: seconds between rows (float or ``(B,)``).
        k: ``(B, 4)`` intrinsics.
        lut: ``(H, W)`` or ``(B, H, W)`` scan line of each pixel, or None (``lut[v, u] = v``, then
            ``width`` is required).
        width: image width when ``lut`` is None.

    Returns:
        ``(B, H, W, 2)``.
    """
    rot = gyro_row_rotations(gyro, row_dt)
    return rotation_only_flow(rot, k, lut=lut, W=width if lut is None else None)
