"""Step 5 (triangulation) on synthetic correspondences made with plain numpy projection."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.data.prepare.triangulate import triangulate_rows

H, W = 48, 64
K_RS = np.array([60.0, 61.0, 31.5, 23.7])
K_GS = np.array([60.0, 61.0, 32.2, 23.7])


def scene(seed=0):
    """Per-line poses cam1(line l) -> cam0: stereo baseline 0.109 m plus a small rotation / line."""
    rng = np.random.default_rng(seed)
    rows = np.zeros((H, 4, 4))
    for line in range(H):
        rows[line, :3, :3] = Rotation.from_rotvec(
            [0.0004 * line, -0.0003 * line, 0.0001 * line]
        ).as_matrix()
        rows[line, :3, 3] = [0.109 + 0.0001 * line, 0.0002 * line, -0.0001 * line]
        rows[line, 3, 3] = 1
    lut = np.clip(np.arange(H)[:, None] + rng.integers(-2, 3, (H, W)), 0, H - 1)
    depth = rng.uniform(0.8, 6.0, (H, W))
    return rows, lut, depth


def project(rows, lut, depth, k_rs=K_RS, k_gs=K_GS):
    """Exact GS0 pixel of every RS pixel (numpy, float64)."""
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    X1 = np.stack([(u - k_rs[2]) / k_rs[0], (v - k_rs[3]) / k_rs[1], np.ones_like(u)], -1)
    X1 = X1 * depth[..., None]
    T = rows[lut]
    X0 = np.einsum("hwij,hwj->hwi", T[..., :3, :3], X1) + T[..., :3, 3]
    return np.stack(
        [k_gs[0] * X0[..., 0] / X0[..., 2] + k_gs[2], k_gs[1] * X0[..., 1] / X0[..., 2] + k_gs[3]],
        -1,
    )


def run(uv, rows, lut, min_par=0.1):
    return triangulate_rows(
        torch.from_numpy(uv)[None],
        torch.from_numpy(rows)[None],
        torch.from_numpy(K_RS),
        torch.from_numpy(K_GS),
        torch.from_numpy(lut),
        min_par,
    )[0].numpy()


def test_exact_correspondences_give_exact_depth():
    rows, lut, depth = scene()
    d = run(project(rows, lut, depth), rows, lut)
    assert np.isfinite(d).all()
    np.testing.assert_allclose(d, depth, rtol=1e-9)


def test_uses_the_pixels_scan_line():
    """Triangulating with the row's own pose (ignoring the LUT) gives wrong depths."""
    rows, lut, depth = scene()
    uv = project(rows, lut, depth)
    rows_wrong = rows.copy()
    d_ok = run(uv, rows, lut)
    d_bad = run(uv, rows_wrong, np.repeat(np.arange(H)[:, None], W, 1))
    assert np.nanmax(np.abs(d_ok / depth - 1)) < 1e-9
    assert np.nanmax(np.abs(d_bad / depth - 1)) > 1e-3


def test_noise_scales_with_disparity():
    rows, lut, depth = scene(1)
    uv = project(rows, lut, depth) + np.random.default_rng(3).normal(0, 0.05, (H, W, 2))
    d = run(uv, rows, lut)
    rel = np.abs(d / depth - 1)
    # first-order error: sigma_u * z / (f * b)
    bound = 5 * 0.05 * depth / (60.0 * 0.109)
    assert np.mean(rel < bound) > 0.99


def test_invalid_cases_are_nan():
    rows, lut, depth = scene()
    uv = project(rows, lut, depth)
    uv[0, 0] = np.nan  # no correspondence
    # a correspondence with zero disparity: rays parallel -> ill-conditioned
    uv[5, 5] = uv[5, 5] - [60.0 * 0.109 / depth[5, 5], 0.0]
    # a point behind the camera (negative disparity)
    uv[10, 10, 0] -= 30.0
    d = run(uv, rows, lut, min_par=0.2)
    assert np.isnan(d[0, 0]) and np.isnan(d[5, 5]) and np.isnan(d[10, 10])
    # far points are rejected by the parallax threshold (angle ~ baseline / depth), near ones kept
    limit = 0.109 / np.radians(1.5)
    d_strict = run(project(rows, lut, depth), rows, lut, min_par=1.5)
    far, near = depth > 1.2 * limit, depth < 0.5 * limit  # off-axis rays see less parallax
    assert far.sum() > 100 and near.sum() > 100
    assert np.isnan(d_strict[far]).all()
    assert np.isfinite(d_strict[near]).all()


def test_shape_errors():
    rows, lut, _ = scene()
    uv = torch.zeros(1, H, W, 2, dtype=torch.float64)
    with pytest.raises(ValueError, match="uv_gs0 must have shape"):
        triangulate_rows(
            uv[0], torch.from_numpy(rows)[None], torch.ones(4), torch.ones(4), torch.from_numpy(lut)
        )
    with pytest.raises(ValueError, match="row_T_cam0_cam1 must have shape"):
        triangulate_rows(
            uv, torch.from_numpy(rows), torch.ones(4), torch.ones(4), torch.from_numpy(lut)
        )
    with pytest.raises(ValueError, match="lut must have shape"):
        triangulate_rows(
            uv,
            torch.from_numpy(rows)[None],
            torch.ones(4),
            torch.ones(4),
            torch.from_numpy(lut[:5]),
        )
