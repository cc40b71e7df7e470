"""Reading the raw camera images (PNG, 8- or 16-bit grayscale) with errors naming the file."""

from __future__ import annotations

from pathlib import Path

import cv2
import numpy as np

from src.utils.errors import InputNotFoundError, UserError

__all__ = ["ImageReadError", "ImageSizeError", "read_gray"]


class ImageReadError(UserError):
    """A raw image is corrupt, unreadable or of the wrong size; the message names the file."""


class ImageSizeError(ImageReadError):
    """A raw image decodes but its size is not the calibration's (a calibration for another
    resolution, when every image has that size)."""


def read_gray(path: str | Path, size: tuple[int, int]) -> np.ndarray:
    """Read one raw image as ``(H, W)`` uint8.

    Args:
        path: image file.
        size: expected (W, H), the calibrated resolution.

    Returns:
        The image; 16-bit images are scaled to 8 bits (``/ 257``), colour ones converted to gray.

    Raises:
        FileNotFoundError: the file does not exist.
        ImageReadError: it cannot be decoded (:class:`ImageSizeError`: its size is not
            ``size``).
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(f"{path}: image file not found")
    data = np.fromfile(path, dtype=np.uint8)
    image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
    if image is None:
        raise ImageReadError(f"{path}: cannot be decoded as an image (corrupt or truncated file)")
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = cv2.cvtColor(image, code)
    if image.dtype == np.uint16:
        image = np.rint(image / 257.0).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise ImageReadError(f"{path}: unsupported pixel type {image.dtype} (want 8 or 16 bit)")
    if image.shape != (size[1], size[0]):
        raise ImageSizeError(
            f"{path}: image is {image.shape[1]}x{image.shape[0]}, the calibration says "
            f"{size[0]}x{size[1]}"
        )
    return image
