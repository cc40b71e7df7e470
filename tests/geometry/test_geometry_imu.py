"""Gyro integration over the rows (src/geometry/imu.py) against SciPy, in float64."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.geometry.imu import gyro_row_rotation_matrices, gyro_row_rotations, prefix_matmul


def scipy_integration(gyro: np.ndarray, dt: float) -> np.ndarray:
    """``(R, 3)`` rates -> ``(R, 3, 3)``: sequential right products of the trapezoidal steps."""
    out = [np.eye(3)]
    for i in range(1, len(gyro)):
        step = Rotation.from_rotvec(0.5 * (gyro[i - 1] + gyro[i]) * dt).as_matrix()
        out.append(out[-1] @ step)
    return np.stack(out)


def test_matches_scipy_on_a_varying_rate():
    rng = np.random.default_rng(0)
    rows, dt = 37, 1.2e-4
    t = np.arange(rows)[:, None] * dt
    gyro = 2.0 * np.sin(40.0 * t + rng.uniform(0, 6, 3)) + rng.normal(0, 0.1, (rows, 3))
    got = gyro_row_rotation_matrices(torch.from_numpy(gyro[None]), dt)[0].numpy()
    np.testing.assert_allclose(got, scipy_integration(gyro, dt), atol=1e-14)
    aa = gyro_row_rotations(torch.from_numpy(gyro[None]), dt)[0].numpy()
    np.testing.assert_allclose(aa, Rotation.from_matrix(got).as_rotvec(), atol=1e-13)
    assert np.all(aa[0] == 0.0)


def test_constant_rate_is_exact_and_row_delay_per_image():
    w = torch.tensor([[0.3, -1.7, 2.2], [0.0, 0.0, 0.9]], dtype=torch.float64)
    rows = 20
    dt = torch.tensor([1e-4, 3e-4], dtype=torch.float64)
    aa = gyro_row_rotations(w[:, None].expand(2, rows, 3), dt)
    expected = w[:, None] * (
        torch.arange(rows, dtype=torch.float64)[None, :, None] * dt[:, None, None]
    )
    torch.testing.assert_close(aa, expected, atol=1e-14, rtol=0)


def test_prefix_matmul_equals_the_sequential_product():
    mats = torch.randn(3, 11, 4, 4, dtype=torch.float64)
    seq = [mats[:, 0]]
    for i in range(1, 11):
        seq.append(seq[-1] @ mats[:, i])
    torch.testing.assert_close(prefix_matmul(mats), torch.stack(seq, 1), atol=1e-10, rtol=1e-10)


def test_gradient_in_the_gyro():
    gyro = torch.randn(1, 6, 3, dtype=torch.float64, requires_grad=True)
    assert torch.autograd.gradcheck(lambda g: gyro_row_rotation_matrices(g, 0.01), (gyro,))


def test_bad_input_is_named():
    with pytest.raises(ValueError, match=r"gyro must have shape \(B, R, 3\)"):
        gyro_row_rotations(torch.zeros(4, 3), 1e-4)
    with pytest.raises(ValueError, match="non-finite"):
        gyro_row_rotations(torch.full((1, 4, 3), float("nan")), 1e-4)
    with pytest.raises(ValueError, match="row_delay_s must be a nonzero finite"):
        gyro_row_rotations(torch.zeros(2, 4, 3), torch.tensor([1e-4, 0.0]))
    with pytest.raises(ValueError, match="row_delay_s must be a nonzero finite"):
        gyro_row_rotations(torch.zeros(1, 4, 3), float("inf"))


def test_a_negative_row_dt_integrates_backwards_in_time():
    """Bottom-to-top: row v is read v |dt| before row 0; its rotation relative to row 0 is the
    inverse of the forward integration from row v's time to row 0's (the rows reversed)."""
    g = torch.randn(2, 7, 3, dtype=torch.float64)
    back = gyro_row_rotation_matrices(g, -1e-3)
    fwd = gyro_row_rotation_matrices(g.flip(1), 1e-3)  # from the last row (read first) onwards
    # back[v] relates row v to row 0, fwd[k] row H-1-k to row H-1 (the first read):
    # back[v] = fwd[H-1]^T fwd[H-1-v]
    h = g.shape[1]
    for v in range(h):
        want = fwd[:, h - 1].transpose(-1, -2) @ fwd[:, h - 1 - v]
        torch.testing.assert_close(back[:, v], want, atol=1e-12, rtol=0)
