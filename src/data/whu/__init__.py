"""WHU-style rolling-shutter VI sequences: a layout-driven reader (layout in conf/data/whu.yaml)."""

from src.data.whu.reader import WhuFormatError, WhuSequence, find_sequences, read_sequence
from src.formats.whu import WhuLayout, load_layout

__all__ = [
    "WhuFormatError",
    "WhuLayout",
    "WhuSequence",
    "find_sequences",
    "load_layout",
    "read_sequence",
]
