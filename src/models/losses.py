"""Training losses: the paper's pose loss and EPE loss (RsPoseNet, VelocityNet), masked L1 (depth).

Conventions: network outputs are row poses scaled by ``POSE_SCALE`` = 10; ground-truth row poses
are in metres / radians. ``T_v`` maps a point from the camera frame at row v's time into the frame
at row 0's time (GS1). Flows are ``(B, H, W, 2)`` (du, dv) in pixels.
"""

from __future__ import annotations

import torch

from src.formats.processed import POSE_SCALE
from src.geometry import rs_to_gs_flow

__all__ = ["endpoint_error", "epe_loss", "masked_l1", "pose_loss", "predicted_flow"]


def endpoint_error(flow_a: torch.Tensor, flow_b: torch.Tensor) -> torch.Tensor:
    """Per-pixel Euclidean distance of two flows: ``(..., 2), (..., 2) -> (...)``."""
    return torch.linalg.vector_norm(flow_a - flow_b, dim=-1)


def pose_loss(pred: torch.Tensor, pose_gt: torch.Tensor, scale: float = POSE_SCALE) -> torch.Tensor:
    """Paper's pose loss: mean over images and rows of ``||scale * pose_gt - pred||_2``.

    Args:
        pred: ``(B, R, 6)`` predicted row poses, already scaled by ``scale``.
        pose_gt: ``(B, R, 6)`` ground-truth row poses (metres, radians).
    """
    if pred.shape != pose_gt.shape or pred.shape[-1] != 6:
        raise ValueError(
            f"pose_loss: pred and pose_gt must both be (B, R, 6), "
            f"got {tuple(pred.shape)}, {tuple(pose_gt.shape)}"
        )
    return torch.linalg.vector_norm(scale * pose_gt.to(pred.dtype) - pred, dim=-1).mean()


def predicted_flow(
    pred: torch.Tensor,
    depth: torch.Tensor,
    depth_mask: torch.Tensor,
    intrinsics: torch.Tensor,
    lut: torch.Tensor,
    scale: float = POSE_SCALE,
) -> torch.Tensor:
    """RS -> GS1 flow of predicted row poses with a given depth (paper Eq. 4).

    Args:
        pred: ``(B, R, 6)`` predicted row poses scaled by ``scale`` (divided by it here).
        depth: ``(B, H, W)`` z-depth; values where ``depth_mask`` is False are ignored.
        depth_mask: ``(B, H, W)`` bool, True where the depth is known.
        intrinsics: ``(B, 4)`` fx, fy, cx, cy.
        lut: ``(B, H, W)`` or ``(H, W)`` integer scan line of each pixel.

    Returns:
        ``(B, H, W, 2)`` flow; finite everywhere (unknown depth is replaced by 1 before the
        projection so that masked pixels stay finite and carry no NaN into gradients).
    """
    d = torch.where(depth_mask, depth, torch.ones_like(depth)).to(pred.dtype)
    return rs_to_gs_flow(d, pred / scale, intrinsics.to(pred.dtype), lut)


def epe_loss(
    pred: torch.Tensor,
    depth: torch.Tensor,
    depth_mask: torch.Tensor,
    flow_gt: torch.Tensor,
    flow_mask: torch.Tensor,
    intrinsics: torch.Tensor,
    lut: torch.Tensor,
    scale: float = POSE_SCALE,
) -> torch.Tensor:
    """Paper's EPE loss: mean over every valid pixel of the batch of ``||flow(pred) - flow_gt||_2``.

    The predicted flow projects each pixel with its ground-truth depth and the predicted pose of
    its scan line (``pred[lut[v, u]] / scale``), see :func:`predicted_flow`. A pixel is valid when
    both its depth and its ground-truth flow are known.

    Args:
        pred: ``(B, R, 6)`` predicted row poses scaled by ``scale``.
        depth, depth_mask: ``(B, H, W)`` float and bool.
        flow_gt, flow_mask: ``(B, H, W, 2)`` float and ``(B, H, W)`` bool.
        intrinsics: ``(B, 4)``; lut: ``(B, H, W)`` or ``(H, W)``.

    Returns:
        scalar; 0 if no pixel is valid.
    """
    flow = predicted_flow(pred, depth, depth_mask, intrinsics, lut, scale)
    valid = depth_mask & flow_mask
    gt = torch.where(valid[..., None], flow_gt.to(flow.dtype), torch.zeros_like(flow))
    err = torch.where(valid, endpoint_error(flow, gt), torch.zeros_like(flow[..., 0]))
    return err.sum() / valid.sum().clamp(min=1)


def masked_l1(pred: torch.Tensor, target: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """Mean absolute error over the pixels where ``mask`` is True: ``(B, H, W)`` x3 -> scalar
    (0 if none)."""
    target = torch.where(mask, target, pred.detach()).to(pred.dtype)
    return torch.where(
        mask, (pred - target).abs(), torch.zeros_like(pred)
    ).sum() / mask.sum().clamp(min=1)
