"""EuRoC / ASL recordings with a Kalibr camchain: reader, camchain parsing and writing."""

from src.formats.kalibr import (
    camchain_block,
    camera_from_camchain,
    kalibr_camchain_text,
    read_camchain,
)
from src.data.euroc.reader import read_euroc_recording

__all__ = [
    "camchain_block",
    "camera_from_camchain",
    "kalibr_camchain_text",
    "read_camchain",
    "read_euroc_recording",
]
