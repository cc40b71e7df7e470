"""Bilinear sampling of images and vector fields at pixel coordinates (batched torch).

Conventions: pixel coordinates (u, v) = (column, row) with pixel centres at integer coordinates
(OpenCV's convention, as in ``src.geometry``); ``uv[..., 0]`` is u. A sample is bilinear between
the four neighbouring pixel centres; a coordinate outside ``[0, W-1] x [0, H-1]`` reads
``padding`` (zeros by default) and is reported as not inside.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

__all__ = ["inside_image", "pixel_to_grid", "sample_bilinear"]


def inside_image(uv: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Mask of coordinates that lie inside the image's pixel-centre rectangle.

    Args:
        uv: ``(..., 2)`` pixel coordinates (u, v); NaN counts as outside.
        height, width: image size.

    Returns:
        ``(...)`` bool, true where ``0 <= u <= W-1`` and ``0 <= v <= H-1``.
    """
    u, v = uv[..., 0], uv[..., 1]
    return (u >= 0) & (u <= width - 1) & (v >= 0) & (v <= height - 1)


def pixel_to_grid(uv: torch.Tensor, height: int, width: int) -> torch.Tensor:
    """Pixel coordinates -> ``grid_sample``'s normalised coordinates (``align_corners=True``).

    Args:
        uv: ``(..., 2)`` pixel coordinates (u, v) into an ``height x width`` image.

    Returns:
        ``(..., 2)``: ``-1`` at the first pixel centre, ``+1`` at the last (an axis of size 1 maps
        its only centre to ``-1``).
    """
    scale = uv.new_tensor([2.0 / max(width - 1, 1), 2.0 / max(height - 1, 1)])
    return uv * scale - 1.0


def sample_bilinear(image: torch.Tensor, uv: torch.Tensor, padding: str = "zeros") -> torch.Tensor:
    """Sample ``image`` at pixel coordinates ``uv``.

    Args:
        image: ``(B, C, H, W)`` float tensor.
        uv: ``(B, h, w, 2)`` pixel coordinates (u, v) into ``image`` (any output size h x w).
        padding: ``"zeros"`` or ``"border"`` (``torch.nn.functional.grid_sample``'s modes).

    Returns:
        ``(B, C, h, w)`` sampled values, same dtype as ``image``. NaN coordinates give NaN.
    """
    if image.ndim != 4:
        raise ValueError(
            f"sample_bilinear: image must have shape (B, C, H, W), got {tuple(image.shape)}"
        )
    if uv.ndim != 4 or uv.shape[-1] != 2 or uv.shape[0] != image.shape[0]:
        raise ValueError(
            f"sample_bilinear: uv must have shape (B, h, w, 2) with B={image.shape[0]}, "
            f"got {tuple(uv.shape)}"
        )
    grid = pixel_to_grid(uv, *image.shape[-2:]).to(image.dtype)
    return F.grid_sample(image, grid, mode="bilinear", padding_mode=padding, align_corners=True)
