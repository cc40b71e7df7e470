"""src.correction: sampling, flow inversion, hole filling and image correction vs OpenCV."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from skimage import data as skdata

from src.correction import correct_image, sample_bilinear

H, W = 96, 128


def affine_flow(A, c, h=H, w=W):
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    p = np.stack([u, v], -1)
    return p @ np.asarray(A).T + c - p, p


def source_map(flow: np.ndarray, **kw) -> np.ndarray:
    """Where correct_image reads the RS image, ``(H, W, 2)``: correcting the two images whose
    values are the pixel coordinates u and v (bilinear resampling reproduces them exactly)."""
    h, w = flow.shape[:2]
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    coords = torch.from_numpy(np.stack([u, v]))[None]
    out = correct_image(coords, torch.from_numpy(flow)[None], **kw)
    return out[0].permute(1, 2, 0).numpy()


def test_sample_bilinear_matches_cv2_remap():
    rng = np.random.default_rng(0)
    img = rng.random((H, W)).astype(np.float32)
    uv = np.stack([rng.uniform(0, W - 1, (40, 50)), rng.uniform(0, H - 1, (40, 50))], -1).astype(
        np.float32
    )
    ref = cv2.remap(img, uv[..., 0], uv[..., 1], cv2.INTER_LINEAR)
    out = sample_bilinear(torch.from_numpy(img)[None, None], torch.from_numpy(uv)[None])[0, 0]
    np.testing.assert_allclose(out.numpy(), ref, atol=2e-3)  # cv2 uses 5-bit fixed-point weights


@pytest.mark.parametrize(("level", "h", "w"), [(0, H, W), (2, H, W), (3, H, W), (2, H + 3, W - 5)])
def test_inverse_of_an_affine_flow_is_exact(level, h, w):
    """The source map is the exact inverse of an affine flow, at every level: the block means
    of an affine flow are its values at the block centres, the fixed point converges, and the
    upsampling from the nodes reproduces an affine map. Exact from 2 blocks inside the edges:
    beyond the outer block centres the flow is held constant (as grid_sample's border padding
    does), and the incomplete last blocks of an odd size have their mean off their centre."""
    A = np.array([[1.0, 0.03], [0.01, 1.04]])
    c = np.array([2.3, -1.7])
    F, p = affine_flow(A, c, h, w)
    src = (p - c) @ np.linalg.inv(A).T

    def within(m):
        u, v = src[..., 0], src[..., 1]
        return (u >= m) & (u <= w - 1 - m) & (v >= m) & (v <= h - 1 - m)

    k = 2**level
    got = source_map(F, level=level, iters=6)
    err = np.abs(got - src).max(-1)
    assert err[within(2 * k)].max() < 1e-6
    assert err[within(0)].max() < 0.02 * k  # near the edges: the flow's change over ~k px
    # outside the RS image: border padding reads the nearest edge pixel
    assert (got[..., 1] >= 0).all() and (got[..., 1] <= h - 1).all()
    # fewer iterations: less exact (the fixed point really is iterated)
    err1 = np.abs(source_map(F, level=level, iters=1) - src).max(-1)[within(2 * k)].max()
    assert 1e-4 < err1 < 0.05


@pytest.mark.parametrize("level", [2, 3])
def test_the_edge_pixels_are_solved_themselves(level):
    """The first and last pixel rows / columns are nodes of the inversion (not interpolated
    from a node beyond the image): under a shear their source is the fixed point there, with the
    flow held constant beyond the outer block centres, (k - 1) / 2 px inside the edges."""
    k, a = 2**level, 0.06
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    first, last = (k - 1) / 2, H - 1 - (k - 1) / 2  # outer block centres
    # (the source map reads the coordinate images with border padding: clipped to the image)
    rows = source_map(np.stack([a * v, 0 * v], -1), level=level)  # RS pixel (u, v) -> (u + a v, v)
    np.testing.assert_allclose(rows[0, :, 0], np.clip(u[0] - a * first, 0, W - 1), atol=1e-6)
    np.testing.assert_allclose(rows[-1, :, 0], np.clip(u[-1] - a * last, 0, W - 1), atol=1e-6)
    last = W - 1 - (k - 1) / 2
    cols = source_map(np.stack([0 * u, a * u], -1), level=level)
    np.testing.assert_allclose(cols[:, 0, 1], np.clip(v[:, 0] - a * first, 0, H - 1), atol=1e-6)
    np.testing.assert_allclose(cols[:, -1, 1], np.clip(v[:, -1] - a * last, 0, H - 1), atol=1e-6)


@pytest.mark.parametrize("level", [0, 2])
def test_unknown_flow_is_filled_from_its_surroundings(level):
    A = np.array([[1.0, 0.02], [0.0, 1.03]])
    F, p = affine_flow(A, [1.0, 0.5])
    F[30:45, 40:70] = np.nan
    src = (p - [1.0, 0.5]) @ np.linalg.inv(A).T
    got = source_map(F, level=level)
    assert np.isfinite(got).all()
    hole = (src[..., 0] > 42) & (src[..., 0] < 68) & (src[..., 1] > 32) & (src[..., 1] < 43)
    # the filled displacement is an interpolation of the smooth surroundings
    np.testing.assert_allclose(got[hole], src[hole], atol=0.3)
    # inf counts as unknown, like NaN
    F_inf = F.copy()
    F_inf[30:45, 40:70] = [np.inf, -np.inf]
    np.testing.assert_array_equal(source_map(F_inf, level=level), got)


def test_constant_flow_with_sparse_known_pixels_and_no_known_pixel():
    """Push-pull keeps a constant field constant through large holes; no known value at all is
    a zero flow (the image is returned unchanged)."""
    rng = np.random.default_rng(1)
    F = np.broadcast_to(np.array([3.0, -2.0]), (H, W, 2)).copy()
    F[rng.random((H, W)) > 0.05] = np.nan  # 95 % unknown
    F[:40, :60] = np.nan  # and a large empty region
    _, p = affine_flow(np.eye(2), [0.0, 0.0])
    got = source_map(F)
    expect = np.clip(p - [3.0, -2.0], 0, [W - 1, H - 1])
    np.testing.assert_allclose(got, expect, atol=1e-9)
    img = torch.rand(2, H, W, dtype=torch.float64)
    same = correct_image(img, torch.full((2, H, W, 2), np.nan, dtype=torch.float64))
    np.testing.assert_allclose(same.numpy(), img.numpy(), atol=1e-12)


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
    # uint8 in -> uint8 out, the float result rounded (both paddings); channels kept
    rs8 = torch.from_numpy(rs.round().astype(np.uint8))[None, None].expand(2, 3, H, W)
    flow = torch.from_numpy(F).float()[None].expand(2, H, W, 2)
    for padding in ("border", "zeros"):
        out8 = correct_image(rs8, flow, level=level, padding=padding)
        ref = correct_image(rs8.float(), flow, level=level, padding=padding)
        assert out8.dtype == torch.uint8 and out8.shape == (2, 3, H, W)
        diff = (out8.float() - ref).abs()
        assert float(diff.max()) <= 0.5 + 1e-3


@pytest.mark.parametrize("unknown", [True, False], ids=["with_nan", "all_known"])
@pytest.mark.parametrize("level", [1, 2])
def test_correct_image_is_differentiable(level, unknown):
    """Gradients reach the image and the flow, and match finite differences (float64), with
    unknown flow values and without (the block sums' two paths). (Flow coefficients that put no
    sample exactly on a pixel centre, where bilinear sampling has a kink and a central
    difference averages its two one-sided slopes.)"""
    rng = np.random.default_rng(3)
    h, w = 14, 19  # no multiple of the blocks
    v, u = np.mgrid[0:h, 0:w].astype(np.float64)
    F = np.stack([0.8137 + 0.0531 * v, -0.3269 + 0.0217 * u], -1)
    if unknown:
        F[4:7, 5:9] = np.nan
    F[10, 2] = 1.0  # exactly 1: counting the known values must not pass it a gradient
    flow = torch.from_numpy(F)[None].requires_grad_(True)
    img = torch.from_numpy(np.sin(u / 3.0) + np.cos(v / 2.0))[None].requires_grad_(True)
    weights = torch.from_numpy(rng.random((1, h, w)))

    def loss(i, f):
        return (correct_image(i, f, level=level) * weights).sum()

    loss(img, flow).backward()
    assert torch.isfinite(flow.grad).all() and float(flow.grad.abs().sum()) > 0
    assert float(img.grad.abs().sum()) > 0
    assert (flow.grad[0, 4:7, 5:9] == 0).all() == unknown  # unknown values do not count
    d_img = torch.from_numpy(rng.normal(size=(1, h, w)))
    d_flow = torch.from_numpy(rng.normal(size=(1, h, w, 2))) * torch.isfinite(flow).detach()
    eps = 1e-6
    with torch.no_grad():
        fd = (
            loss(img + eps * d_img, flow + eps * d_flow)
            - loss(img - eps * d_img, flow - eps * d_flow)
        ) / (2 * eps)
    analytic = (img.grad * d_img).sum() + (flow.grad.nan_to_num() * d_flow).sum()
    np.testing.assert_allclose(float(analytic), float(fd), rtol=1e-6)


def test_a_batch_equals_its_frames_one_by_one():
    """Frames of 320x256 go through the full-size part one at a time on the CPU: a batch of
    different frames gives each frame's own result (float and uint8)."""
    rng = np.random.default_rng(5)
    h, w = 256, 320
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    flows = np.stack(
        [np.stack([a + 0.02 * v, b - 0.01 * u], -1) for a, b in rng.normal(0, 3, (3, 2))]
    )
    flows[1, 100:140, 50:90] = np.nan
    flow = torch.from_numpy(flows.astype(np.float32))
    img = torch.from_numpy(rng.random((3, 2, h, w)).astype(np.float32))
    batch = correct_image(img, flow)
    for i in range(3):
        torch.testing.assert_close(batch[i : i + 1], correct_image(img[i : i + 1], flow[i : i + 1]))
    img8 = (img * 255).round().to(torch.uint8)
    batch8 = correct_image(img8, flow)
    for i in range(3):
        assert torch.equal(batch8[i : i + 1], correct_image(img8[i : i + 1], flow[i : i + 1]))
    assert not torch.equal(batch8[0], batch8[1])


def test_correct_image_errors():
    with pytest.raises(ValueError, match="flow must have shape"):
        correct_image(torch.zeros(1, H, W), torch.zeros(1, H, W))
    with pytest.raises(ValueError, match="matching flow"):
        correct_image(torch.zeros(1, H, W + 1), torch.zeros(1, H, W, 2))
    with pytest.raises(ValueError, match="floating-point"):
        correct_image(torch.zeros(1, H, W), torch.zeros(1, H, W, 2, dtype=torch.int64))
    with pytest.raises(ValueError, match="level and iters"):
        correct_image(torch.zeros(1, H, W), torch.zeros(1, H, W, 2), level=-1)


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
    # (zeros: the last row's source can lie an ulp beyond the edge and read a 1e-6 of black)
    np.testing.assert_allclose(zeros[0, :, 5:].numpy(), rs[0, :, 2:-3].numpy(), rtol=1e-5)
    assert (border[0, :, :2] == 10).all()  # the edge pixel
    assert (zeros[0, :, :2] == 0).all()


@pytest.mark.parametrize(("h", "w"), [(H, W), (H + 1, W - 5), (3, 2), (1, 7)])
def test_correct_image_unknown_flow_and_odd_sizes(h, w):
    """An affine flow with a hole of unknown (NaN) flow: level 2 (block sums with incomplete last
    blocks, inversion at the nodes) gives the exact backward warp like level 0; tiny images
    (smaller than one block) work."""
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
        assert out.shape == (h, w) and np.isfinite(out).all()
        # bilinear resampling of f errs by <= (f_uu + f_vv) / 8 = (1/49 + 1/25) / 8 = 0.0075
        np.testing.assert_allclose(out[inner & ~hole], expect[inner & ~hole], atol=8e-3)
        # in the hole the flow is a push-pull interpolation (<= 0.3 px off) and |grad f| <= 0.35
        np.testing.assert_allclose(out[hole], expect[hole], atol=0.1)


@pytest.mark.parametrize(("h", "w"), [(16, 20), (15, 22)])
def test_block_sums_of_a_known_flow_count_every_pixel(h, w):
    """A flow without unknown values takes the plain-sum path; its sums and counts equal the
    NaN-skipping path's (forced by one NaN in a block of its own) everywhere else."""
    from src.correction.inverse_warp import _block_sums, _plan

    rng = np.random.default_rng(5)
    flow = torch.from_numpy(rng.normal(size=(2, h, w, 2)))
    plan = _plan(h, w, 4, flow.dtype, flow.device)
    fast = _block_sums(flow, plan)
    holed = flow.clone()
    holed[1, 0, 0, 0] = np.nan
    slow = _block_sums(holed, plan)
    assert slow[1, 2, 0, 0] == 15 and slow[1, 0, 0, 0] == pytest.approx(
        float(flow[1, :4, :4, 0].sum() - flow[1, 0, 0, 0])
    )
    slow[1, 2, 0, 0], slow[1, 0, 0, 0] = fast[1, 2, 0, 0], fast[1, 0, 0, 0]
    torch.testing.assert_close(fast, slow)
    # the counts of the last, shorter blocks
    assert fast[0, 2, -1, -1] == ((h - 1) % 4 + 1) * ((w - 1) % 4 + 1)
