"""Turn a forward rolling-shutter -> global-shutter flow into a corrected (GS) image.

The forward flow ``F`` says where each RS pixel ``p`` lands in the GS image: ``q = p + F(p)``.
It is not onto (holes where the scene stretches) and not one-to-one (folds where it shrinks), so
the corrected image is made by a backward warp: GS pixel ``q`` reads the RS image at ``S(q)``,
the solution of ``S + F(S) = q``. Rolling-shutter flows are smooth, so ``S`` is solved at nodes
``k = 2^level`` pixels apart and interpolated in between:

1. **Block means** of ``F`` over ``k x k`` blocks, unknown values (NaN or inf) left out per
   component: sums over the block rows of the full-size flow, then a matrix product for the
   block columns on the 4x smaller result; where the flow holds unknown values, NaN-skipping
   sums of the values and of their counts.
2. **Fill** the blocks without any known value by push-pull interpolation (sums and counts are
   summed 2 x 2 up a pyramid until no block is empty; each level's mean is pushed down into the
   empty blocks of the finer one).
3. **Invert** by fixed-point iteration ``S <- q - F(S)`` (bilinear resampling of the block field)
   at the nodes: where the RS image folds (occlusion) it settles on one of the sources instead of
   averaging their displacements; where it stretches (holes) it reads the nearest flow, i.e. the
   hole is filled from its surroundings.
4. **Upsample** ``S`` from the nodes to every pixel: linear along the rows (on the small field),
   then one broadcast ``lerp`` between node rows with the weights ``r / k``, which writes the
   full-size result once. The nodes lie on the pixels ``k i`` (the last one on the last pixel,
   its value carried on to ``k i``), so the bilinear upsampling reproduces an affine ``S``
   exactly and the corner nodes sit on the corner pixels.
5. **Resample** the RS image bilinearly at ``S(q)`` (``grid_sample``).

Full-size work: the block sums, the upsampling's write and the resampling, on the CPU a few
frames at a time (``_chunk``). Everything is batched tensor code (no per-pixel or per-column
loop) and differentiable with respect to a float image and the flow.

Conventions: flows are ``(B, H, W, 2)`` in pixels, (du, dv) = (column, row) offsets, pixel centres
at integer coordinates; NaN flow = unknown (filled from the known neighbours).
"""

from __future__ import annotations

import math
from functools import lru_cache
from typing import NamedTuple

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from src.correction.sampling import pixel_to_grid

__all__ = ["correct_image"]

# pixels per chunk of the full-size work on the CPU (see _chunk): ~17 bytes each (the grid, the
# float image, the output), so one 320x256 frame or six 160x128 ones (on
# the 2-core machine of the benchmarks one frame was ~15 % faster than three, ~45 % than eight)
_CHUNK_PIXELS = 1 << 17


def _chunk(flow: torch.Tensor) -> int:
    """Frames per chunk of the full-size work: a few on the CPU (their temporaries then stay in
    the core's cache, and these small allocations are reused instead of being fetched from and
    returned to the system on every call, each page a fault), all of them on a GPU."""
    if flow.device.type != "cpu":
        return max(1, len(flow))
    return max(1, _CHUNK_PIXELS // (flow.shape[1] * flow.shape[2]))


class _Plan(NamedTuple):
    """The constants of one image size, block size, dtype and device (see :func:`_plan`)."""

    k: int
    pick: torch.Tensor  # (2, 2 k): sums the k (du, dv) pairs of a block row
    start: torch.Tensor  # (2, nh, nw): the nodes in the block field's normalised coordinates
    neg_scale: torch.Tensor  # (1, 2, 1, 1): minus pixels -> block field's normalised units
    base: torch.Tensor  # (2, nh, nw): the nodes in the image's normalised coordinates
    ratio: torch.Tensor  # (2, 1, 1): block field's normalised units -> the image's
    stretch: tuple[float, float]  # (rows, columns), see _node_positions
    weights: torch.Tensor  # (k, 1): r / k, the upsampling's weights within a node interval
    counts: torch.Tensor  # (2, 1, hb, wb): pixels per block (of a flow without unknown values)


def _node_positions(n: int, k: int) -> tuple[torch.Tensor, float]:
    """Node positions along an axis of ``n`` pixels: ``k i`` for ``i = 0 ... m - 2`` and the last
    pixel ``n - 1``, ``m = (n - 1) // k + 2`` (so ``k (m - 1) > n - 1``: the intervals of the
    regular nodes cover every pixel), and the factor ``k / (n - 1 - k (m - 2))`` that carries the
    last node's value on to the regular position ``k (m - 1)`` by linear extrapolation (1 where
    the last pixel is the node ``k (m - 2)`` itself: the last node then serves no pixel and stays
    at ``k (m - 1)``)."""
    m = (n - 1) // k + 2
    pos = torch.arange(m, dtype=torch.float64) * k
    gap = n - 1 - k * (m - 2)
    if gap == 0:
        return pos, 1.0
    pos[-1] = n - 1
    return pos, k / gap


@lru_cache(maxsize=32)
def _plan(h: int, w: int, k: int, dtype: torch.dtype, device: torch.device) -> _Plan:
    """The node grid and the other constants of ``h x w`` images and ``k x k`` blocks (cached:
    building them costs more tensor operations than the inversion itself)."""
    # normal tensors even when called under inference mode (they may later meet autograd)
    with torch.inference_mode(False), torch.no_grad():
        hb, wb = -(-h // k), -(-w // k)
        (v, stretch_v), (u, stretch_u) = _node_positions(h, k), _node_positions(w, k)
        nodes = torch.stack(torch.meshgrid(u, v, indexing="xy"), dim=-1)  # (nh, nw, 2): (u, v)
        one = nodes.new_ones(2)
        # pixels -> normalised coordinates of the block field, block centres at k i + (k - 1) / 2
        scale = (pixel_to_grid(one, hb, wb) + 1.0) / k
        image_scale = pixel_to_grid(one, h, w) + 1.0
        kw = {"dtype": dtype, "device": device}
        return _Plan(
            k=k,
            pick=torch.eye(2, **kw).repeat(1, k),
            start=pixel_to_grid((nodes - (k - 1) / 2) / k, hb, wb)
            .permute(2, 0, 1)
            .contiguous()
            .to(**kw),
            neg_scale=(-scale).view(1, 2, 1, 1).to(**kw),
            base=pixel_to_grid(nodes, h, w).permute(2, 0, 1).contiguous().to(**kw),
            ratio=(image_scale / scale).view(2, 1, 1).to(**kw),
            stretch=(stretch_v, stretch_u),
            weights=(torch.arange(k, dtype=torch.float64) / k).view(k, 1).to(**kw),
            counts=_block_pixels(h, hb, k)[:, None]
            .mul(_block_pixels(w, wb, k)[None])
            .expand(2, 1, hb, wb)
            .contiguous()
            .to(**kw),
        )


def _block_pixels(n: int, nb: int, k: int) -> torch.Tensor:
    """``(nb,)`` pixels of each ``k``-pixel block along an axis of ``n`` pixels (the last block
    of an ``n`` that is no multiple of ``k`` is shorter)."""
    return (n - torch.arange(nb, dtype=torch.float64) * k).clamp(max=k)


def _sum_rows(x: torch.Tensor, k: int, skip_nan: bool = True) -> torch.Tensor:
    """``(B, H, W, C)`` -> ``(B, ceil(H / k), W * C)``: sums over ``k`` rows, NaN-skipping with
    ``skip_nan`` (the last rows of an ``H`` that is no multiple of ``k`` form a shorter
    block)."""
    b, h, w, c = x.shape
    hk = h // k * k
    add = torch.nansum if skip_nan else torch.sum
    if hk == h:
        return add(x.reshape(b, h // k, k, w * c), 2)  # a view of x
    rows = [add(x[:, :hk].reshape(b, h // k, k, w * c), 2)]
    rows.append(add(x[:, hk:].reshape(b, 1, h - hk, w * c), 2))
    return torch.cat(rows, 1)


def _known_rows(nan: np.ndarray, k: int) -> np.ndarray:
    """``(B, H, W, C)`` NaN mask -> ``(B, ceil(H / k), W * C)`` known values per block row."""
    b, h, w, c = nan.shape
    m = nan.view(np.uint8).reshape(b, h, w * c)
    hk = h // k * k
    dt = np.uint8 if k < 256 else np.int32
    parts = [k - m[:, :hk].reshape(b, h // k, k, w * c).sum(2, dtype=dt)]
    if hk < h:
        parts.append((h - hk) - m[:, hk:].sum(1, keepdims=True, dtype=dt))
    return parts[0] if len(parts) == 1 else np.concatenate(parts, 1)


def _block_sums(flow: torch.Tensor, plan: _Plan, check: bool = True) -> torch.Tensor:
    """Sums and counts of the finite flow values over ``k x k`` blocks, per component.

    The rows of each block are summed on the full-size flow, its columns on the 4x smaller
    results by a matrix product (on the CPU faster than strided additions or a reduction over a
    middle axis of these two-channel fields). Unknown values are left out by ``nansum`` and
    counted: on the CPU from NumPy's NaN mask (``np.isnan`` is ~4x faster than ``torch.isnan``
    there; a flow without NaN takes plain sums and the blocks' pixel counts), elsewhere by
    ``clamp(1, 1)``, which keeps NaN. An inf makes a sum non-finite: the flow is then summed
    again with its infs made NaN (rare, so the check costs nothing in the usual case).

    Returns:
        ``(B, 4, ceil(H / k), ceil(W / k))`` channels-first: the sums of (du, dv), then their
        counts; blocks of the last row and column are completed with unknown pixels.
    """
    b, h, w, _ = flow.shape
    k = plan.k
    hb, wb = -(-h // k), -(-w // k)

    def columns(rows: torch.Tensor) -> torch.Tensor:  # (B, hb, W * 2) -> (2, B * hb * wb)
        if wb * k != w:
            rows = F.pad(rows, (0, 2 * (wb * k - w)))
        # (2, 2 k) @ (2 k, B hb wb): the long axis last suits the matrix product, and its result
        # is channels-first
        return plan.pick @ rows.view(-1, 2 * k).T

    if flow.device.type == "cpu":
        nan = np.isnan(flow.detach().numpy())
        if nan.any():
            sums = columns(_sum_rows(flow, k))
            counts = columns(torch.from_numpy(_known_rows(nan, k)).to(flow.dtype))
        else:
            sums = columns(_sum_rows(flow, k, skip_nan=False))
            counts = plan.counts.expand(-1, b, -1, -1).reshape(2, -1)
    else:
        sums = columns(_sum_rows(flow, k))
        with torch.no_grad():  # (clamp would pass the gradient of a 1.0)
            counts = columns(_sum_rows(flow.clamp(1.0, 1.0), k))
    both = torch.cat([sums, counts])  # (4, B hb wb)
    if check and not math.isfinite(float(sums.detach().sum())):
        flow = flow.masked_fill(~torch.isfinite(flow), math.nan)
        return _block_sums(flow, plan, check=False)
    return both.view(4, b, hb, wb).transpose(0, 1).contiguous()


def _fill(both: torch.Tensor) -> torch.Tensor:
    """Push-pull fill: ``(B, 2C, h, w)`` block sums and counts -> ``(B, C, h, w)`` block means.

    A block with a known value keeps its mean (counts are whole numbers, so the blend weight
    ``clamp(count, 0, 1)`` is 0 or 1); an empty block takes the bilinearly upsampled field of the
    next coarser level, whose blocks sum 2 x 2 blocks (an odd last row/column is completed with
    empty blocks). The pyramid stops at the first level without an empty block: the levels above
    it could change nothing. A field with no known value at all is 0.
    """
    c = both.shape[1] // 2
    levels = [both]
    while max(both.shape[-2:]) > 1 and float(both[:, c:].detach().min()) < 1.0:
        h, w = both.shape[-2:]
        if h % 2 or w % 2:
            both = F.pad(both, (0, w % 2, 0, h % 2))
        # 2 x 2 sums as two additions of strided views: on the CPU several times faster than
        # avg_pool2d (ceil_mode, divisor_override) on these small fields
        pairs = both[..., 0::2, :] + both[..., 1::2, :]
        both = pairs[..., 0::2] + pairs[..., 1::2]
        levels.append(both)
    field = both[:, :c] / both[:, c:].clamp_min(1.0)
    for fine in reversed(levels[:-1]):
        coarse = F.interpolate(field, size=fine.shape[-2:], mode="bilinear", align_corners=False)
        s, n = fine[:, :c], fine[:, c:]
        field = torch.lerp(coarse, s / n.clamp_min(1.0), n.clamp(0.0, 1.0))
    return field


def _stretch_last(x: torch.Tensor, dim: int, factor: float) -> torch.Tensor:
    """Extrapolate the last entry along ``dim`` from the last two by ``factor`` (see
    :func:`_node_positions`)."""
    if factor == 1.0:
        return x
    m = x.shape[dim]
    last = torch.lerp(x.narrow(dim, m - 2, 1), x.narrow(dim, m - 1, 1), factor)
    x.narrow(dim, m - 1, 1).copy_(last)  # in place: x is a fresh result of the caller
    return x


def _source_nodes(flow: torch.Tensor, iters: int, plan: _Plan) -> torch.Tensor:
    """Where the GS image reads the RS image, at the regular nodes ``(k j, k i)``.

    The fixed point ``S <- q - F(S)`` runs in ``grid_sample``'s normalised coordinates of the
    block field (two tensor operations per iteration), starting from ``S = q``: the first
    iteration gives the usual start ``S = q - F(q)``, so ``iters + 1`` resamplings in all. The
    last node row and column are solved on the last pixels and carried on to the regular grid.

    Returns:
        ``(B, 2, nh, nw)`` channels-first: ``S`` in ``grid_sample``'s normalised coordinates of
        the ``H x W`` image (``-1`` and ``+1`` at the first and last pixel centres).
    """
    neg_fwd = _fill(_block_sums(flow, plan)) * plan.neg_scale
    # the grids are channels-last views of channels-first sums (a contiguous addition;
    # grid_sample reads such a view as fast as a contiguous grid)
    start = plan.start.permute(1, 2, 0).expand(flow.shape[0], -1, -1, -1)
    step = F.grid_sample(neg_fwd, start, padding_mode="border", align_corners=True)
    for _ in range(iters):
        grid = (plan.start + step).permute(0, 2, 3, 1)
        step = F.grid_sample(neg_fwd, grid, padding_mode="border", align_corners=True)
    src = torch.addcmul(plan.base, step, plan.ratio)  # S = q + step / scale, normalised
    return _stretch_last(_stretch_last(src, 2, plan.stretch[0]), 3, plan.stretch[1])


def _node_rows(nodes: torch.Tensor, plan: _Plan, w: int) -> tuple[torch.Tensor, torch.Tensor]:
    """``(B, C, nh, nw)`` values at the nodes ``(k j, k i)`` -> linear along the node rows (on
    the small field) to the ``w`` pixel columns: the node rows ``0 ... nh - 2`` and ``1 ... nh -
    1`` as ``(B, C, nh - 1, 1, w)`` views, for :func:`_upsample_rows`."""
    b, c, nh, nw = nodes.shape
    wide = (nw - 1) * plan.k + 1
    rows = F.interpolate(nodes.reshape(b, c * nh, nw), size=wide, mode="linear", align_corners=True)
    rows = rows.view(b, c, nh, 1, wide)[..., :w]
    return rows[:, :, :-1], rows[:, :, 1:]


def _upsample_rows(lo: torch.Tensor, hi: torch.Tensor, plan: _Plan, h: int) -> torch.Tensor:
    """:func:`_node_rows`' result -> ``(B, h, w, C)``, bilinear from the nodes: a single
    broadcast ``lerp`` between consecutive node rows, which writes the full-size result once.
    It is a channels-last view of a channels-first tensor (``grid_sample`` reads it as fast as
    a contiguous grid)."""
    b, c, m, _, w = lo.shape
    full = torch.lerp(lo, hi, plan.weights.to(lo.dtype)).view(b, c, m * plan.k, w)
    return (full if m * plan.k == h else full[:, :, :h]).permute(0, 2, 3, 1)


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
        flow: ``(B, H, W, 2)`` forward RS->GS flows (NaN = unknown, filled from the known
            neighbours; inf counts as unknown too).
        iters: fixed-point iterations of the inversion after the start ``S = q - F(q)`` (a fixed
            count keeps the result deterministic). The error shrinks by the flow's gradient per
            iteration; on 32 simulated 320x256 frames (``python -m src.bench target=rectify``)
            99 % of the nodes are within 0.12 / 0.004 px of the converged inverse after 2 / 4
            iterations (the rest: folds, where the iteration alternates between two sources).
        level: the inversion's nodes are ``2^level`` px apart (0 = every pixel). On those frames
            levels 0, 1, 2 give the same PSNR / SSIM against the true GS1 image (29.26 dB /
            0.953); level 3 0.007 dB and 0.0002 less.
        padding: what a GS pixel whose source lies outside the RS image reads: ``"border"``
            (the nearest edge pixel: closer to the unseen content than black; 27.1 vs 22.4 dB
            PSNR against the true GS1 on 8 simulated frames) or ``"zeros"``.

    Returns:
        The corrected images, same shape and dtype as ``image`` (uint8 is rounded to nearest).
        Pixels whose source lies outside the RS image follow ``padding``.
    """
    if flow.ndim != 4 or flow.shape[-1] != 2:
        raise ValueError(
            f"correct_image: flow must have shape (B, H, W, 2), got {tuple(flow.shape)}"
        )
    if not flow.is_floating_point():
        raise ValueError(f"correct_image: flow must be a floating-point tensor, got {flow.dtype}")
    if level < 0 or iters < 0:
        raise ValueError(f"correct_image: level and iters must be >= 0, got {level} and {iters}")
    squeeze = image.ndim == 3
    img = image[:, None] if squeeze else image
    if img.ndim != 4 or img.shape[0] != flow.shape[0] or img.shape[-2:] != flow.shape[1:3]:
        raise ValueError(
            f"correct_image: image must be (B, H, W) or (B, C, H, W) matching flow "
            f"{tuple(flow.shape)}, got {tuple(image.shape)}"
        )
    work_dtype = flow.dtype if not img.is_floating_point() else img.dtype
    h, w = flow.shape[1:3]
    k = 2 ** min(level, max(h, w).bit_length())  # no block beyond the image's size
    plan = _plan(h, w, k, flow.dtype, flow.device)
    lo, hi = _node_rows(_source_nodes(flow, iters, plan).to(work_dtype), plan, w)
    # the full-size part a few frames at a time on the CPU (see _chunk); uint8 results go
    # straight into the output, rounded to nearest (bilinear weights are convex, so the values
    # lie in [0, 255] up to float error); on the CPU by OpenCV's conversion, 3x faster than
    # torch's (an integer result has no gradient anyway)
    chunk = _chunk(flow)
    u8 = image.dtype == torch.uint8
    result = torch.empty(img.shape, dtype=torch.uint8, device=img.device) if u8 else None
    outs = []
    for i in range(0, len(flow), chunk):
        j = slice(i, i + chunk)
        grid = _upsample_rows(lo[j], hi[j], plan, h)
        out = F.grid_sample(
            img[j].to(work_dtype), grid, mode="bilinear", padding_mode=padding, align_corners=True
        )
        if not u8:
            outs.append(out)
        elif out.device.type == "cpu":
            rows = out.shape[0] * out.shape[1] * h
            cv2.convertScaleAbs(
                out.detach().numpy().reshape(rows, w), dst=result[j].numpy().reshape(rows, w)
            )
        else:
            result[j].copy_(out.add_(0.5))  # truncation of value + 0.5
    if not u8:
        result = outs[0] if len(outs) == 1 else torch.cat(outs)
    return result[:, 0] if squeeze else result
