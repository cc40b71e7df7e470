"""Geometry core: pure, batched, differentiable torch functions (float32 and float64).

Every rotation conversion, projection and rolling-shutter flow of the project lives here; see the
module docstrings for shapes and conventions (``so3``, ``se3``, ``camera``, ``rolling_shutter``)
and ``checks`` for the shared input validation.
"""

from .camera import (
    LENS_MODELS,
    check_lens,
    fisheye_distort_normalized,
    fisheye_project,
    fisheye_undistort_normalized,
    fisheye_unproject,
    intrinsics_to_matrix,
    lens_project,
    lens_unproject,
    pinhole_project,
    pinhole_unproject,
    pixel_grid,
    radtan_distort_normalized,
    radtan_undistort_normalized,
)
from .checks import check_finite, check_shape, check_tensor
from .rolling_shutter import (
    constant_velocity_row_poses,
    rotation_only_flow,
    rs_project,
    rs_to_gs_flow,
)
from .se3 import (
    matrix_to_pose6,
    pose6_compose,
    pose6_inverse,
    pose6_to_matrix,
    se3_compose,
    se3_inverse,
    transform_points,
)
from .so3 import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quaternion_wxyz,
    matrix_to_quaternion_xyzw,
    quaternion_wxyz_to_axis_angle,
    quaternion_wxyz_to_matrix,
    quaternion_xyzw_to_matrix,
    skew,
)

__all__ = [
    "LENS_MODELS",
    "axis_angle_to_matrix",
    "check_finite",
    "check_lens",
    "check_shape",
    "check_tensor",
    "constant_velocity_row_poses",
    "fisheye_distort_normalized",
    "fisheye_project",
    "fisheye_undistort_normalized",
    "fisheye_unproject",
    "intrinsics_to_matrix",
    "lens_project",
    "lens_unproject",
    "matrix_to_axis_angle",
    "matrix_to_pose6",
    "matrix_to_quaternion_wxyz",
    "matrix_to_quaternion_xyzw",
    "pinhole_project",
    "pinhole_unproject",
    "pixel_grid",
    "pose6_compose",
    "pose6_inverse",
    "pose6_to_matrix",
    "quaternion_wxyz_to_axis_angle",
    "quaternion_wxyz_to_matrix",
    "quaternion_xyzw_to_matrix",
    "radtan_distort_normalized",
    "radtan_undistort_normalized",
    "rotation_only_flow",
    "rs_project",
    "rs_to_gs_flow",
    "se3_compose",
    "se3_inverse",
    "skew",
    "transform_points",
]
