"""Raw TUM rolling-shutter recordings (the "dso" export): the reader.

The calibration types and the sensor's facts are in :mod:`src.formats.sensor`; the camchain is
read by :mod:`src.formats.kalibr`.
"""

from src.data.tumrs.reader import (
    RawFormatError,
    RawSequence,
    find_sequences,
    read_rs_timing,
    read_sequence,
    tumrs_camera,
)

__all__ = [
    "RawFormatError",
    "RawSequence",
    "find_sequences",
    "read_rs_timing",
    "read_sequence",
    "tumrs_camera",
]
