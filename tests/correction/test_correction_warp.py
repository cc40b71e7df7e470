"""src.correction: sampling, flow inversion, hole filling and image correction vs OpenCV."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from skimage import data as skdata

from src.correction import correct_image, invert_flow, push_pull_fill, sample_bilinear

H, W = 96, 128


def affine_flow(A, c):
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    p = np.stack([u, v], -1)
    return p @ np.asarray(A).T + c - p, p


def test_sample_bilinear_matches_cv2_remap():
    rng = np.random.default_rng(0)
    img = rng.random((H, W)).astype(np.float32)
    uv = np.stack([rng.uniform(0, W - 1, (40, 50)), rng.uniform(0, H - 1, (40, 50))], -1).astype(
        np.float32
    )
    ref = cv2.remap(img, uv[..., 0], uv[..., 1], cv2.INTER_LINEAR)
    out = sample_bilinear(torch.from_numpy(img)[None, None], torch.from_numpy(uv)[None])[0, 0]
    np.testing.assert_allclose(out.numpy(), ref, atol=2e-3)  # cv2 uses 5-bit fixed-point weights


@pytest.mark.parametrize(("level", "atol"), [(0, 1e-6), (2, 5e-3)])
def test_invert_affine_flow(level, atol):
    A = np.array([[1.0, 0.03], [0.01, 1.04]])
    c = np.array([2.3, -1.7])
    F, p = affine_flow(A, c)
    G, covered = invert_flow(torch.from_numpy(F)[None], iters=6, level=level)
    src = (p - c) @ np.linalg.inv(A).T
    inside = (src[..., 0] > 1) & (src[..., 0] < W - 2) & (src[..., 1] > 1) & (src[..., 1] < H - 2)
    np.testing.assert_allclose(G[0].numpy()[inside], (src - p)[inside], atol=atol)
    assert covered[0].numpy()[inside].all()
    assert not covered[0].numpy()[src[..., 1] < -2].any()  # reads above the RS image


def test_invert_fills_unknown_pixels():
    A = np.array([[1.0, 0.02], [0.0, 1.03]])
    F, p = affine_flow(A, [1.0, 0.5])
    F[30:45, 40:70] = np.nan
    G, covered = invert_flow(torch.from_numpy(F)[None])
    assert torch.isfinite(G).all()
    src = (p - [1.0, 0.5]) @ np.linalg.inv(A).T
    hole = (src[..., 0] > 42) & (src[..., 0] < 68) & (src[..., 1] > 32) & (src[..., 1] < 43)
    assert not covered[0].numpy()[hole].any()
    # the filled displacement is an interpolation of the smooth surroundings
    np.testing.assert_allclose(G[0].numpy()[hole], (src - p)[hole], atol=0.3)


def test_push_pull_constant_and_empty():
    rng = np.random.default_rng(1)
    weight = torch.from_numpy((rng.random((2, 1, 33, 47)) > 0.8).astype(np.float64))
    sums = weight * torch.tensor([3.0, -2.0], dtype=torch.float64).view(1, 2, 1, 1)
    out = push_pull_fill(sums, weight)
    np.testing.assert_allclose(out[:, 0].numpy(), 3.0, rtol=1e-12)
    np.testing.assert_allclose(out[:, 1].numpy(), -2.0, rtol=1e-12)
    assert (push_pull_fill(torch.zeros(1, 1, 5, 5), torch.zeros(1, 1, 5, 5)) == 0).all()
    with pytest.raises(ValueError, match="push_pull_fill"):
        push_pull_fill(sums, weight[:, :, :3])


@pytest.mark.parametrize("level", [0, 2])
def test_correct_image_undoes_a_warp(level):
    """RS(p) = GS(p + F(p)) made with cv2.remap; correcting RS with F must give GS back."""
    gs = cv2.resize(skdata.camera(), (W, H), interpolation=cv2.INTER_AREA).astype(np.float32)
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    # a rolling-shutter-like flow: shear and scale growing with the row
    F = np.stack([1.5 + 0.04 * v + 0.002 * u, -0.5 + 0.03 * v], -1)
    rs = cv2.remap(
        gs, (u + F[..., 0]).astype(np.float32), (v + F[..., 1]).astype(np.float32), cv2.INTER_CUBIC
    )
    out = correct_image(torch.from_numpy(rs)[None], torch.from_numpy(F).float()[None], level=level)
    out = out[0].numpy()
    inner = (slice(8, -8), slice(8, -8))
    err = np.abs(out[inner] - gs[inner])
    psnr = 10 * np.log10(255.0**2 / np.mean(err**2))
    assert psnr > 30, psnr
    uncorrected = 10 * np.log10(255.0**2 / np.mean((rs[inner] - gs[inner]) ** 2))
    assert psnr > uncorrected + 10
    # uint8 in -> uint8 out; channels kept
    out8 = correct_image(
        torch.from_numpy(rs.astype(np.uint8))[None, None].expand(2, 3, H, W),
        torch.from_numpy(F).float()[None].expand(2, H, W, 2),
    )
    assert out8.dtype == torch.uint8 and out8.shape == (2, 3, H, W)


def test_correct_image_errors():
    with pytest.raises(ValueError, match="flow must have shape"):
        correct_image(torch.zeros(1, H, W), torch.zeros(1, H, W))
    with pytest.raises(ValueError, match="matching flow"):
        correct_image(torch.zeros(1, H, W + 1), torch.zeros(1, H, W, 2))
    with pytest.raises(ValueError, match="floating-point"):
        invert_flow(torch.zeros(1, H, W, 2, dtype=torch.int64))


@pytest.mark.parametrize("level", [0, 2])
@pytest.mark.parametrize("width", [W, W + 3])
def test_padding_outside_the_rs_image(level, width):
    """A shift of 3 columns: the first GS columns read beyond the RS image's left edge (also with
    a width that is no multiple of the inversion's blocks)."""
    rs = torch.arange(width, dtype=torch.float32).expand(1, H, width).contiguous() + 10
    flow = torch.zeros(1, H, width, 2)
    flow[..., 0] = 3.0  # RS pixel u lands at u + 3: GS pixel q reads RS at q - 3
    border = correct_image(rs, flow, level=level)
    zeros = correct_image(rs, flow, level=level, padding="zeros")
    np.testing.assert_allclose(border[0, :, 5:].numpy(), rs[0, :, 2:-3].numpy(), atol=1e-4)
    np.testing.assert_allclose(zeros[0, :, 5:].numpy(), rs[0, :, 2:-3].numpy(), atol=1e-4)
    assert (border[0, :, :2] == 10).all()  # the edge pixel
    assert (zeros[0, :, :2] == 0).all()


@pytest.mark.parametrize(("h", "w"), [(H, W), (H + 1, W - 5)])
def test_correct_image_unknown_flow_and_odd_sizes(h, w):
    """An affine flow with a hole of unknown (NaN) flow: level 2 (block sums with incomplete last
    blocks, inversion at the nodes) gives the exact backward warp like level 0."""
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    p = np.stack([u, v], -1)
    A, c = np.array([[1.0, 0.02], [0.01, 1.03]]), np.array([1.0, 0.5])
    F = p @ A.T + c - p
    F[30:45, 40:70] = np.nan
    src = (p - c) @ np.linalg.inv(A).T  # where GS pixel q reads the RS image
    rs = torch.from_numpy(np.sin(u / 7.0) + np.cos(v / 5.0)).float()[None]  # RS(p) = f(p)
    expect = np.sin(src[..., 0] / 7.0) + np.cos(src[..., 1] / 5.0)
    hole = (src[..., 0] > 38) & (src[..., 0] < 72) & (src[..., 1] > 28) & (src[..., 1] < 47)
    inner = np.zeros((h, w), bool)
    inner[4:-4, 4:-4] = True
    for level in (0, 2):
        out = correct_image(rs, torch.from_numpy(F).float()[None], level=level)[0].numpy()
        # bilinear resampling of f errs by <= (f_uu + f_vv) / 8 = (1/49 + 1/25) / 8 = 0.0075
        np.testing.assert_allclose(out[inner & ~hole], expect[inner & ~hole], atol=8e-3)
        # in the hole the flow is a push-pull interpolation (<= 0.3 px off) and |grad f| <= 0.35
        np.testing.assert_allclose(out[hole], expect[hole], atol=0.1)
