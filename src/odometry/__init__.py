"""Downstream odometry check (paper §4.2): a monocular OpenCV VO scored with evo, and DSO export."""

from src.odometry.dso_export import export_dso_sequence, read_dso_camera
from src.odometry.evaluate import (
    ate_sim3,
    gt_poses_from_table,
    relative_poses,
    rotation_errors_deg,
    vo_comparison,
)
from src.odometry.vo import VoResult, monocular_vo, relative_pose

__all__ = [
    "VoResult",
    "ate_sim3",
    "export_dso_sequence",
    "gt_poses_from_table",
    "monocular_vo",
    "read_dso_camera",
    "relative_pose",
    "relative_poses",
    "rotation_errors_deg",
    "vo_comparison",
]
