"""Rolling-shutter projection and flow vs hand arithmetic and a numpy + cv2.Rodrigues reference."""

import math

import cv2
import numpy as np
import pytest
import torch

from src.geometry import (
    constant_velocity_row_poses,
    pinhole_project,
    pinhole_unproject,
    pixel_grid,
    pose6_to_matrix,
    rotation_only_flow,
    rs_project,
    rs_to_gs_flow,
    transform_points,
)

F64 = torch.float64
K_SMALL = [100.0, 200.0, 50.0, 40.0]  # fx, fy, cx, cy


def _t(x):
    return torch.as_tensor(np.asarray(x), dtype=F64)


def _K(k):
    return np.array([[k[0], 0.0, k[2]], [0.0, k[1], k[3]], [0.0, 0.0, 1.0]])


def _np_rs_flow(depth, row_poses, k, lut=None):
    """Independent reference: per-pixel X = d K^-1 p, x = K (R X + t), flow = x[:2]/x[2] - p."""
    B, H, W = depth.shape
    if lut is None:
        lut = np.broadcast_to(np.arange(H)[:, None], (H, W))
    lut = np.broadcast_to(lut, (B, H, W))
    u, v = np.meshgrid(np.arange(W, dtype=float), np.arange(H, dtype=float))
    p = np.stack([u, v, np.ones_like(u)], axis=-1)  # (H, W, 3)
    out = []
    for b in range(B):
        K = _K(k[b])
        rots = np.stack([cv2.Rodrigues(pose[3:])[0] for pose in row_poses[b]])  # (R, 3, 3)
        X = depth[b][..., None] * (p @ np.linalg.inv(K).T)
        Xg = np.einsum("hwij,hwj->hwi", rots[lut[b]], X) + row_poses[b][lut[b], :3]
        x = Xg @ K.T
        out.append(x[..., :2] / x[..., 2:] - p[..., :2])
    return np.stack(out)


def _random_case(B=2, H=6, W=7, R=None, seed=0, t_scale=0.05, r_scale=0.05):
    rng = np.random.default_rng(seed)
    R = H if R is None else R
    depth = rng.uniform(1.0, 10.0, size=(B, H, W))
    poses = np.concatenate(
        [rng.normal(size=(B, R, 3)) * t_scale, rng.normal(size=(B, R, 3)) * r_scale], -1
    )
    poses[:, 0] = 0.0  # row 0 is the identity
    k = np.stack([[300.0, 310.0, W / 2 - 0.5, H / 2 + 0.25]] * B) + rng.uniform(0, 5, (B, 4))
    return depth, poses, k


def test_identity_poses_give_zero_flow():
    depth, _, k = _random_case()
    flow = rs_to_gs_flow(_t(depth), torch.zeros(2, 6, 6, dtype=F64), _t(k))
    assert flow.shape == (2, 6, 7, 2)
    np.testing.assert_allclose(flow.numpy(), 0.0, atol=1e-12)


def test_hand_computed_translation_pixel():
    # K = (fx, fy, cx, cy) = (100, 200, 50, 40); pixel (u, v) = (60, 30), depth 2, row 30 moved by
    # t = (0.1, -0.2, 0.5), no rotation:
    #   X  = 2 * ((60 - 50) / 100, (30 - 40) / 200, 1) = (0.2, -0.1, 2)
    #   X' = X + t = (0.3, -0.3, 2.5)
    #   u' = 100 * 0.3 / 2.5 + 50 = 62,   v' = 200 * (-0.3) / 2.5 + 40 = 16
    #   flow = (62 - 60, 16 - 30) = (2, -14),   z_gs = 2.5
    H, W = 32, 64
    depth = torch.full((1, H, W), 2.0, dtype=F64)
    poses = torch.zeros(1, H, 6, dtype=F64)
    poses[0, 30, :3] = _t([0.1, -0.2, 0.5])
    k = _t([K_SMALL])
    flow = rs_to_gs_flow(depth, poses, k)
    np.testing.assert_allclose(flow[0, 30, 60].numpy(), [2.0, -14.0], atol=1e-12)
    uv, z = rs_project(depth, poses, k)
    np.testing.assert_allclose(uv[0, 30, 60].numpy(), [62.0, 16.0], atol=1e-12)
    assert z[0, 30, 60].item() == pytest.approx(2.5, abs=1e-14)
    others = torch.ones(H, dtype=torch.bool)
    others[30] = False
    np.testing.assert_allclose(flow[0, others].numpy(), 0.0, atol=1e-12)  # rows with identity


def test_hand_computed_rotation_pixel():
    # Row 10 rotated by +90 deg about z: R (x, y, z) = (-y, x, z). Pixel (60, 10), depth 3:
    #   X = 3 * ((60 - 50) / 100, (10 - 40) / 200, 1) = (0.3, -0.45, 3);  R X = (0.45, 0.3, 3)
    #   u' = 100 * 0.45 / 3 + 50 = 65,   v' = 200 * 0.3 / 3 + 40 = 60  ->  flow (5, 50)
    H, W = 16, 64
    poses = torch.zeros(1, H, 6, dtype=F64)
    poses[0, 10, 5] = math.pi / 2
    flow = rs_to_gs_flow(torch.full((1, H, W), 3.0, dtype=F64), poses, _t([K_SMALL]))
    np.testing.assert_allclose(flow[0, 10, 60].numpy(), [5.0, 50.0], atol=1e-12)
    rot_flow = rotation_only_flow(poses[..., 3:], _t([K_SMALL]), W=W)
    np.testing.assert_allclose(rot_flow[0, 10, 60].numpy(), [5.0, 50.0], atol=1e-12)


def test_general_motion_vs_numpy_reference():
    depth, poses, k = _random_case(B=3, H=9, W=11, seed=1, t_scale=0.2, r_scale=0.1)
    flow = rs_to_gs_flow(_t(depth), _t(poses), _t(k)).numpy()
    np.testing.assert_allclose(flow, _np_rs_flow(depth, poses, k), atol=1e-10)
    assert np.abs(flow).max() > 1.0  # a real motion, not a trivially small one


def test_pure_rotation_is_homography_for_any_depth():
    depth, poses, k = _random_case(B=2, H=12, W=16, seed=2)
    poses[..., :3] = 0.0
    rng = np.random.default_rng(3)
    other_depth = rng.uniform(0.1, 100.0, size=depth.shape)
    f1 = rs_to_gs_flow(_t(depth), _t(poses), _t(k)).numpy()
    f2 = rs_to_gs_flow(_t(other_depth), _t(poses), _t(k)).numpy()
    f_rot = rotation_only_flow(_t(poses[..., 3:]), _t(k), W=16).numpy()
    # homography K R_v K^-1 of each row, built in numpy from cv2.Rodrigues
    u, v = np.meshgrid(np.arange(16.0), np.arange(12.0))
    p = np.stack([u, v, np.ones_like(u)], -1)
    ref = np.empty_like(f1)
    for b in range(2):
        K = _K(k[b])
        hom = np.stack([K @ cv2.Rodrigues(r)[0] @ np.linalg.inv(K) for r in poses[b, :, 3:]])
        x = np.einsum("hij,hwj->hwi", hom, p)
        ref[b] = x[..., :2] / x[..., 2:] - p[..., :2]
    np.testing.assert_allclose(f1, ref, atol=1e-10)
    np.testing.assert_allclose(f2, ref, atol=1e-10)
    np.testing.assert_allclose(f_rot, ref, atol=1e-10)


def test_lut_gathering_uses_row_poses_at_lut():
    B, H, W, R = 2, 5, 6, 7
    depth, poses, k = _random_case(B=B, H=H, W=W, R=R, seed=4, t_scale=0.2)
    v, u = np.meshgrid(np.arange(H), np.arange(W), indexing="ij")
    lut = (v + u) % R  # differs from the identity lut[v, u] = v
    assert not np.array_equal(lut, np.broadcast_to(np.arange(H)[:, None], (H, W)))
    flow = rs_to_gs_flow(_t(depth), _t(poses), _t(k), torch.as_tensor(lut)).numpy()
    np.testing.assert_allclose(flow, _np_rs_flow(depth, poses, k, lut), atol=1e-10)

    # a different lut per batch item, int32
    lut_b = np.stack([(2 * v + u + b) % R for b in range(B)]).astype(np.int32)
    flow_b = rs_to_gs_flow(_t(depth), _t(poses), _t(k), torch.as_tensor(lut_b)).numpy()
    np.testing.assert_allclose(flow_b, _np_rs_flow(depth, poses, k, lut_b), atol=1e-10)
    rot = rotation_only_flow(_t(poses[..., 3:]), _t(k), torch.as_tensor(lut_b)).numpy()
    no_t = poses.copy()
    no_t[..., :3] = 0.0
    np.testing.assert_allclose(rot, _np_rs_flow(depth, no_t, k, lut_b), atol=1e-10)


def test_identity_lut_equals_no_lut():
    depth, poses, k = _random_case(seed=5)
    lut = torch.arange(6)[:, None].expand(6, 7)
    a = rs_to_gs_flow(_t(depth), _t(poses), _t(k), lut)
    b = rs_to_gs_flow(_t(depth), _t(poses), _t(k))
    np.testing.assert_array_equal(a.numpy(), b.numpy())


def test_constant_velocity_row_poses_exact():
    xi = _t([[0.1, -0.2, 0.3, 0.01, 0.02, -0.03], [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]])
    rows = constant_velocity_row_poses(xi, 5)
    assert rows.shape == (2, 5, 6)
    np.testing.assert_array_equal(rows[1].numpy(), np.outer([0.0, 0.25, 0.5, 0.75, 1.0], xi[1]))
    np.testing.assert_array_equal(rows[:, 0].numpy(), 0.0)
    np.testing.assert_array_equal(rows[:, -1].numpy(), xi.numpy())
    rows256 = constant_velocity_row_poses(xi, 256)
    np.testing.assert_array_equal(rows256[0, 51].numpy(), (51 / 255) * xi[0].numpy())


def test_nan_depth_gives_nan_only_there_and_finite_gradients():
    depth, poses, k = _random_case(seed=6)
    depth_nan = depth.copy()
    depth_nan[1, 2, 3] = np.nan
    depth_nan[0, 0, 0] = np.inf
    p = _t(poses).requires_grad_()
    flow = rs_to_gs_flow(_t(depth_nan), p, _t(k))
    bad = ~torch.isfinite(flow)
    assert bad[1, 2, 3].all() and bad[0, 0, 0].all() and int(bad.sum()) == 4
    ref = rs_to_gs_flow(_t(depth), _t(poses), _t(k))
    np.testing.assert_array_equal(flow[~bad].detach().numpy(), ref[~bad].numpy())
    _, z = rs_project(_t(depth_nan), _t(poses), _t(k))
    assert torch.isnan(z[1, 2, 3]) and int(torch.isnan(z).sum()) == 2
    flow[~bad].square().sum().backward()  # a masked loss, as in training
    assert torch.isfinite(p.grad).all() and p.grad.abs().sum() > 0


def test_gradient_values_at_zero_rotation():
    # u' = fx (X + tx) / Z + cx  ->  d flow_u / d tx = fx / d at every pixel of that row
    H, W = 4, 5
    depth = torch.full((1, H, W), 2.0, dtype=F64, requires_grad=True)
    poses = torch.zeros(1, H, 6, dtype=F64, requires_grad=True)
    flow = rs_to_gs_flow(depth, poses, _t([K_SMALL]))
    (g,) = torch.autograd.grad(flow[0, 2, 3, 0], poses, retain_graph=True)
    assert torch.isfinite(g).all()
    assert g[0, 2, 0].item() == pytest.approx(100.0 / 2.0, abs=1e-12)
    # d flow_v / d rx at pixel (u, v): rotation about x moves y by -z -> dv = -fy (1 + y^2)
    flow[0, 1, 4, 1].backward()
    y = (1 - 40.0) / 200.0
    assert poses.grad[0, 1, 3].item() == pytest.approx(-200.0 * (1 + y * y), abs=1e-10)
    assert torch.isfinite(depth.grad).all()


def test_gradcheck_rs_to_gs_flow():
    B, H, W, R = 2, 4, 5, 6
    depth, poses, k = _random_case(B=B, H=H, W=W, R=R, seed=7, t_scale=0.1, r_scale=0.1)
    lut = torch.as_tensor(np.random.default_rng(8).integers(0, R, size=(H, W)))
    args = tuple(_t(a).requires_grad_() for a in (depth, poses, k))
    assert torch.autograd.gradcheck(lambda d, p, kk: rs_to_gs_flow(d, p, kk, lut), args)
    rot_args = (_t(poses[..., 3:]).requires_grad_(), args[2])
    assert torch.autograd.gradcheck(lambda r, kk: rotation_only_flow(r, kk, lut), rot_args)
    lut_b = torch.as_tensor(np.random.default_rng(9).integers(0, R, size=(B, H, W)))
    assert torch.autograd.gradcheck(lambda d, p, kk: rs_to_gs_flow(d, p, kk, lut_b), args)


def test_rs_project_agrees_with_camera_and_se3_functions():
    # the same projection assembled from pinhole_unproject -> transform_points -> pinhole_project
    depth, poses, k = _random_case(B=2, H=5, W=6, seed=10, t_scale=0.3, r_scale=0.2)
    uv, z = rs_project(_t(depth), _t(poses), _t(k))
    grid = pixel_grid(5, 6, dtype=F64)  # (H, W, 2)
    X = pinhole_unproject(grid, _t(depth), _t(k)[:, None, None, :])  # (B, H, W, 3)
    T = pose6_to_matrix(_t(poses))  # (B, H, 4, 4): one transform per row, applied to its W pixels
    Xg = transform_points(T, X)
    np.testing.assert_allclose(uv.numpy(), pinhole_project(Xg, _t(k)[:, None, None, :]), atol=1e-10)
    np.testing.assert_allclose(z.numpy(), Xg[..., 2].numpy(), atol=1e-12)


def test_float32_matches_float64():
    depth, poses, k = _random_case(B=2, H=32, W=40, seed=9, t_scale=0.1)
    f64 = rs_to_gs_flow(_t(depth), _t(poses), _t(k))
    f32 = rs_to_gs_flow(_t(depth).float(), _t(poses).float(), _t(k).float())
    assert f32.dtype == torch.float32
    np.testing.assert_allclose(f32.double().numpy(), f64.numpy(), atol=1e-3)
