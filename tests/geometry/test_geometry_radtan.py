"""Radial-tangential undistortion in torch (``src.geometry.radtan_undistort_normalized``,
``lens_unproject``) against OpenCV's ``cv2.undistortPoints`` run to convergence, in float64."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch

from src.geometry import (
    fisheye_unproject,
    lens_project,
    lens_unproject,
    radtan_distort_normalized,
    radtan_undistort_normalized,
)

LENSES = [
    [-0.28, 0.07, 1e-3, -2e-3],  # a wide barrel lens with tangential terms
    [0.05, -0.01, 0.0, 0.0],  # mild pincushion
    [-0.2, 0.03, 5e-4, 1e-3, -0.002],  # five coefficients (k3)
]


def _cv2_undistort(xy_d: np.ndarray, D: np.ndarray) -> np.ndarray:
    crit = (cv2.TERM_CRITERIA_COUNT | cv2.TERM_CRITERIA_EPS, 200, 1e-16)
    return cv2.undistortPoints(xy_d[:, None], np.eye(3), D, R=None, P=None, criteria=crit)[:, 0]


@pytest.mark.parametrize("coeffs", LENSES)
def test_radtan_undistort_matches_opencv(coeffs):
    g = torch.Generator().manual_seed(1)
    xy = (torch.rand(2000, 2, generator=g, dtype=torch.float64) - 0.5) * 1.4
    D = torch.tensor(coeffs, dtype=torch.float64)
    xy_d = radtan_distort_normalized(xy, D)
    ours = radtan_undistort_normalized(xy_d, D)
    np.testing.assert_allclose(ours.numpy(), _cv2_undistort(xy_d.numpy(), D.numpy()), atol=1e-12)
    np.testing.assert_allclose(ours.numpy(), xy.numpy(), atol=1e-12)


def test_radtan_undistort_batched_and_differentiable():
    D = torch.tensor([LENSES[0], LENSES[1]], dtype=torch.float64)[:, None, :]  # (2, 1, 4)
    xy = torch.tensor([[[0.3, -0.2], [0.0, 0.0], [-0.5, 0.4]]] * 2, dtype=torch.float64)
    xy_d = radtan_distort_normalized(xy, D)
    out = radtan_undistort_normalized(xy_d, D)
    assert out.shape == (2, 3, 2)
    np.testing.assert_allclose(out.numpy(), xy.numpy(), atol=1e-13)
    for b in range(2):  # each batch member with its own lens
        ref = _cv2_undistort(xy_d[b].numpy(), D[b, 0].numpy())
        np.testing.assert_allclose(out[b].numpy(), ref, atol=1e-12)
    # the gradient is the exact root's: d undistort / d xy_d = inverse Jacobian of distort
    p = xy_d[0, :1].clone().requires_grad_(True)
    jac = torch.autograd.functional.jacobian(lambda q: radtan_undistort_normalized(q, D[0]), p)
    fwd = torch.autograd.functional.jacobian(
        lambda q: radtan_distort_normalized(q, D[0]), xy[0, :1]
    )
    np.testing.assert_allclose(
        jac[0, :, 0, :].numpy(), np.linalg.inv(fwd[0, :, 0, :].numpy()), atol=1e-9
    )


def test_radtan_fold_is_nan():
    """Beyond the radius where a strong barrel lens folds over, there is no inverse: NaN."""
    D = torch.tensor([-0.5, 0.0, 0.0, 0.0], dtype=torch.float64)  # r_d peaks at r = 0.816
    r = torch.tensor([0.3, 0.6, 0.8], dtype=torch.float64)
    xy = torch.stack([r, torch.zeros_like(r)], -1)
    back = radtan_undistort_normalized(radtan_distort_normalized(xy, D), D)
    np.testing.assert_allclose(back.numpy(), xy.numpy(), atol=1e-10)
    far = torch.tensor([[0.6, 0.0]], dtype=torch.float64)  # above the peak r_d = 0.544
    assert torch.isnan(radtan_undistort_normalized(far, D)).all()


@pytest.mark.parametrize("model", ["radtan", "equidistant", "none"])
def test_lens_unproject_inverts_lens_project(model):
    k = torch.tensor([200.0, 201.0, 159.5, 89.5], dtype=torch.float64)
    D = {
        "radtan": torch.tensor(LENSES[0], dtype=torch.float64),
        "equidistant": torch.tensor([0.02, -0.007, 0.01, -0.004], dtype=torch.float64),
        "none": torch.zeros(0, dtype=torch.float64),
    }[model]
    v, u = torch.meshgrid(
        torch.arange(0.0, 180.0, 7.0, dtype=torch.float64),
        torch.arange(0.0, 320.0, 7.0, dtype=torch.float64),
        indexing="ij",
    )
    uv = torch.stack([u, v], -1)
    ray = lens_unproject(uv, k, model, D)
    assert ray.shape == (*uv.shape[:-1], 3) and torch.isfinite(ray).all()
    np.testing.assert_allclose(lens_project(ray, k, model, D).numpy(), uv.numpy(), atol=1e-9)
    if model == "equidistant":
        np.testing.assert_array_equal(ray.numpy(), fisheye_unproject(uv, k, D).numpy())
    with pytest.raises(ValueError, match="lens_unproject"):
        lens_unproject(uv, k, "fisheye", D)
