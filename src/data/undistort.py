"""Resampling of a recording's RS camera to a pinhole output camera, and the time of every row.

The raw image is resized to the output size and undistorted by OpenCV
(``cv2.initUndistortRectifyMap`` for radtan / no distortion, ``cv2.fisheye.initUndistortRectifyMap``
for equidistant), exactly as
the training set's rectification does (``src.data.rectify.remap_raw``): the raw
intrinsics are scaled to the output size, then mapped onto the output pinhole camera (no rotation:
the output camera frame is the raw camera's frame). Each output pixel reads one raw row; the
scan-line LUT (``src.data.rectify.scan_line_lut``) gives it in output-row units, the units
of the row poses.

Row times: output row ``v`` (of ``H``) stands for the capture time ``t0 + v * row_delay_s`` with
``row_delay_s = raw row_delay_s * (H_raw - 1) / (H - 1)``
(``src.formats.sensor.processed_row_delay_s``) and ``t0`` the capture time of raw row 0,
so ``H`` rows span the raw readout, as in the training set.
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from src.data.rectify import remap_raw, scale_intrinsics, scan_line_lut
from src.formats.recording import RecordingError, RsCamera, first_row_offset_s
from src.formats.sensor import CameraCalib, processed_row_delay_s

__all__ = [
    "Undistortion",
    "build_undistortion",
    "default_intrinsics",
    # the stamp rule, at home in src.formats.recording (src.calibration.model imports it from here)
    "first_row_offset_s",
    "undistort_maps",
]


def _k(k: np.ndarray) -> np.ndarray:
    return np.array([[k[0], 0.0, k[2]], [0.0, k[1], k[3]], [0.0, 0.0, 1.0]], dtype=np.float64)


def default_intrinsics(
    camera: RsCamera | CameraCalib, size: tuple[int, int], balance: float = 0.0
) -> np.ndarray:
    """OpenCV's pinhole camera for undistorting ``camera`` to ``size`` (W, H).

    ``balance`` 0 keeps valid pixels only, 1 the whole raw view
    (``cv2.fisheye.estimateNewCameraMatrixForUndistortRectify`` for equidistant,
    ``cv2.getOptimalNewCameraMatrix`` with ``alpha=balance`` for radtan).

    Returns:
        ``(4,)`` fx, fy, cx, cy.
    """
    w, h = (int(size[0]), int(size[1]))
    K = _k(scale_intrinsics(camera.intrinsics, camera.resolution, (w, h)))
    D = np.asarray(camera.distortion, dtype=np.float64)
    if camera.distortion_model == "equidistant":
        P = cv2.fisheye.estimateNewCameraMatrixForUndistortRectify(
            K, D.reshape(4, 1), (w, h), np.eye(3), balance=float(balance)
        )
    elif camera.distortion_model == "radtan":
        P, _ = cv2.getOptimalNewCameraMatrix(K, D, (w, h), float(balance), (w, h))
    else:
        P = K
    return np.array([P[0, 0], P[1, 1], P[0, 2], P[1, 2]], dtype=np.float64)


@dataclass(frozen=True)
class Undistortion:
    """The resampling of one RS camera to one pinhole output camera.

    Attributes:
        camera: the raw RS camera.
        size: output (W, H).
        intrinsics: ``(4,)`` fx, fy, cx, cy of the output camera.
        maps: ``(H, W, 2)`` float32 (x, y) in the raw image resized to ``size`` (``cv2.remap``).
        valid: ``(H, W)`` bool, output pixels whose source is inside the raw view.
        raw_row: ``(H, W)`` float64 raw row each output pixel reads (its capture time).
        lut: ``(H, W)`` int64 scan line of each output pixel in output-row units 0..H-1.
        row_delay_s: seconds between two output rows (module docstring).
    """

    camera: RsCamera
    size: tuple[int, int]
    intrinsics: np.ndarray
    maps: np.ndarray
    valid: np.ndarray
    raw_row: np.ndarray
    lut: np.ndarray
    row_delay_s: float

    def apply(self, image: np.ndarray) -> np.ndarray:
        """``(H_raw, W_raw)`` raw image -> ``(H, W)`` output image (0 outside the raw view)."""
        return remap_raw(image, self.camera.resolution, self.size, self.maps)

    def camera_spec(self) -> dict[str, object]:
        """The output camera as a network's input camera (``src.models.spec``): ``width``,
        ``height``, ``intrinsics``, ``row_delay_s`` (seconds between output rows)."""
        return {
            "width": int(self.size[0]),
            "height": int(self.size[1]),
            "intrinsics": [float(x) for x in self.intrinsics],
            "row_delay_s": float(self.row_delay_s),
        }

    @property
    def coverage(self) -> float:
        """Share of the output pixels that the raw view covers."""
        return float(self.valid.mean())


def build_undistortion(
    camera: RsCamera,
    size: tuple[int, int],
    intrinsics: np.ndarray | None = None,
    balance: float = 0.0,
) -> Undistortion:
    """Resample ``camera`` to a pinhole camera of ``size`` (W, H).

    Args:
        camera: the RS camera (its row delay must be known).
        size: output (W, H), both >= 2.
        intrinsics: ``(4,)`` output fx, fy, cx, cy; None = :func:`default_intrinsics`.
        balance: of :func:`default_intrinsics`.
    """
    w, h = (int(size[0]), int(size[1]))
    if w < 2 or h < 2:
        raise RecordingError(f"size must be [W, H] with W, H >= 2, got {list(size)}")
    if camera.row_delay_s is None:
        raise RecordingError(f"{camera.source}: the camera's row delay is unknown")
    k_out = (
        default_intrinsics(camera, (w, h), balance)
        if intrinsics is None
        else np.asarray(intrinsics, dtype=np.float64).reshape(4)
    )
    if not (np.isfinite(k_out).all() and k_out[0] > 0 and k_out[1] > 0):
        raise RecordingError(f"intrinsics must be finite [fx, fy, cx, cy], fx, fy > 0: {k_out}")
    maps, valid, raw_row, lut = undistort_maps(camera, (w, h), k_out)
    return Undistortion(
        camera=camera,
        size=(w, h),
        intrinsics=k_out,
        maps=maps,
        valid=valid,
        raw_row=raw_row,
        lut=lut,
        row_delay_s=processed_row_delay_s(camera.row_delay_s, camera.resolution[1], h),
    )


def undistort_maps(
    camera: RsCamera | CameraCalib, size: tuple[int, int], k_out: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """OpenCV's maps from the pinhole camera ``k_out`` (fx, fy, cx, cy) of ``size`` (W, H) into
    ``camera`` resized to ``size`` (any camera with ``intrinsics``, ``distortion_model``,
    ``distortion`` and ``resolution``; no rotation).

    Returns:
        ``maps`` ``(H, W, 2)`` float32, ``valid`` ``(H, W)`` bool, ``raw_row`` ``(H, W)`` and
        ``lut`` ``(H, W)`` (see :class:`Undistortion`).
    """
    w, h = size
    K = _k(scale_intrinsics(camera.intrinsics, camera.resolution, (w, h)))
    D = np.asarray(camera.distortion, dtype=np.float64)
    P = _k(k_out)
    if camera.distortion_model == "equidistant":
        mx, my = cv2.fisheye.initUndistortRectifyMap(
            K, D.reshape(4, 1), np.eye(3), P, (w, h), cv2.CV_32FC1
        )
    else:
        dist = D if camera.distortion_model == "radtan" else np.zeros(4)
        mx, my = cv2.initUndistortRectifyMap(K, dist, np.eye(3), P, (w, h), cv2.CV_32FC1)
    valid = (
        np.isfinite(mx) & np.isfinite(my) & (mx >= 0) & (mx <= w - 1) & (my >= 0) & (my <= h - 1)
    )
    h_raw = camera.resolution[1]
    raw_row, lut = scan_line_lut(np.where(np.isfinite(my), my, 0.0).astype(np.float32), h_raw)
    return np.stack([mx, my], axis=-1).astype(np.float32), valid, raw_row, lut
