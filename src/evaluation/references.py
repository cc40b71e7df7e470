"""Reference methods that need no training: gyroscope integration, oracle poses, and the paper
authors' image rectification.

- **Gyro integration** (rotation-only): the row gyroscope (already in the rectified cam1 frame in
  the processed set) is integrated from row 0 over the row times; the row poses are pure rotations
  and the flow is the depth-independent homography flow ``K R_v K^-1``
  (``src.geometry.rotation_only_flow``). Exact for a rotating camera with noise-free gyro; blind
  to translation.
- **Oracle poses**: the ground-truth row poses with the *predicted* depth, i.e.
  ``src.geometry.rs_to_gs_flow(depth_pred, row_poses_gt, k, lut)``: the EPE that the depth errors
  alone cost (used directly by ``src.evaluation.pipeline``).

- **The authors' rectification** (their scripts' way of turning a forward RS->GS1 flow into a
  corrected image, reproduced with numpy + OpenCV; the baseline of ``src.correction`` in the
  benchmarks): the flow is inverted by nearest-pixel splatting (:func:`splat_inverse_flow`), the
  holes are filled column by column by linear interpolation over the rows
  (:func:`fill_columns_loop`, as they do; :func:`fill_columns_vectorised`: the same without the
  loop), and the RS image is resampled with ``cv2.remap`` (:func:`reference_rectify`).

The gyro reference's flow (:func:`src.geometry.imu.gyro_flow`) and the integration itself
(trapezoidal rule from row 0, conventions) are in :mod:`src.geometry.imu`, shared with the gyro
prior of RsPoseNet and the training-time gyro reference of the pose module.
"""

from __future__ import annotations

from collections.abc import Callable

import cv2
import numpy as np

__all__ = [
    "fill_columns_loop",
    "fill_columns_vectorised",
    "reference_rectify",
    "splat_inverse_flow",
]


def splat_inverse_flow(flow: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Invert a forward flow by nearest-pixel splatting.

    Args:
        flow: ``(H, W, 2)`` forward RS->GS flow, NaN = unknown.

    Returns:
        ``(inverse (H, W, 2) float32, known (H, W) bool)``: at GS pixel ``q`` the value ``-F(p)``
        of an RS pixel ``p`` whose ``p + F(p)`` rounds to ``q`` (the last one in row-major order),
        and where such a pixel exists.
    """
    h, w = flow.shape[:2]
    v, u = np.mgrid[0:h, 0:w]
    qu = np.rint(u + flow[..., 0])
    qv = np.rint(v + flow[..., 1])
    ok = np.isfinite(qu) & np.isfinite(qv) & (qu >= 0) & (qu < w) & (qv >= 0) & (qv < h)
    inv = np.zeros((h, w, 2), np.float32)
    known = np.zeros((h, w), bool)
    qi, qj = qv[ok].astype(np.int64), qu[ok].astype(np.int64)
    inv[qi, qj] = -flow[ok]
    known[qi, qj] = True
    return inv, known


def fill_columns_loop(inv: np.ndarray, known: np.ndarray) -> np.ndarray:
    """Fill holes column by column with ``np.interp`` over the rows (the reference's loop).

    Args:
        inv: ``(H, W, 2)`` values, valid where ``known``.
        known: ``(H, W)`` bool.

    Returns:
        ``(H, W, 2)``: known values kept; holes linearly interpolated between the nearest known rows
        above and below (the nearest one beyond the ends); a column without any known pixel is 0.
    """
    out = inv.copy()
    rows = np.arange(inv.shape[0])
    for j in range(inv.shape[1]):  # per column, as the reference implementation
        k = known[:, j]
        if not k.any():
            out[:, j] = 0.0
            continue
        for c in range(2):
            out[:, j, c] = np.interp(rows, rows[k], inv[k, j, c])
    return out


def fill_columns_vectorised(inv: np.ndarray, known: np.ndarray) -> np.ndarray:
    """:func:`fill_columns_loop` without the loop: running max / min of the known row indices."""
    h = inv.shape[0]
    rows = np.arange(h)[:, None]
    prev = np.maximum.accumulate(np.where(known, rows, -1), axis=0)
    nxt = np.minimum.accumulate(np.where(known, rows, h)[::-1], axis=0)[::-1]
    has_prev, has_next = prev >= 0, nxt < h
    p = np.where(has_prev, prev, np.where(has_next, nxt, 0))
    q = np.where(has_next, nxt, p)
    val_p = np.take_along_axis(inv, p[..., None], axis=0)
    val_q = np.take_along_axis(inv, q[..., None], axis=0)
    span = np.maximum(q - p, 1)
    t = np.where(q > p, (rows - p) / span, 0.0)[..., None]
    out = (1.0 - t) * val_p + t * val_q
    out[~(has_prev | has_next)] = 0.0
    return out.astype(inv.dtype)


def reference_rectify(
    image: np.ndarray,
    flow: np.ndarray,
    fill: Callable[[np.ndarray, np.ndarray], np.ndarray] = fill_columns_loop,
) -> np.ndarray:
    """The reference rectification of one frame: splat-invert, fill columns, ``cv2.remap``.

    Args:
        image: ``(H, W)`` uint8 RS image.
        flow: ``(H, W, 2)`` forward RS->GS flow (NaN = unknown).
        fill: the column-wise hole filling (:func:`fill_columns_loop` or the vectorised one).

    Returns:
        ``(H, W)`` uint8 corrected image (0 where the source lies outside the RS image).
    """
    h, w = image.shape
    inv, known = splat_inverse_flow(flow)
    inv = fill(inv, known)
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    map_x = u + inv[..., 0]
    map_y = v + inv[..., 1]
    return cv2.remap(image, map_x, map_y, cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT)
