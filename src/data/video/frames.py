"""The frames of a video file (MP4 / MOV / MKV...), decoded with PyAV, each with its presentation
time.

:func:`index_video` reads the container once without decoding (packets only: cheap) to list the
presentation time of every frame, its key frames and the gaps between frames; :class:`VideoFrames`
then decodes on demand. Reading the frames in order decodes each frame once; a jump backwards (or
far ahead) seeks to the key frame before it and decodes forward from there.

The grey image of a frame is its luma plane (``Y`` of a YUV video) in full range: a video coded
in limited ("TV", 16..235) range is expanded to 0..255, a full-range ("JPEG", ``yuvj*``) one is
taken as it is; a frame in an RGB format is converted by FFmpeg's ``gray`` conversion.
"""

from __future__ import annotations

import threading
from dataclasses import dataclass
from fractions import Fraction
from functools import cached_property
from pathlib import Path

import av
import numpy as np

from src.data.frames import FrameReadError
from src.formats.recording import RecordingError

__all__ = ["VideoFrames", "VideoIndex", "frame_gaps", "index_video", "luma"]

# a step between frames larger than this many nominal frame intervals counts as dropped frames
_GAP_FACTOR = 1.5
# decoding forward from the current position beats seeking for jumps up to this many frames
_MAX_DECODE_AHEAD = 48
_LIMITED_LUT = np.clip(np.rint((np.arange(256) - 16) * 255.0 / 219.0), 0, 255).astype(np.uint8)


@dataclass(frozen=True)
class VideoIndex:
    """What the container says about its video stream (no frame decoded).

    Attributes:
        path: the file.
        stream: index of the video stream in the container.
        size: ``(W, H)`` of the coded frames.
        pts: ``(N,)`` int64 presentation times of the frames in stream ``time_base`` units, in
            presentation order.
        time_base: seconds per ``pts`` unit.
        frame_ns: ``(N,)`` int64 presentation times in ns (``pts * time_base``).
        keyframes: ``(N,)`` bool, frames decoding can start from.
        rate: the stream's nominal frame rate (frames/s).
        codec: the codec's name.
    """

    path: Path
    stream: int
    size: tuple[int, int]
    pts: np.ndarray
    time_base: Fraction
    frame_ns: np.ndarray
    keyframes: np.ndarray
    rate: float
    codec: str


def _open(path: Path) -> av.container.InputContainer:
    try:
        return av.open(str(path))
    except FileNotFoundError:
        raise RecordingError(f"{path}: video file not found") from None
    except av.error.FFmpegError as err:
        raise RecordingError(
            f"{path}: cannot be read as a video ({err.strerror or err}; a truncated or corrupt "
            "file?)"
        ) from None


def index_video(path: str | Path) -> VideoIndex:
    """List the frames of the first video stream of ``path`` (see the module docstring).

    Raises:
        RecordingError: the file is missing, is no video, is truncated or corrupt (a packet
            cut short, no frame), or two frames share a presentation time.
    """
    path = Path(path)
    container = _open(path)
    try:
        if not container.streams.video:
            raise RecordingError(f"{path}: the file has no video stream")
        vs = container.streams.video[0]
        if vs.time_base is None:
            raise RecordingError(f"{path}: the video stream has no time base")
        pts, keys = [], []
        try:
            for packet in container.demux(vs):
                if packet.size == 0:  # the demuxer's flush packet
                    continue
                if packet.pts is None:
                    raise RecordingError(
                        f"{path}: video packet {len(pts)} has no presentation time (a corrupt "
                        "or truncated file)"
                    )
                pts.append(int(packet.pts))
                keys.append(bool(packet.is_keyframe))
        except av.error.FFmpegError as err:
            raise RecordingError(
                f"{path}: the video stream breaks off after {len(pts)} frames "
                f"({err.strerror or err}): a truncated or corrupt file"
            ) from None
        if not pts:
            raise RecordingError(f"{path}: the video stream holds no frame")
        order = np.argsort(np.asarray(pts, dtype=np.int64), kind="stable")
        p = np.asarray(pts, dtype=np.int64)[order]
        k = np.asarray(keys, dtype=bool)[order]
        dup = np.nonzero(np.diff(p) <= 0)[0]
        if dup.size:
            raise RecordingError(
                f"{path}: frames {int(dup[0])} and {int(dup[0]) + 1} share the presentation time "
                f"{int(p[dup[0]])} (x {vs.time_base} s): a corrupt file"
            )
        tb = Fraction(vs.time_base)
        ns = np.array([round(int(t) * tb * 1_000_000_000) for t in p], dtype=np.int64)
        rate = float(vs.average_rate or vs.guessed_rate or 0.0)
        if rate <= 0 and len(ns) > 1:
            rate = 1e9 / float(np.median(np.diff(ns)))
        ctx = vs.codec_context
        size = (int(ctx.width), int(ctx.height))
        codec = str(ctx.name)
        stream = int(vs.index)
    finally:
        container.close()
    # a cut-off last packet still demuxes; decoding the last frame finds it (VideoFrames)
    return VideoIndex(path, stream, size, p, tb, ns, k, rate, codec)


def frame_gaps(frame_ns: np.ndarray, rate: float) -> list[dict[str, float | int]]:
    """Gaps in the presentation times: steps longer than 1.5 nominal frame intervals (dropped
    frames), each as ``{"after_frame", "gap_s", "missing_frames"}``. The nominal interval is the
    median step (a container's average rate counts the gaps in; ``rate`` is not used for it), the
    shortest one with fewer than five steps."""
    if len(frame_ns) < 2:
        return []
    step = np.diff(frame_ns).astype(np.float64) * 1e-9
    nominal = float(np.median(step) if len(step) >= 5 else step.min())
    out = []
    for i in np.nonzero(step > _GAP_FACTOR * nominal)[0]:
        out.append(
            {
                "after_frame": int(i),
                "gap_s": float(step[i]),
                "missing_frames": round(step[i] / nominal) - 1,
            }
        )
    return out


def luma(frame: av.VideoFrame) -> np.ndarray:
    """The ``(H, W)`` uint8 full-range grey image of a decoded frame (module docstring)."""
    name = frame.format.name
    if name.startswith(("yuv", "yuvj", "nv12", "nv21", "gray")) and not name.endswith(("le", "be")):
        plane = frame.planes[0]
        y = np.frombuffer(plane, np.uint8).reshape(frame.height, plane.line_size)[:, : frame.width]
        limited = not name.startswith(("yuvj", "gray")) and frame.color_range != 2  # 2: JPEG
        return _LIMITED_LUT[y] if limited else y.copy()
    return frame.to_ndarray(format="gray")


class VideoFrames:
    """Decode the frames of an indexed video on demand (a
    :class:`~src.formats.recording.FrameSource`).

    ``read(i)`` returns frame ``i`` (presentation order) as ``(H, W)`` uint8 grey; frames read
    in order are decoded once. Thread-safe (one decoder, a lock).
    """

    def __init__(self, index: VideoIndex) -> None:
        self.index = index
        self._pos = {int(t): i for i, t in enumerate(index.pts)}
        self._key = np.nonzero(index.keyframes)[0]
        self._lock = threading.Lock()
        self._container: av.container.InputContainer | None = None
        self._frames = None
        self._next = -1  # index of the frame the decoder yields next (-1: unknown)

    def _restart(self, i: int) -> None:
        """Position the decoder at the key frame at or before frame ``i``."""
        if self._container is None:
            self._container = _open(self.index.path)
            self._container.streams[self.index.stream].thread_type = "AUTO"
        vs = self._container.streams[self.index.stream]
        before = self._key[self._key <= i]
        start = int(before[-1]) if before.size else 0
        self._container.seek(int(self.index.pts[start]), stream=vs, backward=True)
        self._frames = self._container.decode(vs)
        self._next = -1

    def _error(self, i: int, why: str) -> FrameReadError:
        t = self.index.frame_ns[i] * 1e-9
        return FrameReadError(f"{self.index.path}: frame {i} (t={t:.6f} s) {why}")

    def read(self, i: int) -> np.ndarray:
        """Frame ``i`` as ``(H, W)`` uint8 grey (its luma, module docstring)."""
        return self._read(i, luma)

    def read_colour(self, i: int) -> np.ndarray:
        """Frame ``i`` as ``(H, W, 3)`` uint8 BGR (FFmpeg's conversion)."""
        return self._read(i, lambda frame: frame.to_ndarray(format="bgr24"))

    @cached_property
    def channels(self) -> int:
        """1 for a grey video (a grey pixel format, or YUV whose first frame has neutral chroma:
        a grey picture coded in colour, as the simulator writes), else 3."""
        frame = self._read(0, lambda f: f)
        name = frame.format.name
        if name.startswith("gray"):
            return 1
        if name.startswith(("yuv", "yuvj")) and not name.endswith(("le", "be")):
            chroma = [np.frombuffer(p, np.uint8).reshape(p.height, p.line_size)[:, : p.width]
                      for p in frame.planes[1:3]]  # fmt: skip
            if all(abs(int(c.min()) - 128) <= 1 and abs(int(c.max()) - 128) <= 1 for c in chroma):
                return 1
        return 3

    def _read(self, i: int, convert) -> np.ndarray:
        n = len(self.index.pts)
        if not 0 <= i < n:
            raise IndexError(f"{self.index.path}: frame {i} out of range (0..{n - 1})")
        with self._lock:
            if self._frames is None or not (self._next >= 0 and i >= self._next and
                                             i - self._next <= _MAX_DECODE_AHEAD):  # fmt: skip
                self._restart(i)
            while True:
                try:
                    frame = next(self._frames)
                except StopIteration:
                    self._frames = None
                    raise self._error(
                        i, "is missing: the video ends before it (truncated?)"
                    ) from None
                except av.error.FFmpegError as err:
                    self._frames = None
                    raise self._error(i, f"cannot be decoded ({err.strerror or err})") from None
                if frame.pts is None:
                    continue
                j = self._pos.get(int(frame.pts))
                if j is None:
                    continue
                self._next = j + 1
                if j == i:
                    break
                if j > i:  # the decoder skipped the frame wanted
                    self._frames = None
                    raise self._error(i, "cannot be decoded (the decoder skipped it)")
            image = convert(frame)
        if not isinstance(image, np.ndarray):
            return image
        w, h = self.index.size
        if image.shape[:2] != (h, w):
            raise self._error(i, f"is {image.shape[1]}x{image.shape[0]}, the stream says {w}x{h}")
        return image

    def close(self) -> None:
        with self._lock:
            if self._container is not None:
                self._container.close()
            self._container = None
            self._frames = None
            self._next = -1
