"""Steps 6 and 8: RS -> GS1 flow by projection with the triangulated depth and the row poses,
and its constant-velocity variant (the paper's ``gt_cv``).

Both go through ``src.geometry.rs_to_gs_flow``, the function the training loss uses, so the
ground truth and the loss project identically. NaN depth gives NaN flow.
"""

from __future__ import annotations

import torch

from src.geometry import constant_velocity_row_poses, rs_to_gs_flow

__all__ = ["constant_velocity_flow", "gs1_flow"]


def gs1_flow(
    depth: torch.Tensor, row_poses: torch.Tensor, k: torch.Tensor, lut: torch.Tensor
) -> torch.Tensor:
    """Ground-truth RS -> GS1 flow.

    Args:
        depth: ``(B, H, W)`` z-depth of each RS pixel in its row's camera frame (NaN = unknown).
        row_poses: ``(B, H, 6)`` row poses ``T_v`` (processed-format convention).
        k: ``(B, 4)`` rectified cam1 intrinsics.
        lut: ``(H, W)`` int64 scan-line LUT.

    Returns:
        ``(B, H, W, 2)`` flow (du, dv), NaN where the depth is unknown.
    """
    return rs_to_gs_flow(depth, row_poses, k, lut)


def constant_velocity_flow(
    depth: torch.Tensor, row_poses: torch.Tensor, k: torch.Tensor, lut: torch.Tensor
) -> torch.Tensor:
    """Flow under the constant-velocity model ``T_v = (v / (H - 1)) xi``, ``xi`` = last row's pose.

    Args and returns as :func:`gs1_flow`.
    """
    cv_poses = constant_velocity_row_poses(row_poses[:, -1], row_poses.shape[1])
    return rs_to_gs_flow(depth, cv_poses, k, lut)
