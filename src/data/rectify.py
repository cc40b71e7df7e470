"""Step 1: stereo rectification of the Kalibr equidistant (fisheye) pair to the output size.

The raw intrinsics are scaled to the output resolution (the raw image is resized to it first,
pixel-area aligned, as ``cv2.resize`` does), then ``cv2.fisheye.stereoRectify`` gives the
rectifying rotations and the common pinhole camera, and ``cv2.fisheye.initUndistortRectifyMap``
the per-pixel maps. The rectified cam1 is the network's camera.

Conventions
- ``R_rect_cam0`` / ``R_rect_cam1`` (OpenCV's R1 / R2) rotate points of the raw camera frame into
  its rectified frame: ``X_rect = R_rect_cam X_cam``.
- ``P_cam1`` is OpenCV's P2 (the second camera of the pair is cam1); the spec's
  ``tx = P1[0,3] / P1[0,0]`` is the x-translation from the rectified cam0 frame to the rectified
  cam1 frame in metres (``X_cam1rect = X_cam0rect + (tx, 0, 0)``; about -0.109 on the TUM rig).
- Intrinsics scaling with pixel centres at integer coordinates: ``c' = (c + 0.5) s - 0.5``,
  ``f' = f s`` with ``s = W / W_raw`` (columns) or ``H / H_raw`` (rows).
- The scan-line LUT (``docs/conventions.md``): raw row of each rectified cam1 pixel, in
  processed-row units ``round(raw_row (H - 1) / (H_raw - 1))``, clipped to ``[0, H - 1]``: the
  processed row nearest in time (the authors' scripts floor ``raw_row H / H_raw`` instead,
  ``docs/authors-differences.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from src.formats.sensor import resized_row_to_raw
from src.utils.errors import UserError

__all__ = [
    "StereoRectification",
    "build_rectification",
    "remap_raw",
    "resize_raw",
    "scale_intrinsics",
    "scan_line_lut",
]


def scale_intrinsics(intrinsics: np.ndarray, raw_size: tuple[int, int], size: tuple[int, int]):
    """Intrinsics ``(4,)`` (fx, fy, cx, cy) of a ``raw_size`` (W, H) camera resized to ``size``."""
    sx = size[0] / raw_size[0]
    sy = size[1] / raw_size[1]
    fx, fy, cx, cy = np.asarray(intrinsics, dtype=np.float64)
    return np.array([fx * sx, fy * sy, (cx + 0.5) * sx - 0.5, (cy + 0.5) * sy - 0.5])


def _k_matrix(k: np.ndarray) -> np.ndarray:
    return np.array([[k[0], 0.0, k[2]], [0.0, k[1], k[3]], [0.0, 0.0, 1.0]], dtype=np.float64)


@dataclass(frozen=True)
class StereoRectification:
    """The rectification of one rig to one output size (all float64 unless noted).

    Attributes:
        size: output (W, H).
        raw_size: raw (W, H) of both cameras.
        R_rect_cam0, R_rect_cam1: ``(3, 3)`` raw camera frame -> rectified frame.
        P_cam0, P_cam1: ``(3, 4)`` rectified projection matrices (OpenCV's P1, P2).
        T_cam0rect_cam1rect: ``(4, 4)`` maps rectified-cam1 points into the rectified-cam0 frame.
        map_cam0, map_cam1: ``(H, W, 2)`` float32 (x, y) positions in the *resized* raw image that
            each rectified pixel reads (``cv2.remap`` maps).
        valid_cam0, valid_cam1: ``(H, W)`` bool, rectified pixels whose source is inside the raw
            image.
        lut: ``(H, W)`` int64 scan-line LUT of cam1 (processed-row units, see module docstring).
        raw_row_cam1: ``(H, W)`` float64 exact (unrounded) raw row of each rectified cam1 pixel.
    """

    size: tuple[int, int]
    raw_size: tuple[int, int]
    R_rect_cam0: np.ndarray
    R_rect_cam1: np.ndarray
    P_cam0: np.ndarray
    P_cam1: np.ndarray
    T_cam0rect_cam1rect: np.ndarray
    map_cam0: np.ndarray
    map_cam1: np.ndarray
    valid_cam0: np.ndarray
    valid_cam1: np.ndarray
    lut: np.ndarray
    raw_row_cam1: np.ndarray

    @property
    def intrinsics(self) -> np.ndarray:
        """``(4,)`` fx, fy, cx, cy of the rectified cam1 (equal to rectified cam0's)."""
        p = self.P_cam1
        return np.array([p[0, 0], p[1, 1], p[0, 2], p[1, 2]], dtype=np.float64)

    @property
    def intrinsics_cam0(self) -> np.ndarray:
        """``(4,)`` fx, fy, cx, cy of the rectified cam0."""
        p = self.P_cam0
        return np.array([p[0, 0], p[1, 1], p[0, 2], p[1, 2]], dtype=np.float64)

    @property
    def camera(self) -> np.ndarray:
        """``(5,)`` camera.npy: fx, fy, cx, cy, tx = P1[0,3] / P1[0,0] (spec's P1 = cam1's)."""
        return np.append(self.intrinsics, self.P_cam1[0, 3] / self.P_cam1[0, 0])

    def rectify(self, image: np.ndarray, cam: int) -> np.ndarray:
        """Resize a raw ``(H_raw, W_raw)`` image to the output size and rectify it.

        Args:
            image: raw grayscale image, uint8 (or any dtype ``cv2.remap`` takes).
            cam: 0 or 1.

        Returns:
            ``(H, W)`` rectified image of the same dtype; pixels outside the raw view are 0.
        """
        if cam not in (0, 1):
            raise ValueError(f"rectify: cam must be 0 or 1, got {cam!r}")
        return remap_raw(
            image, self.raw_size, self.size, self.map_cam0 if cam == 0 else self.map_cam1
        )


def resize_raw(image: np.ndarray, raw_size: tuple[int, int], size: tuple[int, int]) -> np.ndarray:
    """Resize a raw image from its calibrated ``raw_size`` (W, H) to ``size`` (pixel-area
    aligned: ``cv2.INTER_AREA`` when shrinking both axes, else ``cv2.INTER_LINEAR``); the image
    itself when the sizes agree.

    Raises:
        UserError: the image does not have the calibrated resolution.
    """
    w_raw, h_raw = raw_size
    if image.shape[:2] != (h_raw, w_raw):
        raise UserError(
            f"rectify: image must have shape ({h_raw}, {w_raw}) (the calibrated resolution), "
            f"got {image.shape}"
        )
    w, h = size
    if (w, h) == (w_raw, h_raw):
        return image
    shrink = w < w_raw and h < h_raw
    return cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA if shrink else cv2.INTER_LINEAR)


def remap_raw(
    image: np.ndarray, raw_size: tuple[int, int], size: tuple[int, int], maps: np.ndarray
) -> np.ndarray:
    """Resize a raw image from its calibrated ``raw_size`` (W, H) to ``size``
    (:func:`resize_raw`) and remap it.

    Args:
        image: ``(H_raw, W_raw)`` raw image (any dtype ``cv2.remap`` takes).
        raw_size, size: (W, H) of the raw image and of the output.
        maps: ``(H, W, 2)`` float32 source coordinates in the resized raw image.

    Returns:
        ``(H, W)`` image of the same dtype; pixels whose source is outside the raw view are 0.
    """
    image = resize_raw(image, raw_size, size)
    return cv2.remap(
        image, maps[..., 0], maps[..., 1], cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT
    )


def scan_line_lut(map_y: np.ndarray, raw_height: int) -> tuple[np.ndarray, np.ndarray]:
    """The scan line of every output pixel (module docstring).

    Args:
        map_y: ``(H, W)`` row in the *resized* raw image that each output pixel reads (the y
            ``cv2.remap`` map).
        raw_height: rows of the raw image.

    Returns:
        ``(raw_row (H, W) float64, lut (H, W) int64)``: the exact raw row, and the LUT in
        processed-row units.
    """
    h = map_y.shape[0]
    raw_row = resized_row_to_raw(map_y.astype(np.float64), h, raw_height)
    lut = np.clip(np.rint(raw_row * (h - 1) / (raw_height - 1)), 0, h - 1).astype(np.int64)
    return raw_row, lut


def build_rectification(
    calib, size: tuple[int, int], balance: float = 0.0, fov_scale: float = 1.0
) -> StereoRectification:
    """Rectify a rig (``src.formats.sensor.RigCalib``: cam0, cam1, T_cn_cnm1) to ``size`` (W, H).

    Args:
        calib: the rig calibration; both cameras must share one raw resolution and use the
            equidistant model.
        size: output (W, H).
        balance, fov_scale: ``cv2.fisheye.stereoRectify``'s (0 = crop to valid pixels only).

    Returns:
        The :class:`StereoRectification`.
    """
    w, h = (int(size[0]), int(size[1]))
    if w < 2 or h < 2:
        raise ValueError(f"build_rectification: size must be (W, H) >= 2, got {size!r}")
    cams = (calib.cam0, calib.cam1)
    raw_size = tuple(int(x) for x in cams[0].resolution)
    for name, cam in zip(("cam0", "cam1"), cams, strict=True):
        if tuple(int(x) for x in cam.resolution) != raw_size:
            raise UserError(
                f"build_rectification: cam0 and cam1 must share one resolution, got "
                f"{cams[0].resolution} and {cams[1].resolution}"
            )
        if cam.distortion_model != "equidistant":
            raise UserError(
                f"build_rectification: {name} distortion_model must be 'equidistant', "
                f"got {cam.distortion_model!r}"
            )
    k_scaled = [_k_matrix(scale_intrinsics(c.intrinsics, raw_size, (w, h))) for c in cams]
    dist = [np.asarray(c.distortion, dtype=np.float64).reshape(4, 1) for c in cams]
    t_c1_c0 = np.asarray(calib.T_cn_cnm1, dtype=np.float64)
    r1, r2, p1, p2, _ = cv2.fisheye.stereoRectify(
        k_scaled[0],
        dist[0],
        k_scaled[1],
        dist[1],
        (w, h),
        t_c1_c0[:3, :3].copy(),
        t_c1_c0[:3, 3].copy().reshape(3, 1),
        flags=cv2.CALIB_ZERO_DISPARITY,
        newImageSize=(w, h),
        balance=float(balance),
        fov_scale=float(fov_scale),
    )
    maps, valid = [], []
    for k, d, r, p in zip(k_scaled, dist, (r1, r2), (p1, p2), strict=True):
        mx, my = cv2.fisheye.initUndistortRectifyMap(k, d, r, p, (w, h), cv2.CV_32FC1)
        maps.append(np.stack([mx, my], axis=-1))
        valid.append((mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1))
    # rectified cam1 -> rectified cam0: X_c0r = R1 T_c0_c1 R2^T X_c1r
    t_c0_c1 = np.linalg.inv(t_c1_c0)
    t_rig = np.eye(4)
    t_rig[:3, :3] = r1 @ t_c0_c1[:3, :3] @ r2.T
    t_rig[:3, 3] = r1 @ t_c0_c1[:3, 3]
    raw_row, lut = scan_line_lut(maps[1][..., 1], raw_size[1])
    return StereoRectification(
        size=(w, h),
        raw_size=raw_size,
        R_rect_cam0=r1,
        R_rect_cam1=r2,
        P_cam0=p1,
        P_cam1=p2,
        T_cam0rect_cam1rect=t_rig,
        map_cam0=maps[0],
        map_cam1=maps[1],
        valid_cam0=valid[0],
        valid_cam1=valid[1],
        lut=lut,
        raw_row_cam1=raw_row,
    )
