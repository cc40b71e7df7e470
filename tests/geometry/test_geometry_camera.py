"""Pinhole and equidistant-fisheye cameras against OpenCV, with the real TUM-RS calibrations."""

import cv2
import numpy as np
import pytest
import torch

from src.geometry import (
    fisheye_distort_normalized,
    fisheye_project,
    fisheye_undistort_normalized,
    fisheye_unproject,
    intrinsics_to_matrix,
    pinhole_project,
    pinhole_unproject,
    pixel_grid,
)

F64 = torch.float64
H_TUM, W_TUM = 1024, 1280
# Kalibr camchain of the TUM-RS dataset (docs/formats.md; src/sim/rig.py): intrinsics, distortion
TUM = {
    "cam0": (
        [743.4286936207343, 743.5545205462922, 618.7186883884866, 506.7275058699658],
        [0.023584346301328347, -0.006764098468377487, 0.010259071387776937, -0.0037561745737771414],
    ),
    "cam1": (
        [739.1654756101043, 739.1438452683457, 625.826167006398, 517.3370973594253],
        [0.019327620961435945, 0.006784242994724914, -0.008658628531456217, 0.0051893686731546585],
    ),
}
CV_CRITERIA = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 100, 1e-15)


def _t(x):
    return torch.as_tensor(np.asarray(x), dtype=F64)


def _K(k):
    return np.array([[k[0], 0.0, k[2]], [0.0, k[1], k[3]], [0.0, 0.0, 1.0]])


def test_intrinsics_matrix():
    k = _t([[700.0, 710.0, 320.5, 240.25], [300.0, 300.0, 160.0, 128.0]])
    K = intrinsics_to_matrix(k)
    np.testing.assert_array_equal(K[0].numpy(), _K(k[0].numpy()))
    np.testing.assert_array_equal(K[1].numpy(), _K(k[1].numpy()))


def test_pixel_grid_is_u_column_v_row():
    g = pixel_grid(3, 5, dtype=F64)
    assert g.shape == (3, 5, 2) and g.dtype == F64
    np.testing.assert_array_equal(g[2, 4].numpy(), [4.0, 2.0])  # grid[v, u] = (u, v)
    np.testing.assert_array_equal(g[..., 0].numpy(), np.tile(np.arange(5.0), (3, 1)))
    np.testing.assert_array_equal(g[..., 1].numpy(), np.tile(np.arange(3.0)[:, None], (1, 5)))


def test_pinhole_project_vs_cv2_and_unproject_round_trip():
    rng = np.random.default_rng(0)
    k = np.array([[500.0, 510.0, 320.0, 240.0], [300.0, 290.0, 160.0, 128.0]])
    X = np.concatenate([rng.uniform(-2, 2, (2, 30, 2)), rng.uniform(0.5, 8.0, (2, 30, 1))], -1)
    got = pinhole_project(_t(X), _t(k)[:, None, :]).numpy()  # k broadcast over the points
    for b in range(2):
        ref, _ = cv2.projectPoints(X[b], np.zeros(3), np.zeros(3), _K(k[b]), np.zeros(5))
        np.testing.assert_allclose(got[b], ref[:, 0], atol=1e-12)
    Xb = pinhole_unproject(_t(got), _t(X[..., 2]), _t(k)[:, None, :]).numpy()
    np.testing.assert_allclose(Xb, X, atol=1e-13)


@pytest.mark.parametrize("cam", ["cam0", "cam1"])
def test_fisheye_distort_vs_cv2(cam):
    _, D = TUM[cam]
    rng = np.random.default_rng(1)
    xy = rng.uniform(-1.5, 1.5, size=(20000, 2))
    xy[0] = 0.0  # the optical axis
    xy[1] = [1e-9, -2e-9]
    got = fisheye_distort_normalized(_t(xy), _t(D)).numpy()
    # distortPoints assumes identity intrinsics for its input; with K = I its output is normalised
    ref = cv2.fisheye.distortPoints(xy[:, None, :], np.eye(3), np.array(D))[:, 0]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-15)


@pytest.mark.parametrize("cam", ["cam0", "cam1"])
def test_fisheye_small_radius_branch(cam):
    # both sides of the Taylor switch at r = 1e-5, compared in relative terms
    _, D = TUM[cam]
    direction = np.array([0.6, -0.8])
    xy = np.outer([1e-7, 0.5e-5, 0.99e-5, 1.01e-5, 2e-5], direction)
    got = fisheye_distort_normalized(_t(xy), _t(D)).numpy()
    ref = cv2.fisheye.distortPoints(xy[:, None, :], np.eye(3), np.array(D))[:, 0]
    np.testing.assert_allclose(got, ref, rtol=1e-14, atol=0)
    back = fisheye_undistort_normalized(_t(got), _t(D)).numpy()
    np.testing.assert_allclose(back, xy, rtol=1e-14, atol=0)


@pytest.mark.parametrize("cam", ["cam0", "cam1"])
def test_fisheye_undistort_vs_cv2_on_tum_grid(cam):
    k, D = TUM[cam]
    uv = pixel_grid(H_TUM, W_TUM, dtype=F64)[::4, ::4].reshape(-1, 2)  # every 4th pixel
    xy_d = (uv - _t(k[2:])) / _t(k[:2])
    got = fisheye_undistort_normalized(xy_d, _t(D)).numpy()
    ref = cv2.fisheye.undistortPoints(
        uv.numpy()[:, None, :], _K(k), np.array(D), criteria=CV_CRITERIA
    )[:, 0]
    np.testing.assert_allclose(got, ref, rtol=0, atol=1e-13)


@pytest.mark.parametrize("cam", ["cam0", "cam1"])
def test_fisheye_undistort_converges_over_whole_tum_image(cam):
    # Newton residual on theta, checked through the forward model on all 1280 x 1024 pixels
    k, D = TUM[cam]
    uv = pixel_grid(H_TUM, W_TUM, dtype=F64).reshape(-1, 2)
    xy_d = (uv - _t(k[2:])) / _t(k[:2])
    xy = fisheye_undistort_normalized(xy_d, _t(D))
    assert torch.isfinite(xy).all()
    err = (fisheye_distort_normalized(xy, _t(D)) - xy_d).abs().max().item()
    assert err < 1e-12
    uv4 = uv[::4]  # the pixel-space round trip on a quarter of the pixels keeps the test fast
    ray = fisheye_unproject(uv4, _t(k), _t(D))
    np.testing.assert_array_equal(ray[:, 2].numpy(), 1.0)
    assert (fisheye_project(ray, _t(k), _t(D)) - uv4).abs().max().item() < 1e-9  # pixels


@pytest.mark.parametrize("cam", ["cam0", "cam1"])
def test_fisheye_project_vs_cv2(cam):
    k, D = TUM[cam]
    rng = np.random.default_rng(2)
    z = rng.uniform(0.3, 10.0, size=(5000, 1))
    X = np.concatenate([rng.uniform(-1.4, 1.4, size=(5000, 2)) * z, z], axis=1)
    got = fisheye_project(_t(X), _t(k), _t(D)).numpy()
    ref, _ = cv2.fisheye.projectPoints(X[:, None, :], np.zeros(3), np.zeros(3), _K(k), np.array(D))
    np.testing.assert_allclose(got, ref[:, 0], rtol=0, atol=1e-10)


def test_fisheye_float32():
    k, D = TUM["cam1"]
    uv = pixel_grid(H_TUM, W_TUM)[::8, ::8].reshape(-1, 2)
    ray = fisheye_unproject(uv, _t(k).float(), _t(D).float())
    assert ray.dtype == torch.float32
    ref = fisheye_unproject(uv.double(), _t(k), _t(D))
    np.testing.assert_allclose(ray.double().numpy(), ref.numpy(), atol=1e-5)


def test_fisheye_without_inverse_gives_nan():
    # theta (1 - 0.5 theta^2) peaks at theta_d = 0.544 (theta = 0.816): beyond it there is no root
    D = _t([-0.5, 0.0, 0.0, 0.0])
    xy_d = _t([[0.7, 0.0], [0.0, 0.2], [0.0, 0.0]])
    out = fisheye_undistort_normalized(xy_d, D)
    assert torch.isnan(out[0]).all()
    np.testing.assert_allclose(fisheye_distort_normalized(out[1:], D).numpy(), xy_d[1:], atol=1e-15)
    # near the peak Newton needs several steps; an unconverged answer is NaN, not a wrong point
    near_peak = _t([[0.5, 0.0]])
    assert torch.isnan(fisheye_undistort_normalized(near_peak, D, iters=1)).all()
    ok = fisheye_undistort_normalized(near_peak, D)
    np.testing.assert_allclose(fisheye_distort_normalized(ok, D).numpy(), near_peak, atol=1e-15)


def test_fisheye_gradients():
    _, D = TUM["cam1"]
    rng = np.random.default_rng(3)
    xy = _t(rng.uniform(-1.0, 1.0, size=(6, 2))).requires_grad_()
    Dt = _t(D).requires_grad_()
    assert torch.autograd.gradcheck(fisheye_distort_normalized, (xy, Dt))
    # the undistortion gradient is that of the exact root (implicit function theorem)
    assert torch.autograd.gradcheck(fisheye_undistort_normalized, (xy, Dt))
    centre = torch.zeros(1, 2, dtype=F64, requires_grad=True)
    for fn in (fisheye_distort_normalized, fisheye_undistort_normalized):
        (g,) = torch.autograd.grad(fn(centre, Dt)[0, 0], centre)
        np.testing.assert_allclose(g.numpy(), [[1.0, 0.0]], atol=1e-15)  # scale -> 1 at r = 0
