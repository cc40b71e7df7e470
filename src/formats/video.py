"""Video container facts the readers check before decoding: which files are videos
(:func:`is_video`), where a video's Gyroflow log is (:func:`find_gyro_log`), and whether an MP4 /
MOV is cut short (:func:`mp4_truncation`, from its top-level boxes: ISO/IEC 14496-12 section 4.2,
a 32-bit size and a 4-character type, size 1 = a 64-bit size follows, size 0 = to the end).
"""

from __future__ import annotations

import struct
from pathlib import Path

__all__ = ["VIDEO_SUFFIXES", "find_gyro_log", "is_video", "mp4_truncation"]

VIDEO_SUFFIXES = (".mp4", ".mov", ".m4v", ".mkv", ".avi", ".360", ".insv", ".lrv")


def is_video(path: Path) -> bool:
    """A video file, by suffix or by the MP4 / MOV ``ftyp`` box."""
    path = Path(path)
    if not path.is_file():
        return False
    if path.suffix.lower() in VIDEO_SUFFIXES:
        return True
    try:
        with path.open("rb") as f:
            return f.read(12)[4:8] == b"ftyp"
    except OSError:
        return False


def find_gyro_log(video: Path) -> Path | None:
    """``<video stem>.gcsv`` beside the video (Gyroflow's sidecar convention), or None."""
    for cand in (video.with_suffix(".gcsv"), video.with_suffix(".GCSV")):
        if cand.is_file():
            return cand
    return None


def mp4_truncation(path: Path) -> str | None:
    """What shows an MP4 / MOV file is cut short (a top-level box running past the end of the
    file), or None (complete, or not an MP4 at all)."""
    size = path.stat().st_size
    pos = 0
    with path.open("rb") as f:
        while pos + 8 <= size:
            f.seek(pos)
            n, kind = struct.unpack(">I4s", f.read(8))
            if n == 1:
                head = f.read(8)
                if len(head) < 8:
                    break
                n = struct.unpack(">Q", head)[0]
            elif n == 0:
                return None
            name = kind.decode("latin-1")
            if pos == 0 and name != "ftyp":
                return None
            if n < 8:
                return f"its '{name}' box at byte {pos} has an impossible size {n}"
            if pos + n > size:
                return (
                    f"its '{name}' box at byte {pos} declares {n} bytes, the file ends "
                    f"{pos + n - size} bytes short (a truncated copy or recording?)"
                )
            pos += n
    return None
