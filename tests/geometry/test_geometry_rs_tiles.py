"""The CPU projection without autograd, tile by tile (``src.geometry.rolling_shutter``
``_project_tiles``): the same flow as the whole-image planes and as an independent numpy
reference, for shared and per-image LUTs, no LUT, tiles that split the image unevenly, mixed
dtypes; autograd and non-finite depth keep the planes."""

import numpy as np
import pytest
import torch

from src.geometry import rolling_shutter as rs
from src.geometry import rs_project, rs_to_gs_flow

from .test_geometry_rolling_shutter import _np_rs_flow


def _inputs(B, H, W, dtype=torch.float32, pose_dtype=None, lut="shared", seed=0):
    g = torch.Generator().manual_seed(seed)
    depth = (1.0 + 4.0 * torch.rand(B, H, W, generator=g, dtype=torch.float64)).to(dtype)
    poses = (0.03 * torch.randn(B, H, 6, generator=g, dtype=torch.float64)).to(pose_dtype or dtype)
    k = torch.tensor([[0.9 * W, 0.9 * W, (W - 1) / 2, (H - 1) / 2]], dtype=poses.dtype)
    k = k.expand(B, 4)
    rows = torch.arange(H)[:, None] + (torch.arange(W)[None, :] * 3) // W - 1
    table = {"shared": rows.clamp(0, H - 1), "none": None,
             "batched": torch.randint(0, H, (B, H, W), generator=g)}  # fmt: skip
    return depth, poses, k, table[lut]


@pytest.mark.parametrize("lut", ["shared", "none", "batched"])
def test_tiles_match_the_planes_and_numpy(monkeypatch, lut):
    depth, poses, k, table = _inputs(2, 37, 23, torch.float64, lut=lut)
    monkeypatch.setattr(rs, "_TILE_PIXELS", 100)  # 4 rows a tile: 37 rows split unevenly
    with torch.no_grad():
        assert rs._tiles_apply(depth, poses, poses)
        tiled = rs_project(depth, poses, k, table)
        flow = rs_to_gs_flow(depth, poses, k, table)
    monkeypatch.setattr(rs, "_TILE_PIXELS", 1 << 40)
    with torch.no_grad():
        assert not rs._tiles_apply(depth, poses, poses)
        planes = rs_project(depth, poses, k, table)
    for a, b in zip(tiled, planes, strict=True):
        assert a.dtype == b.dtype and a.shape == b.shape
        torch.testing.assert_close(a, b, rtol=1e-12, atol=1e-9)
    ref = _np_rs_flow(depth.numpy(), poses.numpy(), k.numpy(), None if table is None
                      else table.numpy())  # fmt: skip
    np.testing.assert_allclose(flow.numpy(), ref, rtol=1e-9, atol=1e-8)


@pytest.mark.parametrize(("dtype", "pose_dtype"), [(torch.float32, torch.float32),
                                                   (torch.float64, torch.float32),
                                                   (torch.float32, torch.float64)])  # fmt: skip
def test_tiles_keep_the_dtype_and_float32_values(monkeypatch, dtype, pose_dtype):
    depth, poses, k, table = _inputs(3, 64, 48, dtype, pose_dtype)
    monkeypatch.setattr(rs, "_TILE_PIXELS", 500)
    with torch.inference_mode():
        tiled = rs_to_gs_flow(depth, poses, k, table)
    monkeypatch.setattr(rs, "_TILE_PIXELS", 1 << 40)
    with torch.inference_mode():
        planes = rs_to_gs_flow(depth, poses, k, table)
    assert tiled.dtype == planes.dtype == torch.promote_types(dtype, pose_dtype)
    # float32: the sums formed in another order, a few units in the last place of the pixel
    torch.testing.assert_close(tiled, planes, rtol=0, atol=2e-4)


def test_autograd_and_unknown_depth_keep_the_planes(monkeypatch):
    depth, poses, k, table = _inputs(1, 20, 16, torch.float64)
    monkeypatch.setattr(rs, "_TILE_PIXELS", 10)
    poses.requires_grad_(True)
    maps = rs._row_maps(poses[..., 3:], poses[..., :3], k)
    assert not rs._tiles_apply(depth, poses, maps)  # a gradient is needed
    flow = rs_to_gs_flow(depth, poses, k, table)
    flow.sum().backward()
    assert poses.grad is not None and torch.isfinite(poses.grad).all()
    depth = depth.clone()
    depth[0, 3, 5] = float("nan")
    depth[0, 7, 2] = float("inf")
    with torch.no_grad():
        flow = rs_to_gs_flow(depth, poses.detach(), k, table)
    bad = ~torch.isfinite(flow).all(-1)
    assert bad.sum() == 2 and bad[0, 3, 5] and bad[0, 7, 2]
