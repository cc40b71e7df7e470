"""Sparse features tracked between consecutive frames (OpenCV's pyramidal Lucas-Kanade).

Every consecutive frame pair ``(i, i + 1)`` gets its own set of corners (Shi-Tomasi,
``cv2.goodFeaturesToTrack``) found in frame ``i`` and tracked into frame ``i + 1``
(``cv2.calcOpticalFlowPyrLK``), kept only where tracking back from ``i + 1`` lands within
``fb_max_px`` of the start (the forward-backward check of Kalal et al. 2010). Coordinates are
the pixels of the images given (raw pixels for the calibration, the output camera's for the
quality metrics); the raw row of a point is its capture time (``src.formats.sensor.row_time_s``).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable
from dataclasses import dataclass

import cv2
import numpy as np

__all__ = ["TrackOptions", "Tracks", "track_frames", "track_pair"]


@dataclass(frozen=True)
class TrackOptions:
    """Settings of the tracker.

    Attributes:
        max_corners: corners per frame pair.
        quality: Shi-Tomasi quality level (relative to the best corner).
        min_distance_px: least distance between two corners.
        win: Lucas-Kanade window size (pixels).
        levels: pyramid levels above the image (motion up to about ``win * 2**levels / 2``).
        fb_max_px: largest forward-backward distance of a kept track.
        border_px: corners this close to the image border or to an invalid pixel are dropped.
    """

    max_corners: int = 300
    quality: float = 0.01
    min_distance_px: float = 12.0
    win: int = 21
    levels: int = 4
    fb_max_px: float = 0.5
    border_px: int = 8


@dataclass
class Tracks:
    """Tracked points of many frame pairs, concatenated.

    Attributes:
        pair: ``(N,)`` int64 index of each point's pair in ``pairs``.
        xy_a: ``(N, 2)`` float64 pixel (column, row) in the first frame of its pair.
        xy_b: ``(N, 2)`` the same point in the second frame.
        pairs: ``(P, 2)`` int64 frame indices ``(i, j)`` of each pair (``j = i + 1``).
    """

    pair: np.ndarray
    xy_a: np.ndarray
    xy_b: np.ndarray
    pairs: np.ndarray

    def __len__(self) -> int:
        return len(self.pair)

    def counts(self) -> np.ndarray:
        """``(P,)`` points per pair."""
        return np.bincount(self.pair, minlength=len(self.pairs))

    def subset(self, keep_pairs: np.ndarray) -> Tracks:
        """Only the pairs whose index is in ``keep_pairs`` (renumbered in that order)."""
        keep_pairs = np.asarray(keep_pairs, dtype=np.int64)
        new = -np.ones(len(self.pairs), dtype=np.int64)
        new[keep_pairs] = np.arange(len(keep_pairs))
        sel = new[self.pair] >= 0
        return Tracks(new[self.pair[sel]], self.xy_a[sel], self.xy_b[sel], self.pairs[keep_pairs])


def track_pair(
    a: np.ndarray, b: np.ndarray, opts: TrackOptions, mask: np.ndarray | None = None
) -> tuple[np.ndarray, np.ndarray]:
    """Corners of ``a`` tracked into ``b`` (both ``(H, W)`` uint8): ``(n, 2)`` and ``(n, 2)``.

    ``mask`` ``(H, W)`` bool: where corners may lie (None: everywhere but the border).
    """
    h, w = a.shape
    allowed = np.zeros((h, w), dtype=np.uint8)
    m = opts.border_px
    allowed[m : h - m, m : w - m] = 255
    if mask is not None:
        eroded = cv2.erode(mask.astype(np.uint8) * 255, np.ones((2 * m + 1, 2 * m + 1), np.uint8))
        allowed &= eroded
    corners = cv2.goodFeaturesToTrack(
        a, opts.max_corners, opts.quality, opts.min_distance_px, mask=allowed, blockSize=7
    )
    if corners is None or len(corners) == 0:
        return np.zeros((0, 2)), np.zeros((0, 2))
    p0 = corners.astype(np.float32).reshape(-1, 1, 2)
    lk = dict(
        winSize=(opts.win, opts.win),
        maxLevel=opts.levels,
        criteria=(cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
    )
    p1, st1, _ = cv2.calcOpticalFlowPyrLK(a, b, p0, None, **lk)
    p0r, st2, _ = cv2.calcOpticalFlowPyrLK(b, a, p1, None, **lk)
    fb = np.linalg.norm((p0r - p0).reshape(-1, 2), axis=1)
    q = p1.reshape(-1, 2)
    inside = (q[:, 0] >= m) & (q[:, 0] <= w - 1 - m) & (q[:, 1] >= m) & (q[:, 1] <= h - 1 - m)
    if mask is not None:
        qi = np.clip(np.rint(q).astype(int), 0, [w - 1, h - 1])
        inside &= mask[qi[:, 1], qi[:, 0]]
    ok = (st1.reshape(-1) == 1) & (st2.reshape(-1) == 1) & (fb < opts.fb_max_px) & inside
    return p0.reshape(-1, 2)[ok].astype(np.float64), q[ok].astype(np.float64)


def track_frames(
    frames: Iterable[tuple[int, np.ndarray]],
    opts: TrackOptions | None = None,
    mask: np.ndarray | None = None,
    progress: Callable[[int], None] | None = None,
) -> Tracks:
    """Track every consecutive pair of ``frames`` (``(index, image)`` in increasing index; a
    gap in the indices starts a new run, no pair spans it).

    Args:
        frames: the images.
        opts: tracker settings.
        mask: ``(H, W)`` bool where corners may lie.
        progress: called with 1 after each frame.
    """
    opts = opts or TrackOptions()
    pair, xa, xb, pairs = [], [], [], []
    prev: tuple[int, np.ndarray] | None = None
    for i, image in frames:
        if prev is not None and i == prev[0] + 1:
            a, b = track_pair(prev[1], image, opts, mask)
            pair.append(np.full(len(a), len(pairs), dtype=np.int64))
            xa.append(a)
            xb.append(b)
            pairs.append((prev[0], i))
        prev = (i, image)
        if progress is not None:
            progress(1)
    if not pairs:
        return Tracks(
            np.zeros(0, np.int64), np.zeros((0, 2)), np.zeros((0, 2)), np.zeros((0, 2), np.int64)
        )
    return Tracks(
        np.concatenate(pair), np.concatenate(xa), np.concatenate(xb), np.asarray(pairs, np.int64)
    )
