"""Rolling-shutter (RS) geometry: per-row poses, RS -> global-shutter (GS1) projection and flow.

Conventions (processed-format spec)
- ``row_poses[b, r]`` is the pose 6-vector ``(t, axis-angle)`` of
  ``T_r = T_cam(row 0)^-1 T_cam(row r)``: it maps a point from the camera frame at row ``r``'s
  capture time into the frame at row 0's time. Row 0 is the identity; GS1 is a global-shutter
  camera at row 0's pose.
- The pose of pixel ``(u, v)`` is ``row_poses[b, lut[v, u]]`` (``lut`` = scan line of each pixel, in
  row-pose units; lens rectification moves pixels off their scan line). ``lut=None`` means
  ``lut[v, u] = v`` and needs ``R == H``.
- Projection of an RS pixel (paper Eq. 3/4): ``X = d K^-1 [u, v, 1]^T``, ``x = K (R X + t)``,
  ``uv_gs = x[:2] / x[2]``; the flow is ``uv_gs - (u, v)``. ``d`` is the z-depth of the pixel in the
  camera frame of its own row.
- Depth is not validated: a non-finite depth (NaN = unknown, or inf) gives NaN flow at that pixel
  only, and does not poison gradients w.r.t. poses and intrinsics (masked internally).

Cost: per row a 3x3 ``M = K R K^-1`` and ``c = K t`` are formed, then gathered per pixel
(one ``index_select``) as 12 contiguous ``(B, H, W)`` planes and applied with about 20 elementwise
ops; no loops over rows or pixels. On the CPU without autograd (the serving path) the same runs
over tiles of whole rows with in-place ops, 2.5-4x faster at 640 x 512 (``_project_tiles``).
"""

from __future__ import annotations

import math
from functools import lru_cache

import torch

from .camera import pixel_grid
from .checks import (
    check_index,
    check_intrinsics,
    check_positive_int,
    check_shape,
    check_tensor,
)
from .so3 import _axis_angle_to_matrix

__all__ = [
    "constant_velocity_row_poses",
    "rotation_only_flow",
    "rs_project",
    "rs_to_gs_flow",
]


def _check_lut(lut: torch.Tensor, B: int, R: int, fn: str) -> tuple[int, int]:
    """Validate an integer ``(H, W)`` or ``(B, H, W)`` LUT with values in ``[0, R)``; -> (H, W)."""
    if not isinstance(lut, torch.Tensor) or lut.dim() not in (2, 3):
        got = tuple(lut.shape) if isinstance(lut, torch.Tensor) else type(lut).__name__
        raise ValueError(f"{fn}: lut must have shape (H, W) or (B, H, W) with B={B}, got {got}")
    if lut.dim() == 3:
        check_shape("lut", lut, ("B", "H", "W"), {"B": B}, fn=fn)
    check_index("lut", lut, R, fn=fn)
    return int(lut.shape[-2]), int(lut.shape[-1])


@lru_cache(maxsize=16)
def _grid(H: int, W: int, dtype: torch.dtype, device: torch.device) -> torch.Tensor:
    """:func:`pixel_grid`, cached per size, dtype and device (it is rebuilt on every call
    otherwise); a normal tensor even when first asked for under inference mode (it may meet
    autograd later). Never modified in place."""
    with torch.inference_mode(False), torch.no_grad():
        return pixel_grid(H, W, dtype=dtype, device=device)


def _per_pixel(planes: torch.Tensor, lut: torch.Tensor | None) -> torch.Tensor:
    """Channel-first per-row values ``(C, B, R)`` -> per pixel ``(C, B, H, W)``.

    With ``lut=None`` the result is ``(C, B, R, 1)`` and broadcasts over the width. Channel-first
    keeps every channel a contiguous ``(B, H, W)`` plane, so the per-pixel arithmetic and its
    backward are plain elementwise ops (no strided slices, no zero-filled slice gradients).
    """
    if lut is None:
        return planes[..., None]
    C, B, R = planes.shape
    H, W = lut.shape[-2:]
    lut = lut.to(device=planes.device, dtype=torch.long)
    # index_select on the flattened (B * R) rows, also for a shared (H, W) lut (measured faster
    # than selecting along R per batch item), one contiguous plane at a time (on the CPU ~1.3x
    # faster than one selection along the last axis of all planes); its backward (index_add) is
    # fast on CPU and deterministic on CUDA under torch.use_deterministic_algorithms, unlike
    # advanced indexing.
    offset = torch.arange(B, device=lut.device)[:, None, None] * R
    flat = (lut + offset).reshape(-1)  # (H, W) lut broadcasts to (B, H, W)
    rows = planes.reshape(C, B * R)
    if torch.is_grad_enabled() and planes.requires_grad:
        return torch.stack([p.index_select(0, flat) for p in rows.unbind(0)]).reshape(C, B, H, W)
    out = planes.new_empty(C, flat.numel())  # without autograd: straight into the result
    for p, o in zip(rows.unbind(0), out.unbind(0), strict=True):
        torch.index_select(p, 0, flat, out=o)
    return out.reshape(C, B, H, W)


def _row_maps(rotvec: torch.Tensor, t: torch.Tensor | None, k: torch.Tensor) -> torch.Tensor:
    """Per row ``M = K R K^-1`` (9, row-major) and ``c = K t`` (3), as planes ``(9|12, B, R)``."""
    fx, fy, cx, cy = (c[:, None] for c in k.unbind(-1))  # (B, 1)
    rot = _axis_angle_to_matrix(rotvec)  # (B, R, 3, 3)
    # K R K^-1 with K^-1 = [[1/fx, 0, -cx/fx], [0, 1/fy, -cy/fy], [0, 0, 1]], written out.
    kr = torch.stack(
        [
            fx[..., None] * rot[..., 0, :] + cx[..., None] * rot[..., 2, :],
            fy[..., None] * rot[..., 1, :] + cy[..., None] * rot[..., 2, :],
            rot[..., 2, :],
        ],
        dim=-2,
    )  # K R, (B, R, 3, 3)
    col0 = kr[..., 0] / fx[..., None]
    col1 = kr[..., 1] / fy[..., None]
    col2 = kr[..., 2] - col0 * cx[..., None] - col1 * cy[..., None]
    m = torch.stack([col0, col1, col2], dim=-1).flatten(-2)  # (B, R, 9), m[3 i + j] = M[i, j]
    if t is not None:
        c = torch.stack(
            [fx * t[..., 0] + cx * t[..., 2], fy * t[..., 1] + cy * t[..., 2], t[..., 2]], -1
        )
        m = torch.cat([m, c], dim=-1)
    return m.movedim(-1, 0).contiguous()


def _project_planes(
    planes: torch.Tensor, grid: torch.Tensor, depth: torch.Tensor | None
) -> tuple[torch.Tensor, torch.Tensor]:
    """``x = d M [u, v, 1]^T + c`` (or ``M [u, v, 1]^T`` without depth) from per-pixel planes
    ``(9|12, B, H, W|1)`` and grid ``(H, W, 2)``; returns ``(x[:2] / x[2] (B, H, W, 2), x[2])``."""
    m = planes.unbind(0)
    u, v = grid.unbind(-1)
    x = [m[3 * i] * u + m[3 * i + 1] * v + m[3 * i + 2] for i in range(3)]
    if depth is not None:
        x = [depth * x[i] + m[9 + i] for i in range(3)]
    return torch.stack([x[0] / x[2], x[1] / x[2]], dim=-1), x[2]


# pixels per tile of the CPU projection without autograd (measured at 640 x 512 on 2 cores:
# tiles of about 64 k pixels keep the 12 gathered planes and the temporaries in the cache)
_TILE_PIXELS = 1 << 16


def _tiles_apply(depth: torch.Tensor, row_poses: torch.Tensor, maps: torch.Tensor) -> bool:
    """The projection runs tile by tile (:func:`_project_tiles`): on the CPU, without autograd
    (no input needs a gradient or grad mode is off), over more than one tile's pixels."""
    needs_grad = torch.is_grad_enabled() and (
        depth.requires_grad or row_poses.requires_grad or maps.requires_grad
    )
    return depth.device.type == "cpu" and not needs_grad and depth[0].numel() > _TILE_PIXELS


def _project_tiles(
    maps: torch.Tensor, lut: torch.Tensor | None, grid: torch.Tensor, depth: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """:func:`_project_planes` of ``_per_pixel(maps, lut)`` with a finite ``depth``, computed
    in tiles of whole rows (about :data:`_TILE_PIXELS` pixels of one image each) with in-place
    arithmetic: the same values (up to float rounding: the sums are formed in another order),
    2.5-4x faster on the CPU at 640 x 512 (one thread, batch 4, a loaded 2-core machine) than
    the whole-image planes, whose dozens of
    image-sized temporaries do not fit the cache. No autograd (:func:`_tiles_apply`)."""
    C, B, R = maps.shape
    _, H, W = depth.shape
    dtype = torch.promote_types(maps.dtype, depth.dtype)  # as the planes' arithmetic gives
    rows = maps.reshape(C, B * R).to(dtype)
    if lut is None:
        lut = torch.arange(H, device=depth.device)[:, None].expand(H, W)
    lut = lut.to(device=depth.device, dtype=torch.long)
    shared = lut.dim() == 2
    step = max(1, _TILE_PIXELS // W)
    uv = depth.new_empty(B, H, W, 2, dtype=dtype)
    z = depth.new_empty(B, H, W, dtype=dtype)
    planes = depth.new_empty(C, step * W, dtype=dtype)
    for b in range(B):
        for a in range(0, H, step):
            e = min(H, a + step)
            n = (e - a) * W
            idx = (lut[a:e] if shared else lut[b, a:e]).reshape(-1) + b * R
            p = planes[:, :n]
            for c in range(C):
                torch.index_select(rows[c], 0, idx, out=p[c])
            p = p.view(C, e - a, W)
            u, v, d = grid[a:e, :, 0], grid[a:e, :, 1], depth[b, a:e]
            x = []
            for i in range(3):
                xi = torch.addcmul(p[3 * i + 2], p[3 * i], u)
                xi.addcmul_(p[3 * i + 1], v).mul_(d).add_(p[9 + i])
                x.append(xi)
            torch.div(x[0], x[2], out=uv[b, a:e, :, 0])
            torch.div(x[1], x[2], out=uv[b, a:e, :, 1])
            z[b, a:e] = x[2]
    return uv, z


def _rs_project(
    depth: torch.Tensor,
    row_poses: torch.Tensor,
    k: torch.Tensor,
    lut: torch.Tensor | None,
    fn: str,
) -> tuple[torch.Tensor, torch.Tensor]:
    dims = check_tensor("depth", depth, ("B", "H", "W"), fn=fn)
    check_tensor("row_poses", row_poses, ("B", "R", 6), dims, finite=True, fn=fn)
    check_shape("k", k, ("B", 4), dims, fn=fn)
    check_intrinsics("k", k, fn=fn)
    B, H, W, R = dims["B"], dims["H"], dims["W"], dims["R"]
    if lut is None:
        if R != H:
            raise ValueError(
                f"{fn}: row_poses must have R == H = {H} rows when lut is None, got R = {R}"
            )
    elif _check_lut(lut, B, R, fn) != (H, W):
        raise ValueError(f"{fn}: lut must have shape (H, W) = {(H, W)}, got {tuple(lut.shape)}")

    maps = _row_maps(row_poses[..., 3:], row_poses[..., :3], k)
    grid = _grid(H, W, depth.dtype, depth.device)
    # a network's depth: no unknown pixel to mask (three passes fewer); a finite sum (one pass,
    # no mask) says so, the mask is made only when it is not (a non-finite or huge value)
    finite = bool(torch.isfinite(depth.detach().sum()))
    valid = None if finite else torch.isfinite(depth)
    if finite or bool(valid.all()):
        if _tiles_apply(depth, row_poses, maps):
            return _project_tiles(maps, lut, grid, depth)
        return _project_planes(_per_pixel(maps, lut), grid, depth)
    planes = _per_pixel(maps, lut)
    uv, z = _project_planes(planes, grid, torch.where(valid, depth, torch.ones_like(depth)))
    nan = torch.full_like(depth, math.nan)
    z = torch.where(valid, z, nan)
    uv = torch.where(valid[..., None], uv, nan[..., None])
    return uv, z


def rs_project(
    depth: torch.Tensor,
    row_poses: torch.Tensor,
    k: torch.Tensor,
    lut: torch.Tensor | None = None,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Project every RS pixel into GS1 (paper Eq. 3/4, see module Conventions).

    Args:
        depth: ``(B, H, W)`` z-depth of each RS pixel in its own row's camera frame; NaN = unknown.
        row_poses: ``(B, R, 6)`` row poses ``(t, axis-angle)``, finite.
        k: ``(B, 4)`` intrinsics ``(fx, fy, cx, cy)``, finite, ``fx, fy > 0``.
        lut: ``(H, W)`` or ``(B, H, W)`` integer row index of each pixel in ``[0, R)``, or None
            (``lut[v, u] = v``, needs ``R == H``).

    Returns:
        ``uv_gs (B, H, W, 2)``: GS1 pixel of each RS pixel; ``z_gs (B, H, W)``: its depth in GS1.
        Both NaN where ``depth`` is not finite.
    """
    return _rs_project(depth, row_poses, k, lut, "rs_project")


def rs_to_gs_flow(
    depth: torch.Tensor,
    row_poses: torch.Tensor,
    k: torch.Tensor,
    lut: torch.Tensor | None = None,
) -> torch.Tensor:
    """RS -> GS1 flow: ``rs_project(...)[0] - (u, v)``; arguments as for ``rs_project``.

    Returns:
        ``(B, H, W, 2)`` flow ``(du, dv)``; NaN where ``depth`` is not finite.
    """
    uv, _ = _rs_project(depth, row_poses, k, lut, "rs_to_gs_flow")
    return uv - _grid(uv.shape[1], uv.shape[2], uv.dtype, uv.device)


def rotation_only_flow(
    row_rotvec: torch.Tensor,
    k: torch.Tensor,
    lut: torch.Tensor | None = None,
    H: int | None = None,
    W: int | None = None,
) -> torch.Tensor:
    """RS -> GS1 flow of a purely rotating camera: homography ``K R K^-1``, independent of depth.

    Equals ``rs_to_gs_flow`` with zero translations for any depth.

    Args:
        row_rotvec: ``(B, R, 3)`` axis-angle part of the row poses, finite.
        k: ``(B, 4)`` intrinsics, finite, ``fx, fy > 0``.
        lut: ``(H, W)`` or ``(B, H, W)`` integer row index of each pixel, or None
            (``lut[v, u] = v``).
        H: image height; with ``lut`` it must match (or be None), without it defaults to ``R``
            and must equal ``R``.
        W: image width; with ``lut`` it must match (or be None), without it it is required.

    Returns:
        ``(B, H, W, 2)``.
    """
    fn = "rotation_only_flow"
    dims = check_tensor("row_rotvec", row_rotvec, ("B", "R", 3), finite=True, fn=fn)
    check_shape("k", k, ("B", 4), dims, fn=fn)
    check_intrinsics("k", k, fn=fn)
    B, R = dims["B"], dims["R"]
    if lut is None:
        if W is None:
            raise ValueError(f"{fn}: W must be given when lut is None")
        H = R if H is None else H
        if H != R:
            raise ValueError(f"{fn}: H must equal R = {R} when lut is None, got H = {H}")
    else:
        lut_hw = _check_lut(lut, B, R, fn)
        if (H is not None and lut_hw[0] != H) or (W is not None and lut_hw[1] != W):
            raise ValueError(f"{fn}: (H, W) must match lut's {lut_hw}, got {(H, W)}")
        H, W = lut_hw
    H = check_positive_int("H", H, fn=fn)
    W = check_positive_int("W", W, fn=fn)
    planes = _per_pixel(_row_maps(row_rotvec, None, k), lut)
    grid = _grid(H, W, row_rotvec.dtype, row_rotvec.device)
    uv, _ = _project_planes(planes, grid, None)
    return uv - grid


def constant_velocity_row_poses(xi: torch.Tensor, n_rows: int) -> torch.Tensor:
    """Constant-velocity row poses ``T_v = (v / (n_rows - 1)) * xi`` for ``v = 0 .. n_rows-1``.

    Translation and axis-angle are scaled linearly (the paper's "gt_cv"); row 0 is the identity and
    the last row is ``xi``.

    Args:
        xi: ``(B, 6)`` pose of the last row, finite.
        n_rows: number of rows (>= 2).

    Returns:
        ``(B, n_rows, 6)``.
    """
    fn = "constant_velocity_row_poses"
    check_tensor("xi", xi, ("B", 6), finite=True, fn=fn)
    n_rows = check_positive_int("n_rows", n_rows, minimum=2, fn=fn)
    s = torch.arange(n_rows, dtype=xi.dtype, device=xi.device) / (n_rows - 1)
    return s[None, :, None] * xi[:, None, :]
