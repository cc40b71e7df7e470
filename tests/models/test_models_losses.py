"""Losses and metrics against hand-computed values."""

from __future__ import annotations

import math

import pytest
import torch

from src.models.losses import epe_loss, masked_l1, pose_loss, predicted_flow
from src.models.metrics import RsCorrectionMetrics, per_image_epe


def test_pose_loss_scale():
    gt = torch.zeros(2, 3, 6, dtype=torch.float64)
    gt[0, 1] = torch.tensor([0.03, 0.0, 0.04, 0.0, 0.0, 0.0])  # |.| = 0.05 m
    gt[1, 2, 3:] = torch.tensor([0.0, 0.012, 0.0])
    # the network predicts 10 x pose: a perfect prediction costs nothing
    assert pose_loss(10 * gt, gt).item() == pytest.approx(0.0, abs=1e-12)
    # a zero prediction costs the mean over 6 rows of ||10 pose||: (0.5 + 0.12) / 6
    assert pose_loss(torch.zeros_like(gt), gt).item() == pytest.approx((0.5 + 0.12) / 6)
    # an unscaled prediction is off by 9 x pose
    assert pose_loss(gt, gt).item() == pytest.approx(9 * (0.05 + 0.012) / 6)
    with pytest.raises(ValueError, match=r"\(B, R, 6\)"):
        pose_loss(torch.zeros(2, 3, 6), torch.zeros(2, 4, 6))


def _two_row_case():
    """2 x 3 image, depth 2, fx = fy = 100: row 1 translated by tx = 0.1 m -> du = 100 * 0.1 / 2."""
    pose = torch.zeros(1, 2, 6, dtype=torch.float64)
    pose[0, 1, 0] = 0.1
    depth = torch.full((1, 2, 3), 2.0, dtype=torch.float64)
    k = torch.tensor([[100.0, 100.0, 1.0, 0.5]], dtype=torch.float64)
    lut = torch.tensor([[0, 0, 0], [1, 1, 1]])
    return pose, depth, k, lut


def test_epe_loss_hand_computed():
    pose, depth, k, lut = _two_row_case()
    depth_mask = torch.ones(1, 2, 3, dtype=torch.bool)
    flow_gt = torch.zeros(1, 2, 3, 2, dtype=torch.float64)
    flow_mask = torch.ones(1, 2, 3, dtype=torch.bool)
    flow_mask[0, 0, 0] = False  # leaves 2 pixels of row 0 (error 0) and 3 of row 1 (error 5)
    pred = 10 * pose  # network scale
    loss = epe_loss(pred, depth, depth_mask, flow_gt, flow_mask, k, lut)
    assert loss.item() == pytest.approx(3 * 5.0 / 5)
    # ground truth at du = 5 in row 1: only row 0's valid pixels err, by 0
    flow_gt[0, 1, :, 0] = 5.0
    assert epe_loss(pred, depth, depth_mask, flow_gt, flow_mask, k, lut).item() == pytest.approx(0)
    # the LUT decides the pose: pixel (u=2, v=0) read at scan line 1 -> it moves by 5 too
    lut2 = lut.clone()
    lut2[0, 2] = 1
    flow = predicted_flow(pred, depth, depth_mask, k, lut2)
    assert flow[0, 0, 2, 0].item() == pytest.approx(5.0)
    assert flow[0, 0, 1, 0].item() == pytest.approx(0.0)


def test_epe_loss_ignores_unknown_pixels_and_keeps_gradients_finite():
    pose, depth, k, lut = _two_row_case()
    depth = depth.clone()
    depth[0, 1, 0] = math.nan  # unknown depth
    depth_mask = torch.isfinite(depth)
    flow_gt = torch.zeros(1, 2, 3, 2, dtype=torch.float64)
    flow_gt[0, 0, 1] = math.nan  # unknown flow
    flow_mask = torch.isfinite(flow_gt).all(-1)
    pred = (10 * pose).requires_grad_(True)
    loss = epe_loss(pred, depth, depth_mask, flow_gt.nan_to_num(0.0), flow_mask, k, lut)
    # valid: row 0 pixels 0 and 2 (error 0), row 1 pixels 1 and 2 (error 5)
    assert loss.item() == pytest.approx(10.0 / 4)
    loss.backward()
    assert torch.isfinite(pred.grad).all()
    # d loss / d tx(row 1) = (2 pixels / 4) * fx / d / 10 (network scale)
    assert pred.grad[0, 1, 0].item() == pytest.approx(0.5 * 100 / 2 / 10)


def test_masked_l1():
    pred = torch.tensor([[[1.0, 2.0], [3.0, 4.0]]])
    target = torch.tensor([[[1.5, math.nan], [1.0, 0.0]]])
    mask = torch.tensor([[[True, False], [True, False]]])
    assert masked_l1(pred, target, mask).item() == pytest.approx((0.5 + 2.0) / 2)
    assert masked_l1(pred, target, torch.zeros_like(mask)).item() == 0.0


def test_per_image_epe_and_metrics():
    gt = torch.zeros(3, 2, 2, 2, dtype=torch.float64)
    gt[0, ..., 0] = 3.0  # image 0: input EPE 3
    gt[1, ..., 1] = 4.0  # image 1: input EPE 4
    gt[2, ..., 0] = 1.0  # image 2: no valid pixel
    pred = torch.zeros_like(gt)
    pred[0, ..., 0] = 2.0  # error 1 < 3: better
    pred[1, ..., 1] = 9.0  # error 5 > 4: worse
    mask = torch.ones(3, 2, 2, dtype=torch.bool)
    mask[0, 0, 0] = False
    mask[1, 1, 1] = False
    mask[2] = False
    pred[0, 0, 0] = 100.0  # masked: ignored
    epe, count = per_image_epe(pred, gt, mask)
    torch.testing.assert_close(epe, torch.tensor([1.0, 5.0, 0.0], dtype=torch.float64))
    assert count.tolist() == [3, 3, 0]

    m = RsCorrectionMetrics(num_groups=10)
    m.update(pred, gt, mask, torch.tensor([2, 7, 7]))
    m.update(pred[:1], gt[:1], mask[:1], torch.tensor([7]))
    res = m.compute()
    # 3 counted images: (1 + 5 + 1) / 3; input (3 + 4 + 3) / 3; ratio 2 / 3
    assert res["epe"] == pytest.approx(7 / 3)
    assert res["epe_input"] == pytest.approx(10 / 3)
    assert res["ratio"] == pytest.approx(2 / 3)
    assert res["images"] == 3
    assert set(res["groups"]) == {2, 7}
    assert res["groups"][2] == {"epe": 1.0, "epe_input": 3.0, "ratio": 1.0, "images": 1}
    assert res["groups"][7]["epe"] == pytest.approx(3.0)
    assert res["groups"][7]["ratio"] == pytest.approx(0.5)
    m.reset()
    assert math.isnan(m.compute()["epe"])
    with pytest.raises(ValueError, match=r"group ids must lie in \[0, 10\)"):
        m.update(pred, gt, mask, torch.tensor([1, 2, 10]))
