"""Rotation-only rolling-shutter correction by inverse mapping: one ``cv2.remap`` per frame.

A purely rotating camera needs no depth: the global-shutter (GS) pixel ``q`` of the output pinhole
camera ``K`` sees the ray ``d = K^-1 [q, 1]`` of the reference camera frame, and the RS pixel that
captured it is the one whose own row's rotation brings it there, i.e. the ray ``R_s^T d`` (row
rotation ``R_s`` of ``src.geometry.rolling_shutter``'s convention: row frame -> reference frame)
projected into the source image, where ``s`` is the row that pixel is read at. In the undistorted
output camera this is the per-row homography ``p = K R_s^T K^-1 q``, the inverse of the forward
flow ``q = K R_s K^-1 p`` of ``src.geometry.rotation_only_flow``. The source row depends on the
pixel itself (a fixed point): starting from the row the ray reaches without rotation,

    s <- row(project(R_s^T d)),

a few iterations on the row coordinate, vectorised over all points. The map contracts by the
image motion per row (a few hundredths of a pixel per row for handheld motion), so three or four
iterations are exact to float precision.

The source image is the raw image resized to the output size (``src.data.rectify``), and
``project`` is its lens (:class:`SourceCamera`: pinhole, radial-tangential or equidistant, the
``src.geometry.camera`` models), so the lens undistortion is part of the same map: the corrected
frame is one remap of the raw image, without an intermediate undistorted image.

Rows and times: the row rotations ``rot[:, i]`` belong to ``R`` output rows evenly spanning the raw
readout (row ``i`` is raw row ``i (H_raw - 1) / (R - 1)``, ``src.formats.sensor``), the capture
row of a source pixel is its raw row (``resized_row_to_raw``) in those units, unrounded, and the
rotation at a fractional row is interpolated linearly between the two neighbouring rows (the
forward path rounds to the nearest row instead, the scan-line LUT of ``docs/conventions.md``; at
most half a row's motion apart).

Cost (:class:`RotationRemap`): the fixed point runs at nodes ``step`` pixels apart (a few thousand
points per frame even at 1920 x 1080, float64 torch), the map is upsampled bilinearly to every
pixel by ``cv2.resize`` (float32), and ``cv2.remap`` resamples the source image. The map is smooth
(a rotation and a lens), so bilinear nodes 16 px apart reproduce the per-pixel solution within a
few thousandths of a pixel on the simulator's fisheye (``tests/test_rotation_remap.py``).
"""

from __future__ import annotations

import math
import threading
from dataclasses import dataclass
from typing import NamedTuple

import cv2
import numpy as np
import torch

from src.formats.sensor import resized_row_to_raw
from src.geometry import check_lens, lens_project, pinhole_project

__all__ = [
    "RotationRemap",
    "SourceCamera",
    "SourcePoints",
    "interpolate_rows",
    "solve_sources",
]


@dataclass(frozen=True)
class SourceCamera:
    """The camera of the image the corrected frame reads: the raw image resized to the output
    size (``src.data.rectify.resize_raw``).

    Attributes:
        model: one of ``src.geometry.LENS_MODELS``.
        intrinsics: ``(4,)`` fx, fy, cx, cy of the source image (the raw intrinsics scaled to
            its size).
        distortion: the model's coefficients (``radtan`` 4 or 5, ``equidistant`` 4, ``none``
            none).
        height: rows of the source image.
        raw_height: rows of the sensor (sets the capture time of a source row).
    """

    model: str
    intrinsics: tuple[float, float, float, float]
    distortion: tuple[float, ...]
    height: int
    raw_height: int

    def __post_init__(self) -> None:
        k, D = self._params(torch.float64)
        check_lens(k, self.model, D, fn="SourceCamera")
        if self.height < 2 or self.raw_height < 2:
            raise ValueError("SourceCamera: height and raw_height must be >= 2")

    def _params(self, dtype: torch.dtype) -> tuple[torch.Tensor, torch.Tensor]:
        k = torch.tensor(self.intrinsics, dtype=dtype)
        return k, torch.tensor(self.distortion, dtype=dtype).reshape(len(self.distortion))

    def project(self, rays: torch.Tensor) -> torch.Tensor:
        """``(..., 3)`` rays in the camera frame -> ``(..., 2)`` pixels of the source image
        (``src.geometry.lens_project``)."""
        k, D = self._params(rays.dtype)
        return lens_project(rays, k, self.model, D)

    def capture_row(self, y: torch.Tensor, rows: int) -> torch.Tensor:
        """Source-image row ``y`` -> its capture row in units of ``rows`` rows evenly spanning the
        raw readout (fractional; module docstring)."""
        raw = resized_row_to_raw(y, self.height, self.raw_height)
        return raw * ((rows - 1) / (self.raw_height - 1))


def interpolate_rows(rot: torch.Tensor, s: torch.Tensor) -> torch.Tensor:
    """Row rotations at fractional rows: linear between the two neighbouring rows, extrapolated
    linearly from the first / last two rows outside ``[0, R - 1]`` (up to ``R - 1`` rows beyond:
    the points whose source lies outside the image, so that the map stays smooth across its
    edge; those pixels read the image's edge anyway).

    Args:
        rot: ``(B, R, 3, 3)`` row rotation matrices, ``R >= 2``.
        s: ``(B, N)`` rows.

    Returns:
        ``(9, B, N)`` the row-major matrix entries as contiguous planes (not exactly orthonormal
        between rows: the error is of the order of the squared rotation between two rows, ~1e-9
        for handheld motion).
    """
    b, r = rot.shape[:2]
    s = s.clamp(-(r - 1.0), 2.0 * (r - 1))
    i0 = s.floor().clamp(0, r - 2)
    w = (s - i0).reshape(-1)
    # rows of the flattened (B R, 9) table (index_select of contiguous rows: several times
    # faster than gather with an expanded index or a selection along the last axis), then
    # channel-first planes for the caller's elementwise arithmetic
    flat = rot.reshape(b * r, 9)
    idx = (i0.long() + torch.arange(b, device=s.device)[:, None] * r).reshape(-1)
    lo = flat.index_select(0, idx)
    hi = flat.index_select(0, idx + 1)
    return torch.lerp(lo, hi, w[:, None]).T.reshape(9, b, -1)


class SourcePoints(NamedTuple):
    """Where GS pixels read the source image (:func:`solve_sources`).

    Attributes:
        source: ``(B, N, 2)`` pixel of the source image (lens applied).
        pixel: ``(B, N, 2)`` the same point in the undistorted output camera (``K R_s^T K^-1 q``:
            the RS pixel the forward flow moves onto ``q``).
        row: ``(B, N)`` capture row of the source point (its row rotation's index, fractional).
    """

    source: torch.Tensor
    pixel: torch.Tensor
    row: torch.Tensor


def solve_sources(
    rot: torch.Tensor,
    k: torch.Tensor,
    camera: SourceCamera,
    points: torch.Tensor,
    iters: int = 4,
) -> SourcePoints:
    """Solve the row fixed point (module docstring) for GS pixels ``points``.

    Args:
        rot: ``(B, R, 3, 3)`` row rotations (row frame -> reference frame; the reference row is
            the identity), ``R >= 2`` rows evenly spanning the raw readout.
        k: ``(4,)`` intrinsics of the output pinhole camera.
        camera: the source image's camera.
        points: ``(N, 2)`` GS pixels ``(u, v)`` of the output camera.
        iters: fixed-point iterations after the start (>= 0).

    Returns:
        :class:`SourcePoints` in ``rot``'s dtype.
    """
    if rot.ndim != 4 or rot.shape[-2:] != (3, 3) or rot.shape[1] < 2:
        raise ValueError(f"solve_sources: rot must have shape (B, R>=2, 3, 3), got {rot.shape}")
    if iters < 0:
        raise ValueError(f"solve_sources: iters must be >= 0, got {iters}")
    dtype, b, rows = rot.dtype, rot.shape[0], rot.shape[1]
    k = k.to(dtype=dtype, device=rot.device)
    q = points.to(dtype=dtype, device=rot.device)
    dx, dy = (q[:, 0] - k[2]) / k[0], (q[:, 1] - k[3]) / k[1]  # (N,) the GS rays (x, y, 1)
    d = torch.stack([dx, dy, torch.ones_like(dx)], -1)
    src = camera.project(d).expand(b, -1, -1)
    s = camera.capture_row(src[..., 1], rows)
    for step in range(iters + 1):
        m = interpolate_rows(rot, s)  # (9, B, N)
        # R^T d: component i is sum_j R[j, i] d_j
        ray = torch.stack([m[i] * dx + m[3 + i] * dy + m[6 + i] for i in range(3)], dim=-1)
        src = camera.project(ray)
        if step < iters:
            s = camera.capture_row(src[..., 1], rows)
    return SourcePoints(src, pinhole_project(ray, k), s)


def _node_axis(n: int, step: int) -> np.ndarray:
    """Node positions along an axis of ``n`` pixels: ``(j + 0.5) step - 0.5`` for ``j = -1 ...
    ceil(n / step)`` (one node beyond each end, so that ``cv2.resize``'s bilinear upsampling by
    ``step`` never clamps inside the image; the map is cropped by ``step`` afterwards)."""
    count = math.ceil(n / step) + 2
    return (np.arange(count, dtype=np.float64) - 1.0 + 0.5) * step - 0.5


class RotationRemap:
    """Rotation-only correction of ``size`` frames by one remap of the source image each.

    Args:
        size: output ``(W, H)``.
        intrinsics: ``(4,)`` output pinhole camera fx, fy, cx, cy.
        camera: the source image's camera (the raw image resized to ``size``).
        step: node spacing of the fixed point in pixels (1: every pixel).
        iters: fixed-point iterations (:func:`solve_sources`).
        dtype: torch dtype of the fixed point.

    Corrected pixels whose source lies outside the source image read its nearest edge pixel
    (``cv2.BORDER_REPLICATE``, as the forward path's ``padding="border"``).
    """

    def __init__(
        self,
        size: tuple[int, int],
        intrinsics: np.ndarray,
        camera: SourceCamera,
        step: int = 16,
        iters: int = 4,
        dtype: torch.dtype = torch.float64,
    ) -> None:
        w, h = int(size[0]), int(size[1])
        if camera.height != h:
            raise ValueError(f"RotationRemap: the source camera has {camera.height} rows, not {h}")
        if step < 1:
            raise ValueError(f"RotationRemap: step must be >= 1, got {step}")
        self.size = (w, h)
        self.camera = camera
        self._local = threading.local()
        self.step = int(step)
        self.iters = int(iters)
        self.k = torch.as_tensor(np.asarray(intrinsics, dtype=np.float64), dtype=dtype)
        if self.step == 1:
            u, v = np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64)
        else:
            u, v = _node_axis(w, self.step), _node_axis(h, self.step)
        self.node_shape = (len(v), len(u))
        uu, vv = np.meshgrid(u, v)
        self.nodes = torch.from_numpy(np.stack([uu, vv], -1).reshape(-1, 2)).to(dtype)
        # the lens alone (no rotation): static, exact at every pixel; the nodes carry only the
        # rotation's displacement from it, which is far smoother than the lens map itself
        self._lens_nodes = self._lens(self.nodes)
        if self.step == 1:
            self.lens_map = None
        else:
            gu, gv = np.meshgrid(np.arange(w, dtype=np.float64), np.arange(h, dtype=np.float64))
            grid = torch.from_numpy(np.stack([gu, gv], -1).reshape(-1, 2)).to(dtype)
            self.lens_map = self._lens(grid).to(torch.float32).numpy().reshape(h, w, 2)

    def _lens(self, points: torch.Tensor) -> torch.Tensor:
        k = self.k.to(points.dtype)
        ray = torch.stack(
            [(points[:, 0] - k[2]) / k[0], (points[:, 1] - k[3]) / k[1], torch.ones_like(k[:1])
             .expand(len(points))], -1
        )  # fmt: skip
        return self.camera.project(ray)

    def node_maps(self, rot: torch.Tensor) -> np.ndarray:
        """``(B, R, 3, 3)`` row rotations -> ``(B, nh, nw, 2)`` float32 node values: the source
        pixels minus the lens-only map (for ``step=1``: the source pixels themselves)."""
        pts = solve_sources(rot.to(self.nodes.dtype), self.k, self.camera, self.nodes, self.iters)
        src = pts.source if self.step == 1 else pts.source - self._lens_nodes
        return src.to(torch.float32).numpy().reshape(rot.shape[0], *self.node_shape, 2)

    def _buffers(self) -> tuple[np.ndarray, np.ndarray]:
        """This thread's work arrays (the upsampled displacement and the map): reused from frame
        to frame, since a fresh array of this size costs its page faults and zeroing on every
        frame (several milliseconds at 1920 x 1080); one set per thread, so that frames may be
        corrected in several threads at once."""
        bufs = getattr(self._local, "bufs", None)
        if bufs is None:
            w, h = self.size
            nh, nw = self.node_shape
            bufs = (
                np.empty((nh * self.step, nw * self.step, 2), np.float32),
                np.empty((h, w, 2), np.float32),
            )
            self._local.bufs = bufs
        return bufs

    def full_map(self, nodes: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """``(nh, nw, 2)`` node values of one frame (:meth:`node_maps`) -> ``(H, W, 2)`` float32
        source pixel of every output pixel: the lens map plus the bilinearly upsampled
        displacement (into ``out`` when given, else a new array)."""
        if self.step == 1:
            return nodes
        w, h = self.size
        s = self.step
        nh, nw = self.node_shape
        big = self._buffers()[0]
        cv2.resize(nodes, (nw * s, nh * s), dst=big, interpolation=cv2.INTER_LINEAR)
        if out is None:
            return cv2.add(big[s : s + h, s : s + w], self.lens_map)
        return cv2.add(big[s : s + h, s : s + w], self.lens_map, dst=out)

    def remap(self, image: np.ndarray, nodes: np.ndarray) -> np.ndarray:
        """The corrected frame: ``image`` (the source image, ``(H, W)``) resampled at the map of
        ``nodes`` (:meth:`node_maps` of its frame)."""
        m = nodes if self.step == 1 else self.full_map(nodes, out=self._buffers()[1])
        return cv2.remap(image, m, None, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)

    def __call__(self, images: list[np.ndarray], rot: torch.Tensor) -> list[np.ndarray]:
        """Correct a batch: ``images`` (source images) and their ``(B, R, 3, 3)`` rotations."""
        nodes = self.node_maps(rot)
        return [self.remap(img, n) for img, n in zip(images, nodes, strict=True)]
