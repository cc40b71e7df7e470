"""Input validation: every public function family names the function, the argument and the shape."""

import math
import re

import numpy as np
import pytest
import torch

from src import geometry as g
from src.geometry.checks import check_finite, check_shape

F64 = torch.float64


def _z(*shape):
    return torch.zeros(shape, dtype=F64)


K1 = torch.tensor([[300.0, 300.0, 4.0, 3.0]], dtype=F64)  # (B=1, 4)


def test_check_shape_message_and_bindings():
    with pytest.raises(ValueError) as err:
        check_shape("depth", _z(3, 4), ("B", "H", "W"), fn="rs_to_gs_flow")
    assert str(err.value) == "rs_to_gs_flow: depth must have shape (B, H, W), got (3, 4)"

    dims = check_shape("a", _z(2, 5, 6), ("B", "R", 6), fn="f")
    assert dims == {"B": 2, "R": 5}
    with pytest.raises(ValueError) as err:
        check_shape("b", _z(3, 4), ("B", 4), dims, fn="f")
    assert str(err.value) == "f: b must have shape (B, 4) with B=2, got (3, 4)"
    assert check_shape("c", _z(7, 1, 3), ("...", 3)) == {}
    assert check_shape("c", _z(3), ("...", 3)) == {}
    with pytest.raises(ValueError, match=re.escape("c must have shape (..., 3, 3), got (3,)")):
        check_shape("c", _z(3), ("...", 3, 3))


def test_check_shape_names_the_calling_function_by_default():
    def my_public_fn(x):
        check_shape("x", x, (3,))

    with pytest.raises(
        ValueError, match=re.escape("my_public_fn: x must have shape (3,), got (4,)")
    ):
        my_public_fn(_z(4))
    with pytest.raises(
        ValueError, match=re.escape("my_public_fn: x must be a torch.Tensor of shape")
    ):
        my_public_fn([0.0, 0.0, 0.0])


def test_check_finite_message():
    x = _z(2, 3)
    x[1, 2] = math.nan
    with pytest.raises(ValueError) as err:
        check_finite("row_poses", x, fn="f")
    assert str(err.value) == (
        "f: row_poses must be finite, got 1 non-finite value(s) (first at index (1, 2): nan)"
    )
    check_finite("ok", _z(2, 3), fn="f")


def test_sizes_accept_numpy_integers_and_reject_other_types():
    assert g.pixel_grid(np.int64(2), 3).shape == (2, 3, 2)
    for bad in (2.0, True, "2"):
        with pytest.raises(
            ValueError, match=re.escape(f"pixel_grid: H must be an integer >= 1, got {bad!r}")
        ):
            g.pixel_grid(bad, 3)


BAD_INPUTS = [
    # (call, expected message fragment)
    (lambda: g.skew(_z(2)), "skew: v must have shape (..., 3), got (2,)"),
    (lambda: g.axis_angle_to_matrix(_z(2, 4)), "axis_angle_to_matrix: aa must have shape (..., 3)"),
    (
        lambda: g.axis_angle_to_matrix(torch.zeros(3, dtype=torch.int64)),
        "axis_angle_to_matrix: aa must be a floating-point tensor",
    ),
    (
        lambda: g.axis_angle_to_matrix(torch.tensor([math.nan, 0.0, 0.0])),
        "axis_angle_to_matrix: aa must be finite",
    ),
    (
        lambda: g.matrix_to_axis_angle(_z(3, 3, 2)),
        "matrix_to_axis_angle: rot must have shape (..., 3, 3), got (3, 3, 2)",
    ),
    (
        lambda: g.quaternion_wxyz_to_matrix(_z(5, 3)),
        "quaternion_wxyz_to_matrix: q must have shape (..., 4), got (5, 3)",
    ),
    (lambda: g.quaternion_xyzw_to_matrix(_z(2, 4)), "q must have a non-zero norm"),
    (
        lambda: g.matrix_to_quaternion_xyzw(_z(4, 4)),
        "matrix_to_quaternion_xyzw: rot must have shape (..., 3, 3)",
    ),
    (lambda: g.pose6_to_matrix(_z(5)), "pose6_to_matrix: xi must have shape (..., 6), got (5,)"),
    (
        lambda: g.pose6_inverse(torch.tensor([0.0, 0.0, math.inf, 0.0, 0.0, 0.0])),
        "pose6_inverse: a must be finite",
    ),
    (
        lambda: g.se3_compose(torch.eye(4), _z(3, 3)),
        "se3_compose: T2 must have shape (..., 4, 4), got (3, 3)",
    ),
    (
        lambda: g.se3_compose(_z(2, 4, 4), _z(3, 4, 4)),
        "se3_compose: batch dimensions must broadcast, got T1 (2,), T2 (3,)",
    ),
    (lambda: g.se3_inverse(_z(4, 3)), "se3_inverse: T must have shape (..., 4, 4)"),
    (
        lambda: g.transform_points(torch.eye(4), _z(5, 2)),
        "transform_points: X must have shape (..., N, 3), got (5, 2)",
    ),
    (lambda: g.matrix_to_pose6(_z(3, 4)), "matrix_to_pose6: T must have shape (..., 4, 4)"),
    (
        lambda: g.pinhole_project(_z(5, 2), K1[0]),
        "pinhole_project: X must have shape (..., 3), got (5, 2)",
    ),
    (
        lambda: g.pinhole_project(_z(5, 3), _z(3)),
        "pinhole_project: k must have shape (..., 4), got (3,)",
    ),
    (
        lambda: g.pinhole_project(_z(5, 3), torch.tensor([-1.0, 1.0, 0.0, 0.0], dtype=F64)),
        "pinhole_project: k must have positive focal lengths",
    ),
    (
        lambda: g.pinhole_unproject(_z(2, 5, 2), _z(3, 5), K1),
        "pinhole_unproject: batch dimensions must broadcast, got uv (2, 5), depth (3, 5), k (1,)",
    ),
    (lambda: g.intrinsics_to_matrix(_z(3, 3)), "intrinsics_to_matrix: k must have shape (..., 4)"),
    (lambda: g.pixel_grid(0, 5), "pixel_grid: H must be an integer >= 1, got 0"),
    (
        lambda: g.fisheye_distort_normalized(_z(4, 2), _z(3)),
        "fisheye_distort_normalized: D must have shape (..., 4), got (3,)",
    ),
    (
        lambda: g.fisheye_undistort_normalized(_z(4, 3), _z(4)),
        "fisheye_undistort_normalized: xy_d must have shape (..., 2), got (4, 3)",
    ),
    (
        lambda: g.fisheye_undistort_normalized(_z(4, 2), _z(4), iters=0),
        "fisheye_undistort_normalized: iters must be an integer >= 1, got 0",
    ),
    (
        lambda: g.fisheye_project(_z(4, 3), K1[0], torch.tensor([0.0, math.nan, 0.0, 0.0])),
        "fisheye_project: D must be finite",
    ),
    (
        lambda: g.fisheye_unproject(_z(4, 2), K1[0, :3], _z(4)),
        "fisheye_unproject: k must have shape (..., 4), got (3,)",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(3, 4), _z(1, 3, 6), K1),
        "rs_to_gs_flow: depth must have shape (B, H, W), got (3, 4)",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(2, 3, 4), _z(2, 3, 5), K1.expand(2, 4)),
        "rs_to_gs_flow: row_poses must have shape (B, R, 6) with B=2, got (2, 3, 5)",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(2, 3, 4), _z(2, 3, 6), K1),
        "rs_to_gs_flow: k must have shape (B, 4) with B=2, got (1, 4)",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(1, 3, 4), _z(1, 5, 6), K1),
        "rs_to_gs_flow: row_poses must have R == H = 3 rows when lut is None, got R = 5",
    ),
    (
        lambda: g.rs_project(_z(1, 3, 4), torch.full((1, 3, 6), math.nan, dtype=F64), K1),
        "rs_project: row_poses must be finite",
    ),
    (
        lambda: g.rs_project(_z(1, 3, 4), _z(1, 3, 6), torch.tensor([[1.0, math.inf, 0, 0]])),
        "rs_project: k must be finite",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(1, 3, 4), _z(1, 5, 6), K1, torch.full((3, 4), 5)),
        "rs_to_gs_flow: lut values must lie in [0, 4], got [5, 5]",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(1, 3, 4), _z(1, 5, 6), K1, _z(3, 4)),
        "rs_to_gs_flow: lut must be an integer tensor, got torch.float64",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(1, 3, 4), _z(1, 5, 6), K1, torch.zeros(4, 3, dtype=torch.long)),
        "rs_to_gs_flow: lut must have shape (H, W) = (3, 4), got (4, 3)",
    ),
    (
        lambda: g.rs_to_gs_flow(
            _z(1, 3, 4), _z(1, 5, 6), K1, torch.zeros(2, 3, 4, dtype=torch.long)
        ),
        "rs_to_gs_flow: lut must have shape (B, H, W) with B=1, got (2, 3, 4)",
    ),
    (
        lambda: g.rs_to_gs_flow(_z(1, 3, 4), _z(1, 3, 6), K1, torch.zeros(3, dtype=torch.long)),
        "rs_to_gs_flow: lut must have shape (H, W) or (B, H, W) with B=1, got (3,)",
    ),
    (
        lambda: g.rotation_only_flow(_z(1, 3, 3), K1),
        "rotation_only_flow: W must be given when lut is None",
    ),
    (
        lambda: g.rotation_only_flow(_z(1, 3, 6), K1, W=4),
        "rotation_only_flow: row_rotvec must have shape (B, R, 3), got (1, 3, 6)",
    ),
    (
        lambda: g.rotation_only_flow(_z(1, 3, 3), K1, torch.zeros(2, 4, dtype=torch.long), W=5),
        "rotation_only_flow: (H, W) must match lut's (2, 4), got (None, 5)",
    ),
    (
        lambda: g.constant_velocity_row_poses(_z(2, 6), 1),
        "constant_velocity_row_poses: n_rows must be an integer >= 2, got 1",
    ),
    (
        lambda: g.constant_velocity_row_poses(_z(6), 8),
        "constant_velocity_row_poses: xi must have shape (B, 6), got (6,)",
    ),
]


@pytest.mark.parametrize(("call", "message"), BAD_INPUTS, ids=[m[:48] for _, m in BAD_INPUTS])
def test_bad_input_raises_value_error_naming_argument(call, message):
    with pytest.raises(ValueError, match=re.escape(message)):
        call()
