"""Vectorised ray-casting renderer of one camera (global or rolling shutter; an equidistant
fisheye or a radial-tangential pinhole lens).

Every image row has its own pose (a global-shutter image is a rolling-shutter one whose rows share
one pose), so both shutters run through the same code and a camera held still gives bit-identical
images. Anti-aliasing: mipmapped trilinear texture filtering everywhere plus 2 x 2 supersampling
of the pixels on a geometric edge (where the primitive / face changes between neighbours).

Conventions
- Pixel ``(u, v)`` (column, row) centres at integer coordinates; the ray of a pixel is
  ``lens_unproject(uv)`` (the camera's lens, ``calib.distortion_model``), normalised to unit
  length.
- Row poses are ``T_world_cam`` of each row: rotation ``(H, 3, 3)`` and origin ``(H, 3)``.
"""

from __future__ import annotations

import numpy as np
import torch

from src.formats.sensor import CameraCalib
from src.geometry import lens_unproject, pixel_grid
from src.sim.scene import Scene
from src.sim.textures import TEXTURE_SIZE, TextureBank

__all__ = ["Renderer", "camera_rays"]

_SUBPIXEL = ((-0.25, -0.25), (0.25, -0.25), (-0.25, 0.25), (0.25, 0.25))


def camera_rays(calib: CameraCalib, uv: torch.Tensor) -> torch.Tensor:
    """Unit camera-frame rays of pixels ``uv`` ``(..., 2)`` -> ``(..., 3)`` (float64 inside;
    NaN where the lens has no inverse)."""
    k = torch.as_tensor(calib.intrinsics, dtype=torch.float64)
    D = torch.as_tensor(calib.distortion, dtype=torch.float64)
    ray = lens_unproject(uv.to(torch.float64), k, calib.distortion_model, D)
    return (ray / ray.norm(dim=-1, keepdim=True)).to(uv.dtype)


class Renderer:
    """Renders 8-bit grayscale images of ``scene`` through camera ``calib``.

    Args:
        scene: the scene.
        bank: the texture bank the scene's texture indices refer to.
        calib: the camera (resolution, intrinsics, lens model and distortion).
        supersample_edges: 2 x 2 supersampling of edge pixels.
        dtype: float dtype of the ray casting (float32 is plenty for a few-metre room).
    """

    def __init__(
        self,
        scene: Scene,
        bank: TextureBank,
        calib: CameraCalib,
        supersample_edges: bool = True,
        dtype: torch.dtype = torch.float32,
    ):
        self.scene, self.bank, self.calib = scene, bank, calib
        self.supersample_edges = supersample_edges
        self.dtype = dtype
        self.width, self.height = calib.resolution
        grid = pixel_grid(self.height, self.width, dtype=torch.float64)
        rays = camera_rays(calib, grid)  # (H, W, 3) float64
        if not bool(torch.isfinite(rays).all()):
            raise ValueError(
                f"Renderer: the {calib.distortion_model} lens {calib.distortion.tolist()} has no "
                f"inverse at some pixels of the {self.width}x{self.height} image"
            )
        self.rays_t = rays.to(dtype).permute(2, 0, 1).contiguous()  # (3, H, W)
        # pixel rays with a 1-pixel border extrapolated linearly, for the sub-pixel samples
        pad = torch.cat([2 * rays[:1] - rays[1:2], rays, 2 * rays[-1:] - rays[-2:-1]], dim=0)
        pad = torch.cat([2 * pad[:, :1] - pad[:, 1:2], pad, 2 * pad[:, -1:] - pad[:, -2:-1]], 1)
        self._rays_pad = pad.reshape(-1, 3)  # ((H + 2) * (W + 2), 3) float64
        self._tiles = self._make_tiles(rays)
        self.pixel_angle = 1.0 / float(np.mean(calib.intrinsics[:2]))

    def _make_tiles(self, rays: torch.Tensor):
        """Tiles of pixels (up to 16 x 16) for culling: the unit axis of each tile's rays in
        the camera frame ``(T, 3)``, the largest angle of a ray from it ``(T,)`` and the ray
        indices of each tile ``(T, P)`` (row-major pixel indices)."""
        H, W = self.height, self.width
        th = max(d for d in range(1, 17) if H % d == 0)
        tw = max(d for d in range(1, 17) if W % d == 0)
        r = rays.reshape(H // th, th, W // tw, tw, 3).permute(0, 2, 1, 3, 4).reshape(-1, th * tw, 3)
        axes = r.mean(1)
        axes = axes / axes.norm(dim=-1, keepdim=True)
        cos = (r * axes[:, None, :]).sum(-1).clamp(max=1.0)
        half = torch.acos(cos).amax(1) + 1e-6
        ty, tx = torch.meshgrid(torch.arange(H // th), torch.arange(W // tw), indexing="ij")
        base = (ty * th * W + tx * tw).reshape(-1, 1)
        dy, dx = torch.meshgrid(torch.arange(th), torch.arange(tw), indexing="ij")
        index = base + (dy * W + dx).reshape(1, -1)
        return axes.to(self.dtype), half.to(self.dtype), index

    def _subpixel_rays(self, uu: torch.Tensor, vv: torch.Tensor) -> torch.Tensor:
        """Unit rays of the ``_SUBPIXEL`` samples of pixels ``(uu, vv)`` ``(M,)``: ``(M * 4, 3)``.

        Bilinear interpolation of the pixel rays (the lens's ray field is smooth: the direction
        error is far below 1e-3 pixel), instead of a Newton inversion per sample.
        """
        offs = torch.tensor(_SUBPIXEL, dtype=torch.float64)
        x = uu.to(torch.float64)[:, None] + 1.0 + offs[:, 0]  # padded coordinates (M, 4)
        y = vv.to(torch.float64)[:, None] + 1.0 + offs[:, 1]
        x0, y0 = torch.floor(x), torch.floor(y)
        fx, fy = (x - x0)[..., None], (y - y0)[..., None]
        stride = self.width + 2
        i00 = (y0.long() * stride + x0.long()).reshape(-1)
        r = self._rays_pad.index_select
        f = fx.reshape(-1, 1), fy.reshape(-1, 1)
        top = r(0, i00) * (1 - f[0]) + r(0, i00 + 1) * f[0]
        bot = r(0, i00 + stride) * (1 - f[0]) + r(0, i00 + stride + 1) * f[0]
        ray = top * (1 - f[1]) + bot * f[1]
        return ray / ray.norm(dim=-1, keepdim=True)

    def _shade(self, origins, dirs_t, group, pixel_angle: float, tiles=None):
        scene = self.scene
        t, prim, face = scene.cast_soa(origins, dirs_t, group, tiles)
        tex, u, v, gain, cos_inc, scale = scene.surface_soa(origins, dirs_t, t, prim, face, group)
        footprint = t * pixel_angle / cos_inc.clamp(min=0.05).sqrt()
        lod = torch.log2((footprint * TEXTURE_SIZE / scale).clamp(min=1e-6))
        value = gain * self.bank.sample(tex, u, v, lod)
        return value, prim * 6 + face

    def render(self, R_rows: torch.Tensor, o_rows: torch.Tensor) -> np.ndarray:
        """Render one image.

        Args:
            R_rows: ``(H, 3, 3)`` world <- camera rotation of each row (or ``(3, 3)`` for all).
            o_rows: ``(H, 3)`` camera centre in the world of each row (or ``(3,)``).

        Returns:
            ``(H, W)`` uint8 image. Rows sharing one pose (a global shutter, or a rolling shutter
            held still) take the single-pose path, so both give bit-identical images.
        """
        H, W = self.height, self.width
        R_rows = torch.as_tensor(R_rows).to(self.dtype).expand(H, 3, 3)
        o_rows = torch.as_tensor(o_rows).to(self.dtype).expand(H, 3).contiguous()
        single = bool((R_rows == R_rows[:1]).all() and (o_rows == o_rows[:1]).all())
        axes, half, index = self._tiles
        if single:
            origins, group = o_rows[0], 1
            dirs_t = R_rows[0] @ self.rays_t.view(3, -1)
            tiles = (axes @ R_rows[0].T, half, index)
        else:
            origins, group = o_rows, W
            dirs_t = torch.einsum("hij,jhw->ihw", R_rows, self.rays_t).reshape(3, -1)
            # tile axes at the middle row's rotation, widened by the largest rotation from it
            R_mid = R_rows[H // 2]
            rel = torch.einsum("ji,hjk->hik", R_mid, R_rows)  # R_mid^T R_row
            tr = rel.diagonal(dim1=-2, dim2=-1).sum(-1)
            spin = float(torch.acos(((tr - 1.0) / 2.0).clamp(-1.0, 1.0)).max()) + 1e-6
            tiles = (axes @ R_mid.T, half + spin, index)
        value, ident = self._shade(origins, dirs_t.contiguous(), group, self.pixel_angle, tiles)
        value = value.reshape(H, W)
        if self.supersample_edges:
            ident = ident.reshape(H, W)
            edge = torch.zeros(H, W, dtype=torch.bool)
            dx = ident[:, 1:] != ident[:, :-1]
            dy = ident[1:, :] != ident[:-1, :]
            edge[:, 1:] |= dx
            edge[:, :-1] |= dx
            edge[1:, :] |= dy
            edge[:-1, :] |= dy
            vv, uu = edge.nonzero(as_tuple=True)
            if vv.numel():
                k = len(_SUBPIXEL)
                rays = self._subpixel_rays(uu, vv).to(self.dtype)
                if single:
                    sub_dirs_t, sub_origins = R_rows[0] @ rays.T, 1
                else:
                    rows = vv.repeat_interleave(k)
                    Rs = R_rows.index_select(0, rows)  # (M * 4, 3, 3)
                    sub_dirs_t = torch.stack(
                        [(Rs[:, i] * rays).sum(-1) for i in range(3)]
                    )  # (3, M * 4)
                    sub_origins = rows
                sub, _ = self._shade(
                    origins, sub_dirs_t.contiguous(), sub_origins, 0.5 * self.pixel_angle
                )
                value[vv, uu] = sub.reshape(-1, k).mean(-1)
        img = torch.clamp(value * 255.0 + 0.5, 0.0, 255.0).to(torch.uint8)
        return img.numpy()
