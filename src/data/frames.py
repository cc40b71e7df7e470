"""The frame source of the folder layouts: one image file per frame (``read_gray``).

The video and bag readers have their own sources (``src.data.video.frames``,
``src.data.rosbag.reader``); all honour :class:`src.formats.recording.FrameSource`.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np

from src.data.prepare.images import ImageReadError, read_gray
from src.utils.errors import InputNotFoundError

__all__ = ["FrameReadError", "ImageFiles"]


class FrameReadError(ImageReadError):
    """A frame of a video or a bag cannot be decoded; the message names the file and frame."""


class ImageFiles:
    """Frames from image files (PNG, 8- or 16-bit, grey or colour), checked against ``size``."""

    def __init__(self, paths: Sequence[Path], size: tuple[int, int]) -> None:
        self.paths = list(paths)
        self.size = (int(size[0]), int(size[1]))

    def read(self, i: int) -> np.ndarray:
        try:
            return read_gray(self.paths[i], self.size)
        except InputNotFoundError as err:  # a listed file deleted since the recording was read
            raise ImageReadError(str(err)) from None

    def close(self) -> None:
        return None
