"""Raw TUM rolling-shutter recordings (the "dso" export): reader and calibration types."""

from src.data.tumrs.reader import (
    RAW_ROW_DELAY_S,
    READOUT_S,
    CameraCalib,
    RawFormatError,
    RawSequence,
    RigCalib,
    find_sequences,
    parse_camchain,
    read_sequence,
)

__all__ = [
    "RAW_ROW_DELAY_S",
    "READOUT_S",
    "CameraCalib",
    "RawFormatError",
    "RawSequence",
    "RigCalib",
    "find_sequences",
    "parse_camchain",
    "read_sequence",
]
