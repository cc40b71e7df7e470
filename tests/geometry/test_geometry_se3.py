"""SE(3) helpers against plain numpy matrix algebra (rotations from cv2.Rodrigues / SciPy)."""

import cv2
import numpy as np
import torch
from scipy.spatial.transform import Rotation

from src.geometry import (
    matrix_to_pose6,
    pose6_compose,
    pose6_inverse,
    pose6_to_matrix,
    se3_compose,
    se3_inverse,
    transform_points,
)

F64 = torch.float64


def _t(x):
    return torch.as_tensor(np.asarray(x), dtype=F64)


def _random_pose6(n, seed, max_angle=3.0):
    rng = np.random.default_rng(seed)
    axes = rng.normal(size=(n, 3))
    axes /= np.linalg.norm(axes, axis=1, keepdims=True)
    rv = axes * rng.uniform(0.0, max_angle, size=(n, 1))
    return np.concatenate([rng.normal(size=(n, 3)), rv], axis=1)


def _np_matrix(xi):
    """Reference 4x4 from a pose 6-vector with cv2.Rodrigues."""
    T = np.eye(4)
    T[:3, :3] = cv2.Rodrigues(xi[3:])[0]
    T[:3, 3] = xi[:3]
    return T


def _np_pose6(T):
    return np.concatenate([T[:3, 3], Rotation.from_matrix(T[:3, :3]).as_rotvec()])


def test_pose6_to_matrix_vs_numpy():
    xi = _random_pose6(50, 0)
    got = pose6_to_matrix(_t(xi)).numpy()
    ref = np.stack([_np_matrix(x) for x in xi])
    np.testing.assert_allclose(got, ref, atol=2e-15)
    np.testing.assert_array_equal(got[:, 3], np.tile([0.0, 0.0, 0.0, 1.0], (50, 1)))


def test_pose6_matrix_round_trip():
    xi = _random_pose6(50, 1)
    xi[0, 3:] = 0.0  # identity rotation
    xi[1, 3:] = [1e-12, 0.0, 0.0]
    back = matrix_to_pose6(pose6_to_matrix(_t(xi))).numpy()
    np.testing.assert_allclose(back, xi, rtol=1e-9, atol=1e-14)


def test_se3_compose_and_inverse_vs_numpy():
    a = np.stack([_np_matrix(x) for x in _random_pose6(15, 2)]).reshape(5, 3, 4, 4)
    b = np.stack([_np_matrix(x) for x in _random_pose6(3, 3)]).reshape(1, 3, 4, 4)
    got = se3_compose(_t(a), _t(b)).numpy()  # batch dims broadcast
    np.testing.assert_allclose(got, a @ b, atol=1e-14)
    np.testing.assert_allclose(se3_inverse(_t(a)).numpy(), np.linalg.inv(a), atol=1e-14)
    ident = se3_compose(se3_inverse(_t(a)), _t(a)).numpy()
    np.testing.assert_allclose(ident, np.broadcast_to(np.eye(4), ident.shape), atol=1e-14)


def test_pose6_compose_vs_numpy():
    a, b = _random_pose6(40, 4, max_angle=1.5), _random_pose6(40, 5, max_angle=1.5)
    got = pose6_compose(_t(a), _t(b)).numpy()
    ref = np.stack([_np_pose6(_np_matrix(x) @ _np_matrix(y)) for x, y in zip(a, b, strict=True)])
    np.testing.assert_allclose(got, ref, atol=1e-13)


def test_pose6_inverse_vs_numpy():
    a = _random_pose6(40, 6)
    got = pose6_inverse(_t(a)).numpy()
    ref_t = np.stack([np.linalg.inv(_np_matrix(x))[:3, 3] for x in a])
    np.testing.assert_allclose(got[:, :3], ref_t, atol=1e-14)
    np.testing.assert_array_equal(got[:, 3:], -a[:, 3:])
    zero = pose6_compose(_t(a), pose6_inverse(_t(a))).numpy()
    np.testing.assert_allclose(zero, 0.0, atol=1e-14)


def test_transform_points_vs_numpy():
    rng = np.random.default_rng(7)
    T = np.stack([_np_matrix(x) for x in _random_pose6(4, 7)])  # (4, 4, 4)
    X = rng.normal(size=(4, 11, 3))
    got = transform_points(_t(T), _t(X)).numpy()
    ref = np.einsum("bij,bnj->bni", T[:, :3, :3], X) + T[:, None, :3, 3]
    np.testing.assert_allclose(got, ref, atol=1e-14)
    # one transform broadcast over a (2, 4, N) batch of point sets
    got2 = transform_points(_t(T[0]), _t(np.broadcast_to(X, (2, 4, 11, 3)).copy())).numpy()
    np.testing.assert_allclose(got2[1, 2], X[2] @ T[0, :3, :3].T + T[0, :3, 3], atol=1e-14)


def test_gradcheck_pose6_compose_and_inverse():
    a = _t(_random_pose6(3, 8, max_angle=2.0)).requires_grad_()
    b = _t(_random_pose6(3, 9, max_angle=0.5)).requires_grad_()
    assert torch.autograd.gradcheck(pose6_compose, (a, b))
    assert torch.autograd.gradcheck(pose6_inverse, (a,))
    assert torch.autograd.gradcheck(pose6_to_matrix, (a,))


def test_float32():
    xi = _random_pose6(10, 10)
    got = pose6_to_matrix(_t(xi).float())
    assert got.dtype == torch.float32
    np.testing.assert_allclose(got.double().numpy(), pose6_to_matrix(_t(xi)).numpy(), atol=1e-5)
