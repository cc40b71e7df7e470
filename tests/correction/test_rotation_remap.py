"""Rotation-only correction by inverse mapping (``src.correction.rotation_remap``) and the lens
models it projects with (``src.geometry.camera``), float64 against OpenCV and SciPy."""

from __future__ import annotations

import itertools

import cv2
import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.correction.rotation_remap import (
    RotationRemap,
    SourceCamera,
    interpolate_rows,
    solve_sources,
)
from src.geometry import check_lens, lens_project, radtan_distort_normalized

FISHEYE_D = (0.0193, 0.0068, -0.0087, 0.0052)  # the simulator's cam1 (TUM-RS)
RADTAN_D = (-0.28, 0.074, 0.0002, 0.00002, 0.01)  # EuRoC-like, with k3
W, H = 320, 256
K = (184.8, 184.8, 156.7, 129.3)


def _points(n: int = 500, seed: int = 0) -> np.ndarray:
    rng = np.random.default_rng(seed)
    xy = rng.uniform(-0.8, 0.8, (n, 2))
    z = rng.uniform(0.5, 3.0, (n, 1))
    return np.concatenate([xy * z, z], axis=1)


def _k_matrix(k) -> np.ndarray:
    return np.array([[k[0], 0, k[2]], [0, k[1], k[3]], [0, 0, 1.0]])


@pytest.mark.parametrize("model", ["none", "radtan4", "radtan5", "equidistant"])
def test_lens_project_matches_opencv(model):
    X = _points()
    zero = np.zeros(3)
    if model == "equidistant":
        D = np.array(FISHEYE_D)
        ref, _ = cv2.fisheye.projectPoints(X[:, None], zero, zero, _k_matrix(K), D)
        name = "equidistant"
    else:
        D = np.array(RADTAN_D[: 4 if model == "radtan4" else 5]) if model != "none" else None
        dist = np.zeros(4) if D is None else D
        ref, _ = cv2.projectPoints(X[:, None], zero, zero, _k_matrix(K), dist)
        name = "none" if D is None else "radtan"
    Dt = torch.zeros(0, dtype=torch.float64) if D is None else torch.from_numpy(D)
    got = lens_project(torch.from_numpy(X), torch.tensor(K, dtype=torch.float64), name, Dt)
    assert got.dtype == torch.float64
    np.testing.assert_allclose(got.numpy(), ref[:, 0], rtol=0, atol=1e-9)


def test_radtan_distort_is_differentiable_and_checked():
    xy = torch.tensor([[0.1, -0.2], [0.4, 0.3]], dtype=torch.float64, requires_grad=True)
    D = torch.tensor(RADTAN_D[:4], dtype=torch.float64)
    assert torch.autograd.gradcheck(lambda p: radtan_distort_normalized(p, D), (xy,))
    with pytest.raises(ValueError, match=r"radtan_distort_normalized: D must have shape"):
        radtan_distort_normalized(xy, torch.zeros(3, dtype=torch.float64))
    with pytest.raises(ValueError, match="radtan_distort_normalized: D"):
        radtan_distort_normalized(xy, torch.tensor([np.nan, 0, 0, 0], dtype=torch.float64))


@pytest.mark.parametrize(
    ("k", "model", "D", "match"),
    [
        ((0.0, 1.0, 0.0, 0.0), "none", (), "fx, fy > 0|positive|> 0"),
        (K, "pinhole-equi", (), "model must be one of"),
        (K, "equidistant", (0.1, 0.0, 0.0), r"shape \(4,\)"),
        (K, "radtan", (0.1, 0.0), r"\(\.\.\., 4\) or \(\.\.\., 5\)"),
        (K, "none", (0.1,), "takes no distortion"),
        (K, "equidistant", (np.inf, 0.0, 0.0, 0.0), "finite|non-finite"),
    ],
)
def test_bad_lens_is_refused(k, model, D, match):
    with pytest.raises(ValueError, match=match):
        check_lens(
            torch.tensor(k, dtype=torch.float64), model, torch.tensor(D, dtype=torch.float64)
        )
    with pytest.raises(ValueError, match=f"SourceCamera.*({match})"):
        SourceCamera(model, k, D, H, H)


def _rotations(rate, rows: int = H, dt: float = 1e-4, batch: int = 1, ref: int = 0):
    """Row rotations of a constant angular rate (rad/s), relative to row ``ref`` (SciPy)."""
    t = (np.arange(rows) - ref) * dt
    mats = Rotation.from_rotvec(np.outer(t, rate)).as_matrix()
    return torch.from_numpy(np.broadcast_to(mats, (batch, rows, 3, 3)).copy())


def test_interpolate_rows_is_exact_at_rows_and_linear_between():
    rot = _rotations([0.5, -1.0, 2.0], rows=8)
    s = torch.tensor([[0.0, 3.0, 7.0, 2.25, -1.0, 8.5]], dtype=torch.float64)
    got = interpolate_rows(rot, s)  # (9, 1, N)
    assert got.shape == (9, 1, 6)
    flat = rot[0].reshape(8, 9)
    np.testing.assert_allclose(got[:, 0, 0], flat[0], atol=0)
    np.testing.assert_allclose(got[:, 0, 1], flat[3], atol=0)
    np.testing.assert_allclose(got[:, 0, 2], flat[7], atol=0)
    np.testing.assert_allclose(got[:, 0, 3], 0.75 * flat[2] + 0.25 * flat[3], atol=1e-15)
    np.testing.assert_allclose(got[:, 0, 4], 2 * flat[0] - flat[1], atol=1e-15)  # extrapolated
    np.testing.assert_allclose(got[:, 0, 5], 2.5 * flat[7] - 1.5 * flat[6], atol=1e-15)


@pytest.mark.parametrize("model", ["equidistant", "radtan", "none"])
def test_solve_sources_solves_the_row_fixed_point(model):
    """The returned point is where the GS pixel's ray lands at the rotation of the row it is
    read at: forward homography K R_s K^-1 maps it back onto the GS pixel, the lens projection
    matches OpenCV, and its capture row is the row whose rotation was used."""
    D = {"equidistant": FISHEYE_D, "radtan": RADTAN_D, "none": ()}[model]
    cam = SourceCamera(model, K, D, H, 1024)
    rows = 256
    rate = np.array([1.5, -2.0, 0.8])
    rot = _rotations(rate, rows=rows, dt=1.2e-4, batch=2, ref=rows // 2)
    k_out = torch.tensor([170.0, 170.0, 159.5, 127.5], dtype=torch.float64)
    q = torch.tensor(
        [[30.0, 25.0], [290.0, 230.0], [100.5, 30.25], [250.0, 200.0]], dtype=torch.float64
    )
    pts = solve_sources(rot, k_out, cam, q, iters=12)
    assert int(((pts.row >= 0) & (pts.row <= rows - 1)).sum()) >= 6
    # capture row of the source point
    raw = (pts.source[..., 1] + 0.5) * (1024 / H) - 0.5
    np.testing.assert_allclose(pts.row, raw * (rows - 1) / 1023, atol=1e-9)
    # the rotation at that row (SciPy, constant rate) maps the source ray back onto q
    for b in range(2):
        for n in range(len(q)):
            t = (float(pts.row[b, n]) - rows // 2) * 1.2e-4
            R = Rotation.from_rotvec(t * rate).as_matrix()
            p = np.array([*pts.pixel[b, n].tolist(), 1.0])
            ray = np.linalg.solve(_k_matrix(k_out.tolist()), p)
            back = _k_matrix(k_out.tolist()) @ (R @ ray)
            # rows beyond the image (its edge is read there) extrapolate the rotation linearly
            inside = 0.0 <= float(pts.row[b, n]) <= rows - 1
            tol = 1e-6 if inside else 0.05
            np.testing.assert_allclose(back[:2] / back[2], q[n].numpy(), atol=tol)
            zero = np.zeros(3)
            if model == "equidistant":
                ref, _ = cv2.fisheye.projectPoints(
                    ray[None, None], zero, zero, _k_matrix(K), np.array(D)
                )
            else:
                dist = np.array(D) if D else np.zeros(4)
                ref, _ = cv2.projectPoints(ray[None], zero, zero, _k_matrix(K), dist)
            np.testing.assert_allclose(pts.source[b, n].numpy(), ref.reshape(2), atol=1e-6)


def test_fixed_point_converges_geometrically():
    cam = SourceCamera("equidistant", K, FISHEYE_D, H, H)
    rot = _rotations([2.0, -3.0, 1.0], dt=1.2e-4)
    q = torch.from_numpy(np.stack(np.meshgrid(np.arange(0, W, 7.0), np.arange(0, H, 7.0)), -1))
    q = q.reshape(-1, 2)
    exact = solve_sources(rot, torch.tensor(K, dtype=torch.float64), cam, q, 30).source
    errs = [
        float((solve_sources(rot, torch.tensor(K, dtype=torch.float64), cam, q, i).source - exact)
              .norm(dim=-1).max())
        for i in range(5)
    ]  # fmt: skip
    assert errs[0] > 0.5  # no iteration: the rotation at the wrong row
    assert errs[3] < 1e-3 and errs[4] < 1e-4
    assert all(b < 0.2 * a for a, b in itertools.pairwise(errs))


@pytest.mark.parametrize("model", ["equidistant", "radtan"])
def test_identity_rotation_is_opencvs_undistortion(model):
    """Without motion the map is the lens alone: OpenCV's undistortion maps of the same
    cameras, and the corrected image is cv2.remap of the source with them."""
    D = FISHEYE_D if model == "equidistant" else RADTAN_D[:4]
    cam = SourceCamera(model, K, D, H, H)
    k_out = np.array([150.0, 150.0, 159.5, 127.5])
    Dn = np.array(D)
    if model == "equidistant":
        mx, my = cv2.fisheye.initUndistortRectifyMap(
            _k_matrix(K), Dn.reshape(4, 1), np.eye(3), _k_matrix(k_out), (W, H), cv2.CV_32FC1
        )
    else:
        mx, my = cv2.initUndistortRectifyMap(
            _k_matrix(K), Dn, np.eye(3), _k_matrix(k_out), (W, H), cv2.CV_32FC1
        )
    rot = torch.eye(3, dtype=torch.float64).expand(1, H, 3, 3)
    for step in (1, 8):
        rm = RotationRemap((W, H), k_out, cam, step=step, iters=2)
        m = rm.full_map(rm.node_maps(rot)[0])
        assert m.shape == (H, W, 2) and m.dtype == np.float32
        np.testing.assert_allclose(m[..., 0], mx, atol=2e-3)
        np.testing.assert_allclose(m[..., 1], my, atol=2e-3)
    img = (np.random.default_rng(0).random((H, W)) * 255).astype(np.uint8)
    ref = cv2.remap(img, mx, my, cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
    got = rm([img], rot)[0]
    assert np.abs(got.astype(int) - ref).max() <= 1


def test_nodes_reproduce_the_per_pixel_map():
    """Bilinear nodes 16 px apart (the lens map kept exact per pixel) stay within 0.02 px of the
    fixed point solved at every pixel, under a fast rotation (2.4 rad/s) of a fisheye camera,
    also across the image's edges."""
    w, h = 640, 512
    k = (369.6, 369.6, 312.7, 258.4)
    cam = SourceCamera("equidistant", k, FISHEYE_D, h, h)
    rot = _rotations([1.2, -2.0, 0.6], rows=h, dt=5.9e-5, ref=h // 2)
    k_out = np.array([320.0, 320.0, 319.5, 255.5])
    exact = RotationRemap((w, h), k_out, cam, step=1, iters=6)
    ref = exact.full_map(exact.node_maps(rot)[0])
    for step, tol in ((8, 0.005), (16, 0.02)):
        rm = RotationRemap((w, h), k_out, cam, step=step, iters=4)
        err = np.linalg.norm(rm.full_map(rm.node_maps(rot)[0]) - ref, axis=-1)
        assert err.max() < tol, (step, err.max())


def test_static_pinhole_identity_copies_the_image():
    cam = SourceCamera("none", K, (), H, H)
    rm = RotationRemap((W, H), np.array(K), cam, step=16)
    img = (np.random.default_rng(1).random((H, W)) * 255).astype(np.uint8)
    rot = torch.eye(3, dtype=torch.float64).expand(2, H, 3, 3)
    out = rm([img, img], rot)
    assert all(np.array_equal(o, img) for o in out)


def test_bad_arguments_are_refused():
    cam = SourceCamera("none", K, (), H, H)
    with pytest.raises(ValueError, match="source camera has 256 rows, not 128"):
        RotationRemap((W, 128), np.array(K), cam)
    with pytest.raises(ValueError, match="step must be >= 1"):
        RotationRemap((W, H), np.array(K), cam, step=0)
    with pytest.raises(ValueError, match="height and raw_height must be >= 2"):
        SourceCamera("none", K, (), 1, H)
    q = torch.zeros(1, 2, dtype=torch.float64)
    k = torch.tensor(K, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"rot must have shape \(B, R>=2, 3, 3\)"):
        solve_sources(torch.eye(3)[None, None].double(), k, cam, q)
    with pytest.raises(ValueError, match="iters must be >= 0"):
        solve_sources(torch.eye(3).expand(1, 4, 3, 3).double(), k, cam, q, iters=-1)
