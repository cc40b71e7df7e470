"""Step 5: triangulation of every kept GS0 <-> RS correspondence with its scan line's pose.

Each RS pixel ``(u, v)`` was seen from the rectified cam1 at the time of its raw scan line
``l = lut[v, u]``; GS0 saw the scene from the rectified cam0 at the frame time. With
``T_l = T_cam0rect(t_frame)^-1 T_cam1rect(t_l) = T_rig T_v(l)`` (rig extrinsics times the row
pose) the RS ray in the cam0 frame is ``X(d) = d R_l f + t_l``, ``f = K_rs^-1 [u, v, 1]``, and
``d`` is the pixel's z-depth in cam1 (f has unit z).

The RS pixel sits exactly on the pixel grid; all the matching error is in the GS0 position
``m = K_gs0^-1 [u0, v0, 1]``. So ``d`` is the closed-form linear (DLT) least-squares solution of
the two projection equations of GS0, ``(X_x - m_x X_z, X_y - m_y X_z) = 0``::

    c = (a_x - m_x a_z, a_y - m_y a_z),  e = (t_x - m_x t_z, t_y - m_y t_z),  a = R_l f
    d = -(c . e) / (c . c)

evaluated for all pixels at once in float64. A depth is NaN where the correspondence is missing,
the parallax angle between the two viewing rays is below ``min_parallax_deg`` (ill-conditioned),
or the point is not in front of both cameras.
"""

from __future__ import annotations

import math

import torch

from src.geometry import pinhole_unproject, pixel_grid

__all__ = ["triangulate_rows"]


def triangulate_rows(
    uv_gs0: torch.Tensor,
    row_T_cam0_cam1: torch.Tensor,
    k_rs: torch.Tensor,
    k_gs0: torch.Tensor,
    lut: torch.Tensor,
    min_parallax_deg: float = 0.1,
    rays_rs: torch.Tensor | None = None,
) -> torch.Tensor:
    """Z-depth in cam1 of every RS pixel from its GS0 correspondence.

    Args:
        uv_gs0: ``(B, H, W, 2)`` GS0 position (u0, v0) matched to each RS pixel; NaN = no match.
        row_T_cam0_cam1: ``(B, R, 4, 4)`` per raw scan line ``l`` (processed-row units): maps
            points of the rectified cam1 at line ``l``'s time into the rectified cam0 at the frame
            time.
        k_rs, k_gs0: ``(B, 4)`` or ``(4,)`` pinhole intrinsics (fx, fy, cx, cy) of the rectified
            cam1 and cam0.
        lut: ``(H, W)`` int64 scan line of each RS pixel, values in ``[0, R)``.
        min_parallax_deg: smallest accepted angle between the RS and GS0 viewing rays.
        rays_rs: optional ``(H, W, 3)`` precomputed ``K_rs^-1 [u, v, 1]`` of the pixel grid (the
            same for every frame of a sequence); computed from ``k_rs`` when None.

    Returns:
        ``(B, H, W)`` depth (dtype of ``uv_gs0``; pass float64), NaN = unknown.
    """
    if uv_gs0.ndim != 4 or uv_gs0.shape[-1] != 2:
        raise ValueError(
            f"triangulate_rows: uv_gs0 must have shape (B, H, W, 2), got {tuple(uv_gs0.shape)}"
        )
    b, h, w, _ = uv_gs0.shape
    if (
        row_T_cam0_cam1.ndim != 4
        or row_T_cam0_cam1.shape[0] != b
        or row_T_cam0_cam1.shape[2:] != (4, 4)
    ):
        raise ValueError(
            f"triangulate_rows: row_T_cam0_cam1 must have shape (B={b}, R, 4, 4), got "
            f"{tuple(row_T_cam0_cam1.shape)}"
        )
    if lut.shape != (h, w):
        raise ValueError(
            f"triangulate_rows: lut must have shape ({h}, {w}), got {tuple(lut.shape)}"
        )
    dtype, device = uv_gs0.dtype, uv_gs0.device
    k_rs = k_rs.to(dtype).expand(b, 4)
    k_gs0 = k_gs0.to(dtype).expand(b, 4)
    ones = torch.ones(b, h, w, dtype=dtype, device=device)
    if rays_rs is None:
        grid = pixel_grid(h, w, dtype=dtype, device=device).expand(b, h, w, 2)
        f = pinhole_unproject(grid, ones, k_rs[:, None, None, :])  # (B,H,W,3), z = 1
    else:
        f = rays_rs.to(dtype).expand(b, h, w, 3)
    m = pinhole_unproject(uv_gs0, ones, k_gs0[:, None, None, :])  # (B,H,W,3), z = 1
    # everything below on contiguous (B, H, W) planes: 3-vector ops on a last dim of size 3 are
    # several times slower on a CPU
    fx, fy = f[..., 0].contiguous(), f[..., 1].contiguous()
    mx, my = m[..., 0].contiguous(), m[..., 1].contiguous()
    rows = row_T_cam0_cam1.to(dtype)[:, :, :3, :].reshape(b, -1, 12)
    # per pixel [R | t] of its scan line, row-major: planes r00 r01 r02 tx r10 ... r22 tz
    # (gathering whole rows along dim 1 and transposing once is the fast way on a CPU)
    pp = rows.index_select(1, lut.reshape(-1)).transpose(1, 2).contiguous().view(b, 12, h, w)
    ax = pp[:, 0] * fx + pp[:, 1] * fy + pp[:, 2]  # a = R_l f, f = (fx, fy, 1)
    ay = pp[:, 4] * fx + pp[:, 5] * fy + pp[:, 6]
    az = pp[:, 8] * fx + pp[:, 9] * fy + pp[:, 10]
    tx, ty, tz = pp[:, 3], pp[:, 7], pp[:, 11]
    cx, cy = ax - mx * az, ay - my * az
    ex, ey = tx - mx * tz, ty - my * tz
    depth = -(cx * ex + cy * ey) / (cx * cx + cy * cy)
    cos_par = (ax * mx + ay * my + az) / (
        (ax * ax + ay * ay + az * az) * (mx * mx + my * my + 1.0)
    ).sqrt()
    z_gs0 = depth * az + tz
    ok = (
        torch.isfinite(depth)
        & (cos_par < math.cos(math.radians(min_parallax_deg)))
        & (depth > 0)
        & (z_gs0 > 0)
    )
    return torch.where(ok, depth, torch.full_like(depth, float("nan")))
