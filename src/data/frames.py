"""The frame source of the folder layouts: one image file per frame (``read_gray``).

The video and bag readers have their own sources (``src.data.video.frames``,
``src.data.rosbag.reader``); all honour :class:`src.formats.recording.FrameSource`.
"""

from __future__ import annotations

from collections.abc import Sequence
from functools import cached_property
from pathlib import Path

import cv2
import numpy as np

from src.data.images import ImageReadError, ImageSizeError, read_gray
from src.utils.errors import InputNotFoundError

__all__ = ["FrameReadError", "ImageFiles"]


class FrameReadError(ImageReadError):
    """A frame of a video or a bag cannot be decoded; the message names the file and frame."""


def _decode(path: Path) -> np.ndarray | None:
    """The image file as decoded (its own channels and depth), None when it does not."""
    data = np.fromfile(path, dtype=np.uint8) if path.is_file() else None
    return cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data is not None and data.size else None


class ImageFiles:
    """Frames from image files (PNG, 8- or 16-bit, grey or colour), checked against ``size``:
    :meth:`read` grey, :meth:`read_colour` in the images' own colour (``channels``)."""

    def __init__(self, paths: Sequence[Path], size: tuple[int, int]) -> None:
        self.paths = list(paths)
        self.size = (int(size[0]), int(size[1]))

    def read(self, i: int) -> np.ndarray:
        try:
            return read_gray(self.paths[i], self.size)
        except InputNotFoundError as err:  # a listed file deleted since the recording was read
            raise ImageReadError(str(err)) from None

    @cached_property
    def channels(self) -> int:
        """3 when the first image that decodes is in colour, else 1 (grey)."""
        for path in self.paths[:8]:
            data = np.fromfile(path, dtype=np.uint8) if Path(path).is_file() else None
            image = (
                cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data is not None and data.size else None
            )
            if image is not None:
                return 3 if image.ndim == 3 else 1
        return 1

    def read_colour(self, i: int) -> np.ndarray:
        """Frame ``i`` as ``(H, W, 3)`` uint8 BGR (alpha dropped, 16 bits scaled as
        ``read_gray`` does); a grey image, or one that does not decode, goes through
        :meth:`read` (``(H, W)``, or its error)."""
        path = Path(self.paths[i])
        image = _decode(path)
        if image is None or image.ndim == 2 or image.dtype not in (np.uint8, np.uint16):
            return self.read(i)
        image = image[:, :, :3]
        if image.dtype == np.uint16:
            image = np.rint(image / 257.0).astype(np.uint8)
        if image.shape[:2] != (self.size[1], self.size[0]):
            raise ImageSizeError(
                f"{path}: image is {image.shape[1]}x{image.shape[0]}, the calibration says "
                f"{self.size[0]}x{self.size[1]}"
            )
        return np.ascontiguousarray(image)

    def close(self) -> None:
        return None
