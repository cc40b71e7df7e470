"""Scoring a VO trajectory against ground truth: ATE after Sim(3) alignment (evo) and per-pair
rotation errors, and the RS / corrected / GS1 comparison of one processed test sequence.

Conventions: poses are ``T_world_cam`` 4x4 (camera -> world). The ground truth of a processed
sequence is ``pose_w_cam1.txt`` (T_world_cam1 at the first row's time, quaternion xyzw), which is
also the pose of its GS1 image; the VO of GS1 images should therefore recover it exactly up to
similarity.
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping, Sequence

import numpy as np
import torch
from evo.core import metrics as evo_metrics
from evo.core.geometry import GeometryException
from evo.core.trajectory import PoseTrajectory3D

from src.geometry import matrix_to_axis_angle, quaternion_xyzw_to_matrix, se3_compose, se3_inverse
from src.odometry.vo import monocular_vo

__all__ = [
    "ate_sim3",
    "gt_poses_from_table",
    "relative_poses",
    "rotation_errors_deg",
    "vo_comparison",
]


def gt_poses_from_table(pose_w_cam1: np.ndarray) -> np.ndarray:
    """``(n, 8)`` rows ``index, tx, ty, tz, qx, qy, qz, qw`` -> ``(n, 4, 4)`` T_world_cam1."""
    table = np.asarray(pose_w_cam1, dtype=np.float64)
    if table.ndim != 2 or table.shape[1] != 8:
        raise ValueError(f"gt_poses_from_table: expected (n, 8), got {table.shape}")
    T = np.tile(np.eye(4), (len(table), 1, 1))
    T[:, :3, :3] = quaternion_xyzw_to_matrix(torch.from_numpy(table[:, 4:8])).numpy()
    T[:, :3, 3] = table[:, 1:4]
    return T


def relative_poses(poses: np.ndarray) -> np.ndarray:
    """``(n, 4, 4)`` T_world_cam -> ``(n-1, 4, 4)`` ``T_i^-1 T_{i+1}``."""
    P = torch.from_numpy(np.asarray(poses, dtype=np.float64))
    return se3_compose(se3_inverse(P[:-1]), P[1:]).numpy()


def rotation_errors_deg(rel_est: np.ndarray, rel_gt: np.ndarray) -> np.ndarray:
    """Angle (degrees) of ``R_est^T R_gt`` for each pair: ``(m, 4, 4)`` x2 -> ``(m,)``."""
    a = torch.from_numpy(np.asarray(rel_est, dtype=np.float64)[:, :3, :3])
    b = torch.from_numpy(np.asarray(rel_gt, dtype=np.float64)[:, :3, :3])
    return np.degrees(matrix_to_axis_angle(a.transpose(-1, -2) @ b).norm(dim=-1).numpy())


def ate_sim3(
    est: np.ndarray, gt: np.ndarray, timestamps: np.ndarray | None = None
) -> dict[str, float]:
    """Absolute trajectory error after Sim(3) (Umeyama, scale corrected) alignment, with evo.

    Args:
        est: ``(n, 4, 4)`` estimated T_world_cam.
        gt: ``(n, 4, 4)`` ground-truth T_world_cam.
        timestamps: ``(n,)`` seconds (only labels here; default ``0..n-1``).

    Returns:
        ``{"rmse", "mean", "max", "scale", "sim3"}`` (metres of the ground truth; ``scale`` of
        the alignment; ``sim3`` 1.0, or 0.0 where the estimate has no extent (every step
        rotation-only) and only its origin is aligned).
    """
    est = np.asarray(est, dtype=np.float64)
    gt = np.asarray(gt, dtype=np.float64)
    if est.shape != gt.shape or est.ndim != 3 or est.shape[1:] != (4, 4) or len(est) < 3:
        raise ValueError(
            f"ate_sim3: est and gt must be (n, 4, 4) with n >= 3, got {est.shape} {gt.shape}"
        )
    stamps = (
        np.arange(len(est), dtype=np.float64)
        if timestamps is None
        else np.asarray(timestamps, float)
    )
    ref = PoseTrajectory3D(poses_se3=list(gt), timestamps=stamps)
    traj = PoseTrajectory3D(poses_se3=list(est), timestamps=stamps.copy())
    traj = copy.deepcopy(traj)
    try:
        _, _, scale = traj.align(ref, correct_scale=True)
        how = 1.0
    except GeometryException:  # an estimate without extent (every step rotation-only)
        traj.align_origin(ref)
        scale, how = 1.0, 0.0
    ape = evo_metrics.APE(evo_metrics.PoseRelation.translation_part)
    ape.process_data((ref, traj))
    stats = ape.get_all_statistics()
    return {
        "rmse": float(stats["rmse"]),
        "mean": float(stats["mean"]),
        "max": float(stats["max"]),
        "scale": float(scale),
        "sim3": how,
    }


def vo_comparison(
    inputs: Mapping[str, Sequence[np.ndarray]],
    K: np.ndarray,
    gt_poses: np.ndarray,
    timestamps: np.ndarray | None = None,
    use_gt_scale: bool = True,
    **vo_kwargs,
) -> dict[str, dict[str, float]]:
    """Run :func:`src.odometry.vo.monocular_vo` on several image sequences of the same frames.

    Args:
        inputs: name (e.g. ``"rs"``, ``"corrected"``, ``"gs1"``) -> ``n`` ``(H, W)`` uint8 images.
        K: ``(3, 3)`` camera matrix shared by all inputs.
        gt_poses: ``(n, 4, 4)`` ground-truth T_world_cam of the frames.
        timestamps: ``(n,)`` seconds, or None.
        use_gt_scale: give the VO the ground-truth step lengths (see ``src.odometry.vo``).
        **vo_kwargs: passed to ``monocular_vo``.

    Returns:
        name -> ``{"ate_rmse", "ate_mean", "ate_max", "sim3_scale", "rot_err_mean_deg",
        "rot_err_median_deg", "rot_err_max_deg", "pairs_ok", "n_pairs", "path_length"}``.
    """
    gt_rel = relative_poses(gt_poses)
    steps = np.linalg.norm(gt_rel[:, :3, 3], axis=1)
    out: dict[str, dict[str, float]] = {}
    for name, images in inputs.items():
        if len(images) != len(gt_poses):
            raise ValueError(
                f"vo_comparison: {name} has {len(images)} images, gt has {len(gt_poses)} poses"
            )
        res = monocular_vo(images, K, step_lengths=steps if use_gt_scale else None, **vo_kwargs)
        ate = ate_sim3(res.poses, gt_poses, timestamps)
        rot = rotation_errors_deg(res.rel, gt_rel)
        out[name] = {
            "ate_rmse": ate["rmse"],
            "ate_mean": ate["mean"],
            "ate_max": ate["max"],
            "sim3_scale": ate["scale"],
            "sim3_aligned": ate["sim3"],
            "rot_err_mean_deg": float(np.mean(rot)),
            "rot_err_median_deg": float(np.median(rot)),
            "rot_err_max_deg": float(np.max(rot)),
            "pairs_ok": float(res.ok.sum()),
            "n_pairs": float(len(res.ok)),
            "path_length": float(steps.sum()),
        }
        if not all(math.isfinite(v) for v in out[name].values()):
            raise RuntimeError(f"vo_comparison: non-finite score for {name}: {out[name]}")
    return out
