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
   filled from its surroundings. Rolling-shutter flows are smooth, so the inversion can run on
   ``2^level``-pixel blocks, at nodes whose bilinear upsampling reproduces the pixel grid exactly.
3. **Resample** the RS image bilinearly at ``q + G(q)``.

Everything is batched tensor code (no per-pixel or per-column loop).

Conventions: flows are ``(B, H, W, 2)`` in pixels, (du, dv) = (column, row) offsets, pixel centres
at integer coordinates; NaN flow = unknown (filled from the known neighbours).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from src.correction.sampling import inside_image, pixel_to_grid, sample_bilinear
from src.geometry import pixel_grid

__all__ = ["correct_image", "invert_flow", "push_pull_fill"]


def _check_flow(flow: torch.Tensor, fn: str) -> None:
    if flow.ndim != 4 or flow.shape[-1] != 2:
        raise ValueError(f"{fn}: flow must have shape (B, H, W, 2), got {tuple(flow.shape)}")
    if not flow.is_floating_point():
        raise ValueError(f"{fn}: flow must be a floating-point tensor, got {flow.dtype}")


def _pull(sums: torch.Tensor, weight: torch.Tensor) -> list[tuple[torch.Tensor, torch.Tensor]]:
    """The pull pyramid: 2x2 sums (ceil mode keeps an odd last row/column) down to one pixel."""
    c = sums.shape[1]
    both = torch.cat([sums, weight], dim=1)
    pyramid = [(both[:, :c], both[:, c:])]
    while max(both.shape[-2:]) > 1:
        both = F.avg_pool2d(both, 2, ceil_mode=True) * 4  # one pooling for values and weights
        pyramid.append((both[:, :c], both[:, c:]))
    return pyramid


def _push(pyramid: list[tuple[torch.Tensor, torch.Tensor]], stop: int = 0) -> torch.Tensor:
    """Push the pull pyramid's estimate from its top (one pixel) down to level ``stop``."""
    s, wt = pyramid[-1]
    field = s / wt.clamp_min(1e-12)
    for s, wt in reversed(pyramid[stop:-1]):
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


def _fixed_point(
    fwd: torch.Tensor, inverse: torch.Tensor, iters: int, grid: torch.Tensor | None = None
) -> torch.Tensor:
    """``iters`` times ``G <- -F(q + G)``; ``fwd`` (B, 2, h, w), ``inverse`` (B, h', w', 2) at the
    points ``q`` = ``grid`` (h', w', 2) in ``fwd``'s pixel coordinates (default: its pixels).

    Iterates in ``grid_sample``'s normalised coordinates (two tensor operations per iteration).
    """
    b, _, h, w = fwd.shape
    if grid is None:
        grid = pixel_grid(h, w, dtype=fwd.dtype, device=fwd.device)
    scale = pixel_to_grid(grid.new_ones(2), h, w) + 1.0  # pixels -> normalised units
    neg_fwd = fwd * -scale.view(1, 2, 1, 1)
    base = pixel_to_grid(grid, h, w).expand(b, *grid.shape[-3:])
    inverse = inverse * scale
    for _ in range(iters):
        inverse = F.grid_sample(
            neg_fwd, base + inverse, mode="bilinear", padding_mode="border", align_corners=True
        ).permute(0, 2, 3, 1)
    return inverse / scale


def _block_sum(x: torch.Tensor, k: int, pad_value: float) -> torch.Tensor:
    """``(B, H, W, C)`` -> ``(B, ceil(H / k), ceil(W / k), C)`` sums over ``k x k`` blocks.

    The last blocks are completed with ``pad_value``. Written as ``k - 1`` in-place additions of
    strided views per axis: on the CPU several times faster than ``avg_pool2d`` or ``sum`` over
    the block axes for these few-channel, channels-last fields.
    """
    b, h, w, c = x.shape
    hp, wp = -(-h // k) * k, -(-w // k) * k
    if (hp, wp) != (h, w):
        x = F.pad(x, (0, 0, 0, wp - w, 0, hp - h), value=pad_value)
    rows = x.reshape(b, hp // k, k, wp * c)
    acc = rows[:, :, 0].clone()
    for i in range(1, k):
        acc += rows[:, :, i]
    cols = acc.view(b, hp // k, wp // k, k, c)
    out = cols[:, :, :, 0].clone()
    for i in range(1, k):
        out += cols[:, :, :, i]
    return out


def _source_nodes(flow: torch.Tensor, iters: int, level: int) -> torch.Tensor:
    """Where the GS image reads the RS image, at nodes about ``2^level`` px apart.

    The forward flow is box-summed over ``2^level`` blocks (unknown pixels left out, per
    component), filled by push-pull and inverted by fixed-point iteration at ``(h', w')`` nodes
    spanning the image from its first to its last pixel centre, so that bilinear upsampling with
    ``align_corners=True`` (:func:`_upsample_nodes`) reproduces the pixel grid exactly and the
    only full-size work is the block sums and that upsampling.

    Returns:
        ``(B, h', w', 2)`` RS pixel coordinates ``q + G(q)`` of the nodes ``q``.
    """
    b, h, w, _ = flow.shape
    k = 2 ** min(level, (max(h, w) - 1).bit_length())  # no block beyond the image's size
    sums = _block_sum(torch.nan_to_num(flow, nan=0.0, posinf=0.0, neginf=0.0), k, 0.0)
    unknown = _block_sum(torch.nan_to_num_(flow * 0.0, nan=1.0), k, 1.0)  # inf * 0 is NaN too
    # (channels-first contiguous copies of these small fields: bilinear upsampling and pooling of
    # channels-last tensors take a several times slower path on the CPU)
    sums = sums.permute(0, 3, 1, 2).contiguous()
    weight = (k * k - unknown).permute(0, 3, 1, 2).contiguous()
    fwd = _push(_pull(sums, weight)) / k  # in block units
    nh, nw = -(-(h - 1) // k) + 1, -(-(w - 1) // k) + 1
    kw = {"dtype": flow.dtype, "device": flow.device}
    v, u = torch.meshgrid(
        torch.linspace(0, h - 1, nh, **kw), torch.linspace(0, w - 1, nw, **kw), indexing="ij"
    )
    nodes = torch.stack([u, v], dim=-1)
    # block i holds the pixels k i ... k i + k - 1 (centre k i + (k - 1) / 2); from G = 0 the
    # first iteration gives the usual start G = -F
    start = torch.zeros(b, nh, nw, 2, **kw)
    inverse = _fixed_point(fwd, start, iters + 1, grid=(nodes - (k - 1) / 2) / k)
    return nodes + k * inverse


def _upsample_nodes(nodes: torch.Tensor, h: int, w: int) -> torch.Tensor:
    """``(B, h', w', C)`` node values -> ``(B, h, w, C)`` (bilinear, corner nodes on corners)."""
    x = nodes.permute(0, 3, 1, 2).contiguous()  # (see the note in _source_nodes)
    return F.interpolate(x, size=(h, w), mode="bilinear", align_corners=True).permute(0, 2, 3, 1)


def _inverse(
    flow: torch.Tensor, iters: int, level: int
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Backward flow ``(B, H, W, 2)``, the filled forward flow ``(B, 2, H, W)`` and the weights."""
    h, w = flow.shape[1:3]
    fl = flow.permute(0, 3, 1, 2)
    weight = torch.isfinite(fl).all(dim=1, keepdim=True).to(flow.dtype)
    sums = torch.nan_to_num(fl, nan=0.0, posinf=0.0, neginf=0.0) * weight
    if level == 0 and bool((weight > 0).all()):
        return _fixed_point(sums, -flow, iters), sums, weight
    fwd = _push(_pull(sums, weight))
    if level == 0:
        return _fixed_point(fwd, -fwd.permute(0, 2, 3, 1), iters), fwd, weight
    # invert at the nodes, upsample and refine once at full size: rolling-shutter flows are
    # smooth, so the coarse inverse is nearly exact
    grid = pixel_grid(h, w, dtype=flow.dtype, device=flow.device)
    start = _upsample_nodes(_source_nodes(flow, iters, level), h, w) - grid
    return _fixed_point(fwd, start, 1, grid=grid), fwd, weight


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
            upsampled without the full-size refinement. On 32 simulated 320x256 frames, against
            the true GS1 image, levels 0, 1, 2 give the same PSNR / SSIM (29.26 dB / 0.953) at
            9.3, 2.7 and 1.4 ms per frame (batches of 8, one CPU thread), level 3 0.006 dB less
            at 1.0 ms; from 2 iterations on the PSNR is the same to 0.01 dB.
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
    work_dtype = flow.dtype if not img.is_floating_point() else img.dtype
    h, w = flow.shape[1:3]
    grid = _upsample_nodes(pixel_to_grid(_source_nodes(flow, iters, level), h, w), h, w)
    grid = grid.to(work_dtype)
    out = F.grid_sample(
        img.to(work_dtype), grid, mode="bilinear", padding_mode=padding, align_corners=True
    )
    if image.dtype == torch.uint8:
        out = out.round_().clamp_(0, 255).to(torch.uint8)
    else:
        out = out.to(image.dtype)
    return out[:, 0] if squeeze else out
