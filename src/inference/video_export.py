"""``export=video`` of ``src.correct``: the corrected frames as an H.264 MP4 (PyAV / FFmpeg's
libx264), ``<out_dir>/corrected.mp4``, encoded while the run corrects.

:class:`CorrectedVideo` is one of the stream's ``on_frame`` callbacks
(``src.inference.stream.correct_recording``): each corrected frame goes into a bounded queue
and an encoder thread codes it, so decoding, correcting, PNG writing and encoding overlap on the
cores; a resumed run hands it the frames already on disk too (the stream redoes them for its
callbacks), so the video always holds every corrected frame. The stream's nominal rate is the
input's frame rate; each frame's presentation time is its corrected stamp (``times.txt``)
relative to the first, on a 1/90000 s clock, so dropped input frames stay gaps instead of
shifting the rest. Grey frames are coded as ``yuv420p`` (its luma the grey value, chroma
neutral), colour ones (BGR) converted to it by FFmpeg, with the run's ``video_encoder``
(``src.inference.options.VideoEncoder``: libx264's crf and preset), cropped to even sizes
(4:2:0). The file is written
under a temporary name and renamed by :meth:`CorrectedVideo.close`; a run that fails calls
:meth:`CorrectedVideo.abort`, which deletes it. The encoder's busy seconds are the ``encode``
stage of ``summary.json``, the wait for its last frames after the stream ``encode_flush``.
"""

from __future__ import annotations

import os
import queue
import threading
import time
from fractions import Fraction
from pathlib import Path
from typing import Any

import av
import numpy as np

from src.inference.options import VideoEncoder
from src.inference.outdir import VIDEO_NAME
from src.utils.errors import UserError
from src.utils.io import temp_path

__all__ = ["VIDEO_NAME", "CorrectedVideo", "VideoExportError"]


_CLOCK = Fraction(1, 90_000)
_QUEUE = 8  # frames waiting for the encoder: memory stays bounded
_END = object()


class VideoExportError(UserError):
    """The corrected video cannot be written."""


class CorrectedVideo:
    """The ``export=video`` callback (module docstring): ``out_dir/corrected.mp4``.

    Args:
        out_dir: the run's output folder. fps: the input's frame rate (the stream's nominal
        rate; 30 when unknown). encoder: libx264's quality and speed settings (the run's
        ``video_encoder``; None: the defaults).
    """

    needs_rs = False  # the stream makes no RS image for this callback

    def __init__(self, out_dir: Path, fps: float, encoder: VideoEncoder | None = None):
        encoder = VideoEncoder() if encoder is None else encoder
        self.path = Path(out_dir) / VIDEO_NAME
        self.tmp = temp_path(self.path, keep_suffix=True)
        self.rate = Fraction(fps).limit_denominator(1001) if fps > 0 else Fraction(30)
        self.crf, self.preset = int(encoder.crf), str(encoder.preset)
        self.frames = 0
        self.seconds = 0.0  # the encoder thread's busy time
        self._queue: queue.Queue = queue.Queue(maxsize=_QUEUE)
        self._thread: threading.Thread | None = None
        self._error: BaseException | None = None
        self._stop = threading.Event()
        self._size: tuple[int, int] | None = None

    def __call__(self, frame: Any) -> None:
        """Queue ``frame.corrected`` (``(H, W)`` grey or ``(H, W, 3)`` BGR uint8) at
        ``frame.out_ns``."""
        if self._error is not None:
            raise VideoExportError(f"{self.tmp}: encoding failed: {self._error}") from self._error
        h, w = frame.corrected.shape[:2]
        if self._size is None:
            self._size = (w, h)
            self._thread = threading.Thread(target=self._encode, name="video-encoder", daemon=True)
            self._thread.start()
        elif self._size != (w, h):
            raise VideoExportError(
                f"{self.tmp}: frame {frame.out_ns} is {w}x{h}, the first {self._size}"
            )
        if not self._put((int(frame.out_ns), frame.corrected)):
            raise VideoExportError(f"{self.tmp}: encoding failed: {self._error}") from self._error

    def _put(self, item: Any) -> bool:
        """Queue ``item`` for the encoder; False when the encoder thread has ended (it failed:
        nobody would take it). Never blocks on a thread that is gone."""
        while True:
            try:
                self._queue.put(item, timeout=0.2)
                return True
            except queue.Full:
                if not self._thread.is_alive():
                    return False

    def _encode(self) -> None:
        try:
            w, h = self._size
            with av.open(str(self.tmp), mode="w", format="mp4") as container:
                stream = container.add_stream("libx264", rate=self.rate)
                stream.pix_fmt = "yuv420p"
                stream.time_base = _CLOCK
                stream.width, stream.height = w - w % 2, h - h % 2  # 4:2:0 needs even sizes
                stream.options = {"crf": str(self.crf), "preset": self.preset}
                t0, last = None, -1
                while (item := self._queue.get()) is not _END:
                    if self._stop.is_set():
                        continue  # aborting: drain
                    start = time.perf_counter()
                    ns, image = item
                    t0 = ns if t0 is None else t0
                    image = np.ascontiguousarray(image[: stream.height, : stream.width])
                    pixels = "bgr24" if image.ndim == 3 else "gray"
                    frame = av.VideoFrame.from_ndarray(image, format=pixels).reformat(
                        format="yuv420p"
                    )
                    frame.pts = max(round((ns - t0) * 1e-9 / float(_CLOCK)), last + 1)
                    frame.time_base = _CLOCK
                    last = frame.pts
                    for packet in stream.encode(frame):
                        container.mux(packet)
                    self.frames += 1
                    self.seconds += time.perf_counter() - start
                if not self._stop.is_set():
                    start = time.perf_counter()
                    for packet in stream.encode():
                        container.mux(packet)
                    self.seconds += time.perf_counter() - start
        except BaseException as err:  # handed to the stream's thread
            self._error = err
        finally:  # the thread ends here: whoever waits on the queue sees it gone (_put)
            while True:
                try:
                    self._queue.get_nowait()
                except queue.Empty:
                    break

    def close(self) -> Path | None:
        """Encode the frames still queued, finish the file and rename it; None when no frame
        came.

        Raises:
            VideoExportError: the encoder failed (the temporary file is deleted).
        """
        if self._thread is None:
            return None
        self._put(_END)
        self._thread.join()
        self._thread = None
        if self._error is not None:
            self.tmp.unlink(missing_ok=True)
            raise VideoExportError(f"{self.tmp}: encoding failed: {self._error}") from self._error
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Stop encoding and delete the unfinished file; a finished ``corrected.mp4`` of an
        earlier run stays."""
        if self._thread is not None:
            self._stop.set()
            self._put(_END)
            self._thread.join()
            self._thread = None
        self.tmp.unlink(missing_ok=True)
