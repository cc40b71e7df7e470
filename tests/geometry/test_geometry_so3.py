"""SO(3) conversions against OpenCV (cv2.Rodrigues) and SciPy (Rotation), in float64."""

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.geometry import (
    axis_angle_to_matrix,
    matrix_to_axis_angle,
    matrix_to_quaternion_wxyz,
    matrix_to_quaternion_xyzw,
    quaternion_wxyz_to_axis_angle,
    quaternion_wxyz_to_matrix,
    quaternion_xyzw_to_matrix,
    skew,
)

F64 = torch.float64
# Angles that stress the special paths: exactly 0, tiny, both sides of the Taylor switch at
# |aa| = 1e-2, moderate, just below pi, exactly pi.
SPECIAL_ANGLES = [0.0, 1e-12, 1e-8, 1e-4, 0.99e-2, 1.01e-2, 0.5, 2.0, np.pi - 1e-6, np.pi]


def _unit_axes(n, seed):
    v = np.random.default_rng(seed).normal(size=(n, 3))
    return v / np.linalg.norm(v, axis=1, keepdims=True)


def _random_rotvecs(n=200, seed=0):
    rng = np.random.default_rng(seed)
    return _unit_axes(n, seed) * rng.uniform(0.0, np.pi, size=(n, 1))


def _special_rotvecs():
    axes = _unit_axes(len(SPECIAL_ANGLES), 1)
    return axes * np.array(SPECIAL_ANGLES)[:, None]


def _t(x):
    return torch.as_tensor(np.asarray(x), dtype=F64)


def test_skew_is_cross_product():
    rng = np.random.default_rng(2)
    v, w = rng.normal(size=(2, 10, 3))
    got = (skew(_t(v)) @ _t(w)[..., None])[..., 0].numpy()
    np.testing.assert_allclose(got, np.cross(v, w), atol=1e-15)


@pytest.mark.parametrize("which", ["random", "special"])
def test_axis_angle_to_matrix_vs_cv2_and_scipy(which):
    aa = _random_rotvecs() if which == "random" else _special_rotvecs()
    got = axis_angle_to_matrix(_t(aa)).numpy()
    ref_cv = np.stack([cv2.Rodrigues(a)[0] for a in aa])
    ref_sp = Rotation.from_rotvec(aa).as_matrix()
    np.testing.assert_allclose(got, ref_cv, rtol=0, atol=2e-15)
    np.testing.assert_allclose(got, ref_sp, rtol=0, atol=2e-15)


def test_axis_angle_to_matrix_accepts_batch_dims_and_large_angles():
    aa = _unit_axes(12, 3).reshape(3, 4, 3) * 5.0  # 5 rad > pi
    got = axis_angle_to_matrix(_t(aa)).numpy()
    assert got.shape == (3, 4, 3, 3)
    ref = Rotation.from_rotvec(aa.reshape(-1, 3)).as_matrix().reshape(3, 4, 3, 3)
    np.testing.assert_allclose(got, ref, atol=2e-15)


@pytest.mark.parametrize("which", ["random", "special"])
def test_matrix_to_axis_angle_vs_scipy(which):
    aa = _random_rotvecs(seed=4) if which == "random" else _special_rotvecs()
    rot = Rotation.from_rotvec(aa).as_matrix()
    got = matrix_to_axis_angle(_t(rot)).numpy()
    ref = Rotation.from_matrix(rot).as_rotvec()
    at_pi = np.isclose(np.linalg.norm(aa, axis=1), np.pi, rtol=0, atol=1e-12)
    # away from exactly pi the answer is unique; at pi both +aa and -aa are the same rotation
    np.testing.assert_allclose(got[~at_pi], ref[~at_pi], rtol=1e-9, atol=1e-15)
    err_pi = np.minimum(
        np.abs(got[at_pi] - ref[at_pi]).max(-1), np.abs(got[at_pi] + ref[at_pi]).max(-1)
    )
    assert np.all(err_pi < 1e-12)
    # and the input rotation vector itself is recovered (angle <= pi), incl. pi - 1e-6
    np.testing.assert_allclose(got[~at_pi], aa[~at_pi], rtol=1e-9, atol=1e-15)


def test_matrix_to_axis_angle_vs_cv2_moderate_angles():
    # cv2.Rodrigues (matrix -> vector) snaps angles below ~1e-5 to 0 and picks the axis sign as
    # if at pi for sin(theta) < 1e-5, so it is only an independent reference away from 0 and pi.
    rng = np.random.default_rng(5)
    aa = _unit_axes(100, 5) * rng.uniform(0.05, 3.0, size=(100, 1))
    rot = np.stack([cv2.Rodrigues(a)[0] for a in aa])
    got = matrix_to_axis_angle(_t(rot)).numpy()
    ref = np.stack([cv2.Rodrigues(r)[0][:, 0] for r in rot])
    np.testing.assert_allclose(got, ref, atol=1e-12)


def test_matrix_axis_angle_round_trip_exact_pi():
    axes = _unit_axes(20, 6)
    rot = axis_angle_to_matrix(_t(axes * np.pi))
    back = matrix_to_axis_angle(rot)
    np.testing.assert_allclose(back.norm(dim=-1).numpy(), np.pi, atol=1e-12)
    np.testing.assert_allclose(axis_angle_to_matrix(back).numpy(), rot.numpy(), atol=1e-14)


def test_float32_matches_float64():
    aa = np.concatenate([_random_rotvecs(seed=7), _special_rotvecs()[:-2]])
    r64 = axis_angle_to_matrix(_t(aa))
    r32 = axis_angle_to_matrix(_t(aa).float())
    assert r32.dtype == torch.float32
    np.testing.assert_allclose(r32.double().numpy(), r64.numpy(), atol=1e-6)
    a32 = matrix_to_axis_angle(r64.float())
    np.testing.assert_allclose(a32.double().numpy(), aa, atol=5e-6)


def test_matrix_to_quaternion_vs_scipy():
    aa = np.concatenate([_random_rotvecs(seed=8), _special_rotvecs()])
    rot = Rotation.from_rotvec(aa)
    mats = _t(rot.as_matrix())
    xyzw = matrix_to_quaternion_xyzw(mats).numpy()
    wxyz = matrix_to_quaternion_wxyz(mats).numpy()
    ref_xyzw = rot.as_quat(canonical=True)  # scipy's default order is scalar-last
    ref_wxyz = rot.as_quat(canonical=True, scalar_first=True)
    not_pi = ~np.isclose(np.linalg.norm(aa, axis=1), np.pi, rtol=0, atol=1e-12)
    np.testing.assert_allclose(xyzw[not_pi], ref_xyzw[not_pi], atol=1e-15)
    np.testing.assert_allclose(wxyz[not_pi], ref_wxyz[not_pi], atol=1e-15)
    # at exactly pi w = 0 and the sign is a free choice: compare up to sign
    err = np.minimum(
        np.abs(wxyz[~not_pi] - ref_wxyz[~not_pi]), np.abs(wxyz[~not_pi] + ref_wxyz[~not_pi])
    )
    assert err.max() < 1e-15
    assert np.all(wxyz[:, 0] >= 0) and np.all(xyzw[:, 3] >= 0)
    np.testing.assert_allclose(np.linalg.norm(wxyz, axis=1), 1.0, atol=1e-15)


def test_quaternion_to_matrix_vs_scipy_unnormalised_and_negative_w():
    rng = np.random.default_rng(9)
    q_xyzw = rng.normal(size=(100, 4)) * rng.uniform(0.1, 5.0, size=(100, 1))  # any norm/sign
    ref = Rotation.from_quat(q_xyzw).as_matrix()
    np.testing.assert_allclose(quaternion_xyzw_to_matrix(_t(q_xyzw)).numpy(), ref, atol=2e-15)
    q_wxyz = q_xyzw[:, [3, 0, 1, 2]]
    ref2 = Rotation.from_quat(q_wxyz, scalar_first=True).as_matrix()
    np.testing.assert_allclose(quaternion_wxyz_to_matrix(_t(q_wxyz)).numpy(), ref2, atol=2e-15)
    np.testing.assert_allclose(ref, ref2, atol=1e-15)  # the two orders describe the same input


def test_quaternion_axis_angle_vs_scipy():
    aa = np.concatenate([_random_rotvecs(seed=10), _special_rotvecs()[:-1]])
    q = Rotation.from_rotvec(aa).as_quat(canonical=True, scalar_first=True)
    back = quaternion_wxyz_to_axis_angle(_t(-3.0 * q)).numpy()  # scaled and sign-flipped
    np.testing.assert_allclose(back, aa, rtol=1e-9, atol=1e-15)


def test_quaternion_matrix_round_trip():
    q = _t(np.random.default_rng(11).normal(size=(50, 4)))
    q = q / q.norm(dim=-1, keepdim=True)
    q = torch.where(q[:, :1] < 0, -q, q)
    np.testing.assert_allclose(
        matrix_to_quaternion_wxyz(quaternion_wxyz_to_matrix(q)).numpy(), q.numpy(), atol=1e-15
    )


def test_gradcheck_axis_angle_to_matrix():
    aa = _t(_random_rotvecs(8, seed=12)).requires_grad_()
    assert torch.autograd.gradcheck(axis_angle_to_matrix, (aa,))
    tiny = _t(_unit_axes(4, 13) * 1e-3).requires_grad_()  # inside the Taylor branch
    assert torch.autograd.gradcheck(axis_angle_to_matrix, (tiny,))


def test_gradcheck_matrix_to_axis_angle_away_from_pi():
    rng = np.random.default_rng(14)
    aa = _unit_axes(8, 14) * rng.uniform(0.05, 2.8, size=(8, 1))
    rot = _t(Rotation.from_rotvec(aa).as_matrix()).requires_grad_()
    assert torch.autograd.gradcheck(matrix_to_axis_angle, (rot,))
    q = _t(Rotation.from_rotvec(aa).as_quat(scalar_first=True)).requires_grad_()
    assert torch.autograd.gradcheck(quaternion_wxyz_to_axis_angle, (q,))
    assert torch.autograd.gradcheck(quaternion_wxyz_to_matrix, (q,))


def test_gradients_at_exactly_zero_rotation():
    zero = torch.zeros(3, dtype=F64)
    jac = torch.autograd.functional.jacobian(axis_angle_to_matrix, zero)  # (3, 3, 3)
    assert torch.isfinite(jac).all()
    for i in range(3):  # dR/daa_i at 0 is the generator skew(e_i)
        np.testing.assert_array_equal(jac[..., i].numpy(), skew(torch.eye(3, dtype=F64)[i]))

    eye = torch.eye(3, dtype=F64)
    jac2 = torch.autograd.functional.jacobian(matrix_to_axis_angle, eye)  # (3, 3, 3)
    assert torch.isfinite(jac2).all()
    for i in range(3):  # d aa_i / dR at I is skew(e_i) / 2 (aa ~ vee((R - R^T) / 2))
        np.testing.assert_allclose(
            jac2[i].numpy(), 0.5 * skew(torch.eye(3, dtype=F64)[i]).numpy(), atol=1e-15
        )

    for fn in (lambda a: matrix_to_axis_angle(axis_angle_to_matrix(a)),):
        j = torch.autograd.functional.jacobian(fn, zero)
        assert torch.isfinite(j).all()
    j = torch.autograd.functional.jacobian(
        quaternion_wxyz_to_axis_angle, torch.tensor([1.0, 0.0, 0.0, 0.0], dtype=F64)
    )
    np.testing.assert_allclose(j.numpy(), np.hstack([np.zeros((3, 1)), 2 * np.eye(3)]), atol=1e-15)


def test_round_trips_over_log_spaced_angles():
    # 1e-14 .. pi - 1e-9, log-spaced, random axes: every regime of the closed forms and series
    angles = np.concatenate([np.logspace(-14, 0, 150), np.linspace(1.0, np.pi - 1e-9, 150)])
    aa = _unit_axes(len(angles), 15) * angles[:, None]
    rot = axis_angle_to_matrix(_t(aa))
    np.testing.assert_allclose(rot.numpy(), Rotation.from_rotvec(aa).as_matrix(), atol=2e-15)
    np.testing.assert_allclose(matrix_to_axis_angle(rot).numpy(), aa, rtol=1e-8, atol=1e-15)
    q = _t(Rotation.from_rotvec(aa).as_quat(canonical=True, scalar_first=True))
    np.testing.assert_allclose(quaternion_wxyz_to_axis_angle(q).numpy(), aa, rtol=1e-10, atol=0)
    np.testing.assert_allclose(quaternion_wxyz_to_matrix(q).numpy(), rot.numpy(), atol=2e-15)
