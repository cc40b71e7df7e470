"""Turn a forward rolling-shutter -> global-shutter flow into a corrected (GS) image.

The forward flow ``F`` says where each RS pixel ``p`` lands in the GS image: ``q = p + F(p)``.
It is not onto (holes where the scene stretches) and not one-to-one (folds where it shrinks), so
the corrected image is made by a backward warp with the inverted flow ``G`` (``G(q)`` = where to
read the RS image, minus ``q``):

1. **Fill** the unknown (NaN) pixels of ``F`` by push-pull interpolation (normalised convolution
   on an image pyramid: the weighted sums are pooled 2x2 down to one pixel, and each level's
   estimate is blended into the finer one where the finer level has less than unit weight).
2. **Invert** by fixed-point iteration ``G(q) <- -F(q + G(q))`` (bilinear resampling of ``F``):
   where the RS image folds (occlusion) it settles on one of the sources instead of averaging
   their displacements; where it stretches (holes) it reads the nearest flow, i.e. the hole is
   filled from its surroundings. Rolling-shutter flows are smooth, so the inversion can run on a
   coarser level of the push-pull pyramid (``level``) and be upsampled bilinearly.
3. **Resample** the RS image bilinearly at ``q + G(q)``.

Everything is batched tensor code (no per-pixel or per-column loop).

Conventions: flows are ``(B, H, W, 2)`` in pixels, (du, dv) = (column, row) offsets, pixel centres
at integer coordinates; NaN flow = unknown (filled from the known neighbours).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from src.correction.sampling import inside_image, sample_bilinear
from src.geometry import pixel_grid

__all__ = ["correct_image", "invert_flow", "push_pull_fill"]


def _check_flow(flow: torch.Tensor, fn: str) -> None:
    if flow.ndim != 4 or flow.shape[-1] != 2:
        raise ValueError(f"{fn}: flow must have shape (B, H, W, 2), got {tuple(flow.shape)}")
    if not flow.is_floating_point():
        raise ValueError(f"{fn}: flow must be a floating-point tensor, got {flow.dtype}")


def _pull(
    sums: torch.Tensor, weight: torch.Tensor, first: int = 0
) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The pull pyramid: 2x2 sums (ceil mode keeps an odd last row/column) down to one pixel.

    With ``first > 0`` the list starts at level ``first`` (one ``2^first`` pooling of the full
    size instead of ``first`` passes; the finer levels are not needed there), so its index ``i``
    is level ``first + i``.
    """
    c = sums.shape[1]
    both = torch.cat([sums, weight], dim=1)
    if first > 0:
        k = 2**first
        both = F.avg_pool2d(both, k, ceil_mode=True) * (k * k)
    pyramid = [(both[:, :c], both[:, c:])]
    while max(both.shape[-2:]) > 1:
        both = F.avg_pool2d(both, 2, ceil_mode=True) * 4  # one pooling for values and weights
        pyramid.append((both[:, :c], both[:, c:]))
    return pyramid


def _push(
    pyramid: list[tuple[torch.Tensor, torch.Tensor]],
    stop: int = 0,
    field: torch.Tensor | None = None,
    start: int | None = None,
) -> torch.Tensor:
    """Push from level ``start`` (default: the top; ``field`` = the field there) to ``stop``."""
    start = len(pyramid) - 1 if start is None else start
    if field is None:
        s, wt = pyramid[start]
        field = s / wt.clamp_min(1e-12)
    for s, wt in reversed(pyramid[stop:start]):
        coarse = F.interpolate(field, size=s.shape[-2:], mode="bilinear", align_corners=False)
        alpha = wt.clamp(0.0, 1.0)
        field = alpha * (s / wt.clamp_min(1e-12)) + (1.0 - alpha) * coarse
    return field


def push_pull_fill(sums: torch.Tensor, weight: torch.Tensor, level: int = 0) -> torch.Tensor:
    """Fill a sparse weighted field everywhere by push-pull interpolation.

    Args:
        sums: ``(B, C, H, W)`` weighted sums of the values (``weight * value`` accumulated).
        weight: ``(B, 1, H, W)`` non-negative sums of weights; 0 marks a hole.
        level: return the field at pyramid level ``level`` (size ``ceil(H / 2^level)``...; 0 =
            full size).

    Returns:
        ``(B, C, H', W')`` the field: ``sums / weight`` where ``weight >= 1``, a blend with the
        coarser level's estimate where ``0 < weight < 1``, the coarser estimate in holes. An image
        with no weight at all returns zeros.
    """
    if sums.ndim != 4 or weight.shape != (sums.shape[0], 1, *sums.shape[2:]):
        raise ValueError(
            f"push_pull_fill: sums must be (B, C, H, W) and weight (B, 1, H, W), got "
            f"{tuple(sums.shape)} and {tuple(weight.shape)}"
        )
    return _push(_pull(sums, weight), stop=level)


def _fixed_point(fwd: torch.Tensor, inverse: torch.Tensor, iters: int) -> torch.Tensor:
    """``iters`` times ``G <- -F(q + G)``; ``fwd`` (B, 2, h, w), ``inverse`` (B, h, w, 2)."""
    b, _, h, w = fwd.shape
    grid = pixel_grid(h, w, dtype=fwd.dtype, device=fwd.device).expand(b, h, w, 2)
    for _ in range(iters):
        inverse = -sample_bilinear(fwd, grid + inverse, padding="border").permute(0, 2, 3, 1)
    return inverse


def _inverse(
    flow: torch.Tensor, iters: int, level: int, refine: bool = True
) -> tuple[torch.Tensor, torch.Tensor | None, torch.Tensor]:
    """Backward flow ``(B, H, W, 2)``, the filled forward flow ``(B, 2, H, W)`` and the weights."""
    h, w = flow.shape[1:3]
    fl = flow.permute(0, 3, 1, 2)
    weight = torch.isfinite(fl).all(dim=1, keepdim=True).to(flow.dtype)
    sums = torch.nan_to_num(fl, nan=0.0, posinf=0.0, neginf=0.0) * weight
    level = min(level, (max(h, w) - 1).bit_length())  # the top of the pyramid is one pixel
    if level > 0 and not refine:
        # only the levels from `level` up are used: pool straight to it
        coarse = _push(_pull(sums, weight, first=level), stop=0)
        scale = float(2**level)
        inv_c = _fixed_point(coarse / scale, -(coarse / scale).permute(0, 2, 3, 1), iters)
        up = F.interpolate(
            inv_c.permute(0, 3, 1, 2), size=(h, w), mode="bilinear", align_corners=False
        )
        return (up * scale).permute(0, 2, 3, 1), None, weight
    if level == 0 and bool((weight > 0).all()):
        return _fixed_point(sums, -flow, iters), sums, weight
    pyramid = _pull(sums, weight)
    coarse = _push(pyramid, stop=level)
    fwd = _push(pyramid, stop=0, field=coarse, start=level)
    if level == 0:
        return _fixed_point(fwd, -fwd.permute(0, 2, 3, 1), iters), fwd, weight
    # invert at 1 / 2^level of the size (in that level's pixel units), upsample, and refine once
    # at full size: rolling-shutter flows are smooth, so the coarse inverse is nearly exact
    scale = float(2**level)
    inv_c = _fixed_point(coarse / scale, -(coarse / scale).permute(0, 2, 3, 1), iters)
    up = F.interpolate(inv_c.permute(0, 3, 1, 2), size=(h, w), mode="bilinear", align_corners=False)
    return _fixed_point(fwd, (up * scale).permute(0, 2, 3, 1), 1), fwd, weight


def invert_flow(
    flow: torch.Tensor, iters: int = 4, tol: float = 0.05, level: int = 0
) -> tuple[torch.Tensor, torch.Tensor]:
    """Invert a forward flow by fixed-point iteration, after filling its unknown pixels.

    The backward flow ``G`` solves ``G(q) = -F(q + G(q))`` (the RS pixel ``p = q + G(q)`` lands on
    ``q``). Starting from ``G = -F``, each iteration resamples ``F`` bilinearly at ``q + G``; the
    error shrinks by the flow's gradient (a few 1e-2 for rolling-shutter flows) per iteration, so a
    few iterations reach float precision. NaN (unknown) pixels of ``F`` are filled first by
    push-pull interpolation of the known ones, so ``G`` is defined everywhere.

    Args:
        flow: ``(B, H, W, 2)`` forward flow (RS pixel -> GS position minus RS position); NaN =
            unknown.
        iters: fixed-point iterations (a fixed count keeps the result deterministic).
        tol: a GS pixel counts as ``covered`` when ``|q + G(q) + F(q + G(q)) - q| < tol`` px and
            its source is inside the RS image and has a known flow.
        level: invert at ``1 / 2^level`` of the size (push-pull level ``level``), upsample
            bilinearly and refine with one full-size iteration: about ``4^level`` times less
            work, exact for smooth flows, slightly smoothed across depth edges. 0 = full size.

    Returns:
        ``(inverse, covered)``: ``(B, H, W, 2)`` the backward flow (GS pixel ``q`` reads the RS
        image at ``q + G(q)``); ``(B, H, W)`` bool (false = filled: no RS pixel with a known flow
        lands there).
    """
    _check_flow(flow, "invert_flow")
    h, w = flow.shape[1:3]
    inverse, fwd, weight = _inverse(flow, iters, level)
    src = pixel_grid(h, w, dtype=flow.dtype, device=flow.device) + inverse
    landed = -sample_bilinear(fwd, src, padding="border").permute(0, 2, 3, 1)
    diff = landed - inverse
    residual = torch.hypot(diff[..., 0], diff[..., 1])  # (norm(dim=-1) is slow on CPU here)
    src_known = sample_bilinear(weight, src)[:, 0] > 0.999
    covered = (residual < tol) & inside_image(src, h, w) & src_known
    return inverse.contiguous(), covered


def correct_image(
    image: torch.Tensor,
    flow: torch.Tensor,
    iters: int = 4,
    level: int = 2,
    padding: str = "border",
) -> torch.Tensor:
    """Warp RS images into GS images with their forward RS->GS flows.

    Args:
        image: ``(B, H, W)`` or ``(B, C, H, W)`` RS images, uint8 or float.
        flow: ``(B, H, W, 2)`` forward RS->GS flows (NaN = unknown).
        iters, level: of :func:`invert_flow`; with ``level > 0`` the coarse inverse is
            upsampled without the full-size refinement (level 2: the inversion runs at a quarter
            of the size; on simulated rolling-shutter frames the PSNR against the true GS1 image
            is the same as at full size to 0.01 dB, at about half the cost).
        padding: what a GS pixel whose source lies outside the RS image reads: ``"border"``
            (the nearest edge pixel: closer to the unseen content than black; 27.1 vs 22.4 dB
            PSNR against the true GS1 on 8 simulated frames) or ``"zeros"``.

    Returns:
        The corrected images, same shape and dtype as ``image`` (uint8 is rounded and clipped).
        Pixels whose source lies outside the RS image follow ``padding``.
    """
    _check_flow(flow, "correct_image")
    squeeze = image.ndim == 3
    img = image[:, None] if squeeze else image
    if img.ndim != 4 or img.shape[0] != flow.shape[0] or img.shape[-2:] != flow.shape[1:3]:
        raise ValueError(
            f"correct_image: image must be (B, H, W) or (B, C, H, W) matching flow "
            f"{tuple(flow.shape)}, got {tuple(image.shape)}"
        )
    h, w = flow.shape[1:3]
    inverse, _, _ = _inverse(flow, iters, level, refine=False)
    src = pixel_grid(h, w, dtype=flow.dtype, device=flow.device) + inverse
    work_dtype = flow.dtype if not img.is_floating_point() else img.dtype
    out = sample_bilinear(img.to(work_dtype), src.to(work_dtype), padding=padding)
    if image.dtype == torch.uint8:
        out = out.round().clamp(0, 255).to(torch.uint8)
    else:
        out = out.to(image.dtype)
    return out[:, 0] if squeeze else out
