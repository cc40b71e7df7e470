"""Correction of a known flow reproduces a known image: src.correction and the reference."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from src.correction.inverse_warp import correct_image
from src.evaluation.references import (
    fill_columns_loop,
    fill_columns_vectorised,
    reference_rectify,
    splat_inverse_flow,
)

H, W = 48, 64
A = 0.06  # horizontal shift per row (px): a rolling-shutter-like shear


def scene(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    return 128 + 60 * np.sin(u / 5.0) * np.cos(v / 7.0) + 30 * np.sin((u + v) / 11.0)


@pytest.fixture
def known_case():
    v, u = np.mgrid[0:H, 0:W].astype(np.float64)
    rs = np.clip(np.rint(scene(u, v)), 0, 255).astype(np.uint8)
    flow = np.zeros((H, W, 2), np.float32)
    flow[..., 0] = A * v  # RS pixel (u, v) lands at (u + A v, v) in GS
    flow[5, 7] = np.nan  # a few unknown flows
    flow[20, 30:33] = np.nan
    gs = scene(u - A * v, v)  # the known GS image
    inside = (u - A * v >= 1) & (u - A * v <= W - 2)
    return rs, flow, gs, inside


@pytest.mark.parametrize("method", ["reference", "ours"])
def test_correction_reproduces_known_image(known_case, method):
    rs, flow, gs, inside = known_case
    if method == "reference":
        out = reference_rectify(rs, flow)
    else:
        out = correct_image(torch.from_numpy(rs)[None], torch.from_numpy(flow)[None])[0].numpy()
    err = np.abs(out.astype(np.float64) - gs)[inside]
    assert err.max() < 2.0  # bilinear resampling of the 8-bit image
    assert err.mean() < 0.6
    identity = np.abs(rs.astype(np.float64) - gs)[inside].mean()
    assert identity > 5 * err.mean()  # the correction did something


def test_vectorised_column_fill_equals_loop(known_case):
    _, flow, _, _ = known_case
    rng = np.random.default_rng(0)
    flow = flow + rng.normal(0, 0.8, flow.shape).astype(np.float32)
    inv, known = splat_inverse_flow(flow)
    known[:, 3] = False  # an empty column -> 0
    assert 0.5 < known.mean() < 1.0  # there are holes to fill
    loop = fill_columns_loop(inv, known)
    np.testing.assert_allclose(fill_columns_vectorised(inv, known), loop, atol=1e-5)
    np.testing.assert_array_equal(loop[:, 3], 0.0)
    np.testing.assert_array_equal(loop[known], inv[known])
