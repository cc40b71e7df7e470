"""Raw TUM rolling-shutter recordings (the "dso" export): the reader.

The calibration types and the sensor's facts are in :mod:`src.formats.sensor`.
"""

from src.data.tumrs.reader import (
    RawFormatError,
    RawSequence,
    find_sequences,
    parse_camchain,
    read_sequence,
)

__all__ = [
    "RawFormatError",
    "RawSequence",
    "find_sequences",
    "parse_camchain",
    "read_sequence",
]
