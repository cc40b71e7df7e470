"""Step 4: flow estimators and the bidirectional consistency filter on synthetic images."""

from __future__ import annotations

import cv2
import numpy as np
import pytest
import torch
from skimage import data as skdata

from src.data.prepare.flow import DISFlow, RAFTFlow, build_flow, consistency_mask


def textured(h=128, w=160):
    img = cv2.resize(skdata.camera(), (w * 2, h * 2), interpolation=cv2.INTER_AREA)
    return img[h // 2 : h // 2 + h, w // 2 : w // 2 + w].copy(), img


def test_consistency_constant_shift():
    fw = torch.zeros(1, 20, 30, 2, dtype=torch.float64)
    fw[..., 0], fw[..., 1] = 3.0, -1.0
    bw = -fw.clone()
    ok = consistency_mask(fw, bw, 0.5)
    # targets leaving the image fail, every other pixel passes
    inside = torch.zeros(20, 30, dtype=torch.bool)
    inside[1:, : 30 - 3] = True
    assert torch.equal(ok[0], inside)
    bw[0, 5:8, 10:15] += torch.tensor([0.0, 0.7], dtype=torch.float64)
    ok2 = consistency_mask(fw, bw, 0.5)
    # pixels whose target (x + 3, y - 1) falls in the perturbed block fail
    assert not ok2[0, 6:9, 7:12].any()
    assert ok2[0, 12:, :20].all()
    valid = torch.ones(20, 30, dtype=torch.bool)
    valid[:, 20:] = False
    ok3 = consistency_mask(fw, -fw, 0.5, valid)
    assert not ok3[0, :, 17:].any() and ok3[0, 1:, :16].all()


def test_consistency_nan_and_shapes():
    fw = torch.zeros(1, 8, 8, 2)
    fw[0, 2, 3] = float("nan")
    ok = consistency_mask(fw, torch.zeros_like(fw), 1.0)
    assert not ok[0, 2, 3] and ok.sum() == 63
    with pytest.raises(ValueError, match="must both have shape"):
        consistency_mask(fw, torch.zeros(1, 8, 9, 2), 1.0)


def test_dis_recovers_a_subpixel_shift():
    h, w = 128, 160
    _, big = textured(h, w)
    base = big[h // 2 : h // 2 + h, w // 2 : w // 2 + w]
    shift = np.array([2.3, -0.6])
    v, u = np.mgrid[0:h, 0:w].astype(np.float32)
    # b(x) = a(x - shift): the flow from a to b is +shift
    mx = (u + w // 2 - shift[0]).astype(np.float32)
    my = (v + h // 2 - shift[1]).astype(np.float32)
    bmap = cv2.remap(big, mx, my, cv2.INTER_CUBIC)
    fw, bw = DISFlow().pair(base, bmap)
    assert fw.shape == (h, w, 2) and fw.dtype == np.float32
    inner = (slice(16, -16), slice(16, -16))
    np.testing.assert_allclose(np.median(fw[inner].reshape(-1, 2), 0), shift, atol=0.05)
    np.testing.assert_allclose(np.median(bw[inner].reshape(-1, 2), 0), -shift, atol=0.05)
    assert np.mean(np.linalg.norm(fw[inner] - shift, axis=-1) < 0.25) > 0.9


def test_build_flow_and_errors(tmp_path):
    assert isinstance(
        build_flow({"method": "dis", "preset": "fast", "finest_scale": None}), DISFlow
    )
    with pytest.raises(ValueError, match=r"flow\.method must be"):
        build_flow({"method": "pwc"})
    with pytest.raises(ValueError, match="preset must be one of"):
        DISFlow(preset="slow")
    with pytest.raises(ValueError, match="unknown parameter 'bogus'"):
        DISFlow(bogus=3)
    with pytest.raises(FileNotFoundError, match="weights file"):
        build_flow({"method": "raft", "weights": str(tmp_path / "none.pth")})


def test_raft_loads_a_state_dict_and_runs(tmp_path):
    """The RAFT path end to end with a (randomly initialised) state_dict file."""
    from torchvision.models.optical_flow import raft_small

    torch.manual_seed(0)
    path = tmp_path / "raft_small.pth"
    torch.save(raft_small(weights=None).state_dict(), path)
    est = RAFTFlow(path, model="raft_small", iters=2)
    a, _ = textured(130, 140)  # not a multiple of 8: padded inside
    fw, bw = est.pair(a, a)
    assert fw.shape == (130, 140, 2) and bw.shape == (130, 140, 2)
    assert np.isfinite(fw).all() and np.isfinite(bw).all()
    torch.save({"wrong": torch.zeros(1)}, tmp_path / "bad.pth")
    with pytest.raises(ValueError, match="is not a raft_small state_dict"):
        RAFTFlow(tmp_path / "bad.pth")
