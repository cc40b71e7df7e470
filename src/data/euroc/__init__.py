"""EuRoC / ASL recordings with a Kalibr camchain: the reader (the camchain itself is read and
written by :mod:`src.formats.kalibr`, the project's one camchain reader and writer)."""

from src.data.euroc.reader import read_euroc_recording

__all__ = ["read_euroc_recording"]
