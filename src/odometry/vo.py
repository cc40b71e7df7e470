"""A monocular frame-to-frame visual odometry from OpenCV (the downstream check of paper §4.2).

DSO cannot run here, so the effect of RS distortion on a downstream VO is measured with a plain
two-view pipeline: Shi-Tomasi corners (``cv2.goodFeaturesToTrack``) tracked by pyramidal
Lucas-Kanade with a forward-backward check, the essential matrix by RANSAC
(``cv2.findEssentialMat``) and the relative pose by ``cv2.recoverPose`` (chirality check).

Too little parallax for the essential matrix (fast rotation with little translation: a rotation
explains nearly every track, ``rotation_share``) falls back to the rotation-only model: the
homography of normalised coordinates (RANSAC), projected onto the nearest rotation; that step has
no translation.

Scale: a monocular pair gives the translation direction only. ``step_lengths`` (e.g. the
ground-truth distance between the two frames, as in the usual KITTI-style monocular VO
evaluations) set the length of each step; without them every step has unit length. The same
lengths are given to every input (RS, corrected, GS1), so the comparison measures how RS
distortion corrupts rotations and translation directions; the trajectory is then aligned with
Sim(3) before its ATE is computed (``src.odometry.evaluate``).

Conventions: ``T_world_cam`` 4x4 maps camera-frame points into the world (first frame = world);
``rel[i] = T_world_cam[i]^-1 T_world_cam[i+1]`` maps frame ``i+1``'s points into frame ``i``.
``cv2.recoverPose`` returns ``(R, t)`` with ``x_2 = R x_1 + t``, i.e. ``rel = [R | t]^-1``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import cv2
import numpy as np
import torch

from src.geometry import se3_inverse

__all__ = ["VoResult", "monocular_vo", "relative_pose"]

_LK = {
    "winSize": (21, 21),
    "maxLevel": 3,
    "criteria": (cv2.TERM_CRITERIA_EPS | cv2.TERM_CRITERIA_COUNT, 30, 0.01),
}


@dataclass(frozen=True)
class VoResult:
    """Output of :func:`monocular_vo` for ``n`` frames.

    Attributes:
        poses: ``(n, 4, 4)`` estimated ``T_world_cam`` (frame 0 = identity).
        rel: ``(n-1, 4, 4)`` estimated relative poses (frame i+1 -> frame i), unit or given length.
        ok: ``(n-1,)`` bool, false where a pair failed (too few tracks or no essential matrix); a
            failed pair keeps the previous pose (identity step).
        n_inliers: ``(n-1,)`` inliers of the chirality check per pair.
    """

    poses: np.ndarray
    rel: np.ndarray
    ok: np.ndarray
    n_inliers: np.ndarray


def _track(img0: np.ndarray, img1: np.ndarray, max_corners: int) -> tuple[np.ndarray, np.ndarray]:
    """Corners of ``img0`` tracked into ``img1`` (forward-backward error < 1 px), ``(N, 2)`` x2."""
    pts0 = cv2.goodFeaturesToTrack(img0, maxCorners=max_corners, qualityLevel=0.01, minDistance=7)
    if pts0 is None or len(pts0) < 8:
        return np.zeros((0, 2), np.float32), np.zeros((0, 2), np.float32)
    pts1, st1, _ = cv2.calcOpticalFlowPyrLK(img0, img1, pts0, None, **_LK)
    back, st2, _ = cv2.calcOpticalFlowPyrLK(img1, img0, pts1, None, **_LK)
    fb = np.linalg.norm((back - pts0).reshape(-1, 2), axis=1)
    keep = (st1.ravel() == 1) & (st2.ravel() == 1) & (fb < 1.0)
    return pts0.reshape(-1, 2)[keep], pts1.reshape(-1, 2)[keep]


def _rotation_from_homography(
    p0: np.ndarray, p1: np.ndarray, K: np.ndarray, ransac_px: float
) -> tuple[np.ndarray | None, int]:
    """Rotation ``R`` (``x_1 = R x_0``) of a purely rotating camera from tracked points.

    The homography of normalised coordinates is ``R`` up to scale; the nearest rotation (SVD) is
    returned with the RANSAC inlier count.
    """
    Kinv = np.linalg.inv(K)
    n0 = cv2.perspectiveTransform(p0.reshape(-1, 1, 2).astype(np.float64), Kinv)
    n1 = cv2.perspectiveTransform(p1.reshape(-1, 1, 2).astype(np.float64), Kinv)
    Hn, mask = cv2.findHomography(n0, n1, cv2.RANSAC, ransac_px / K[0, 0])
    if Hn is None:
        return None, 0
    U, _, Vt = np.linalg.svd(Hn)
    R = U @ np.diag([1.0, 1.0, np.linalg.det(U @ Vt)]) @ Vt
    return R, int(mask.sum())


def relative_pose(
    img0: np.ndarray,
    img1: np.ndarray,
    K: np.ndarray,
    max_corners: int = 1000,
    ransac_px: float = 1.0,
    min_inliers: int = 15,
    rotation_share: float = 1.0,
) -> tuple[np.ndarray | None, int]:
    """Relative pose of two frames: ``rel`` (frame 1 -> frame 0, unit translation) or None.

    Args:
        img0, img1: ``(H, W)`` uint8 images.
        K: ``(3, 3)`` pinhole camera matrix.
        max_corners: corners detected in ``img0``.
        ransac_px: RANSAC threshold (px, distance to the epipolar line).
        min_inliers: fewer chirality inliers than this = failure.
        rotation_share: the rotation-only model is kept when its homography inliers reach this
            share of the essential matrix's chirality inliers.

    Returns:
        ``(rel (4, 4) or None, number of inliers)``.
    """
    p0, p1 = _track(img0, img1, max_corners)
    if len(p0) < max(8, min_inliers):
        return None, 0
    K = np.asarray(K, dtype=np.float64)
    E, mask = cv2.findEssentialMat(p0, p1, K, method=cv2.RANSAC, prob=0.999, threshold=ransac_px)
    n = 0
    if E is not None and E.shape[0] >= 3:
        # no distance cut of the chirality check: small baselines put points far away
        n, R, t, _, _ = cv2.recoverPose(E[:3], p0, p1, K, distanceThresh=1e6, mask=mask)
    R_h, n_h = _rotation_from_homography(p0, p1, K, ransac_px)
    if n < min_inliers or (R_h is not None and n_h >= rotation_share * n):
        # the rotation explains (nearly) every track: too little parallax for the essential
        # matrix; keep the rotation-only model (no translation for this step)
        if R_h is None or n_h < min_inliers:
            return None, int(max(n, n_h))
        R, t, n = R_h, np.zeros(3), n_h
    T_10 = np.eye(4)
    T_10[:3, :3] = R
    T_10[:3, 3] = t.ravel()
    return se3_inverse(torch.from_numpy(T_10)).numpy(), int(n)


def monocular_vo(
    images: Sequence[np.ndarray],
    K: np.ndarray,
    step_lengths: np.ndarray | None = None,
    max_corners: int = 1000,
    ransac_px: float = 1.0,
    min_inliers: int = 15,
    rotation_share: float = 1.0,
) -> VoResult:
    """Frame-to-frame monocular VO over a sequence of images.

    Args:
        images: ``n`` ``(H, W)`` uint8 grey images (n >= 2).
        K: ``(3, 3)`` pinhole camera matrix of the images.
        step_lengths: ``(n-1,)`` length of each step (e.g. ground truth), or None for unit steps.
        max_corners, ransac_px, min_inliers, rotation_share: as for :func:`relative_pose`.

    Returns:
        The :class:`VoResult`.
    """
    n = len(images)
    if n < 2:
        raise ValueError(f"monocular_vo: needs at least 2 images, got {n}")
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3):
        raise ValueError(f"monocular_vo: K must be (3, 3), got {K.shape}")
    if step_lengths is not None:
        step_lengths = np.asarray(step_lengths, dtype=np.float64)
        if step_lengths.shape != (n - 1,):
            raise ValueError(
                f"monocular_vo: step_lengths must be ({n - 1},), got {step_lengths.shape}"
            )
    for i, img in enumerate(images):
        if img.ndim != 2 or img.dtype != np.uint8:
            raise ValueError(
                f"monocular_vo: image {i} must be (H, W) uint8, got {img.shape} {img.dtype}"
            )
    poses = np.tile(np.eye(4), (n, 1, 1))
    rels = np.tile(np.eye(4), (n - 1, 1, 1))
    ok = np.zeros(n - 1, dtype=bool)
    inliers = np.zeros(n - 1, dtype=np.int64)
    for i in range(n - 1):  # one loop step per frame pair (the pipeline is sequential)
        rel, inliers[i] = relative_pose(
            images[i], images[i + 1], K, max_corners, ransac_px, min_inliers, rotation_share
        )
        if rel is not None:
            ok[i] = True
            if step_lengths is not None:
                rel[:3, 3] *= step_lengths[i]
            rels[i] = rel
        poses[i + 1] = poses[i] @ rels[i]
    return VoResult(poses=poses, rel=rels, ok=ok, n_inliers=inliers)
