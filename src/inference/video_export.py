"""``export=video`` of ``src.correct``: the corrected frames as an H.264 MP4 (PyAV / FFmpeg's
libx264), ``<out_dir>/corrected.mp4``.

The stream's nominal rate is the input's frame rate; each frame's presentation time is its
corrected stamp (``times.txt``) relative to the first, on a 1/90000 s clock, so dropped input
frames stay gaps instead of shifting the rest. Grey frames are coded as ``yuv420p`` (its luma the
grey value, chroma neutral) with ``crf`` 18 (visually lossless); the file is written under a
temporary name and renamed when complete. Decode and encode times are in ``summary.json``
(``outputs_seconds``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np

from src.utils.errors import UserError
from src.utils.io import temp_path

__all__ = ["VIDEO_NAME", "VideoExportError", "export_video"]

VIDEO_NAME = "corrected.mp4"
_CLOCK = Fraction(1, 90_000)


class VideoExportError(UserError):
    """The corrected video cannot be written."""


def export_video(out_dir: Path, out_ns: Sequence[int], fps: float, crf: int = 18) -> Path:
    """Encode ``out_dir/frames/<ns>.png`` (in ``out_ns`` order) into ``out_dir/corrected.mp4``.

    Raises:
        VideoExportError: no frame, a frame missing, frames of different sizes.
    """
    out_dir = Path(out_dir)
    if not len(out_ns):
        raise VideoExportError(f"{out_dir}: no corrected frame to write into {VIDEO_NAME}")
    path = out_dir / VIDEO_NAME
    tmp = temp_path(path, keep_suffix=True)
    rate = Fraction(fps).limit_denominator(1001) if fps > 0 else Fraction(30)
    t0 = int(out_ns[0])
    size = None
    try:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            stream = container.add_stream("libx264", rate=rate)
            stream.pix_fmt = "yuv420p"
            stream.time_base = _CLOCK
            stream.options = {"crf": str(int(crf)), "preset": "veryfast"}
            last = -1
            for t in out_ns:
                frame_path = out_dir / "frames" / f"{int(t)}.png"
                image = cv2.imread(str(frame_path), cv2.IMREAD_GRAYSCALE)
                if image is None:
                    raise VideoExportError(f"{frame_path}: corrected frame missing or unreadable")
                h, w = image.shape
                if size is None:
                    size = (w, h)
                    stream.width, stream.height = w - w % 2, h - h % 2  # 4:2:0 needs even sizes
                elif size != (w, h):
                    raise VideoExportError(f"{frame_path}: {w}x{h}, the first frame {size}")
                image = np.ascontiguousarray(image[: stream.height, : stream.width])
                frame = av.VideoFrame.from_ndarray(image, format="gray").reformat(format="yuv420p")
                pts = round((int(t) - t0) * 1e-9 / float(_CLOCK))
                frame.pts = max(pts, last + 1)
                frame.time_base = _CLOCK
                last = frame.pts
                for packet in stream.encode(frame):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
