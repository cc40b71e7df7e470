"""src.geometry.orientation against SciPy's rotations (float64)."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.spatial.transform import Rotation

from src.geometry.orientation import (
    orientations_at,
    relative_rotations,
    sample_orientations,
)


def _samples(seed: int = 0, m: int = 40):
    rng = np.random.default_rng(seed)
    t = np.cumsum(rng.uniform(0.004, 0.006, m))
    gyro = rng.normal(0, 1.5, (m, 3))
    return t, gyro


def _scipy_orientation(t: np.ndarray, gyro: np.ndarray, query: float) -> np.ndarray:
    """Q(query) by composing SciPy rotations interval by interval (trapezoidal rates)."""
    q = Rotation.identity()
    for k in range(len(t) - 1):
        rate = 0.5 * (gyro[k] + gyro[k + 1])
        if query <= t[k + 1] or k == len(t) - 2:
            return (q * Rotation.from_rotvec(rate * (query - t[k]))).as_matrix()
        q = q * Rotation.from_rotvec(rate * (t[k + 1] - t[k]))
    raise AssertionError("unreachable")


def test_orientations_match_scipy_composition():
    t, gyro = _samples()
    queries = np.array([t[0], t[3] + 0.001, t[17], t[25] + 0.0042, t[-1] - 1e-4])
    got = orientations_at(torch.from_numpy(queries), torch.from_numpy(t), torch.from_numpy(gyro))
    for i, tq in enumerate(queries):
        np.testing.assert_allclose(got[i].numpy(), _scipy_orientation(t, gyro, tq), atol=1e-12)


def test_sample_orientations_start_at_identity_and_are_rotations():
    t, gyro = _samples(1)
    q = sample_orientations(torch.from_numpy(t), torch.from_numpy(gyro)).numpy()
    np.testing.assert_allclose(q[0], np.eye(3), atol=0)
    np.testing.assert_allclose(q @ q.transpose(0, 2, 1), np.broadcast_to(np.eye(3), q.shape),
                               atol=1e-12)  # fmt: skip
    np.testing.assert_allclose(np.linalg.det(q), 1.0, atol=1e-12)


def test_constant_rate_gives_the_exponential():
    t = np.linspace(0.0, 0.2, 21)
    w = np.array([0.3, -1.1, 0.7])
    gyro = np.tile(w, (len(t), 1))
    ta, tb = np.array([0.013, 0.05]), np.array([0.171, 0.052])
    rel = relative_rotations(
        torch.from_numpy(ta), torch.from_numpy(tb), torch.from_numpy(t), torch.from_numpy(gyro)
    ).numpy()
    for i in range(2):
        np.testing.assert_allclose(rel[i], Rotation.from_rotvec(w * (tb[i] - ta[i])).as_matrix(),
                                   atol=1e-12)  # fmt: skip


def test_relative_rotation_maps_rays_between_instants():
    t, gyro = _samples(2)
    T, G = torch.from_numpy(t), torch.from_numpy(gyro)
    ta, tb = torch.tensor([t[5] + 0.002]), torch.tensor([t[30] - 0.001])
    rel = relative_rotations(ta, tb, T, G)[0]
    qa, qb = orientations_at(ta, T, G)[0], orientations_at(tb, T, G)[0]
    np.testing.assert_allclose(rel.numpy(), (qa.T @ qb).numpy(), atol=1e-14)


def test_bad_inputs_are_refused():
    t, gyro = _samples()
    with pytest.raises(ValueError, match="strictly increasing"):
        sample_orientations(torch.from_numpy(t[::-1].copy()), torch.from_numpy(gyro))
    with pytest.raises(ValueError, match="one shape"):
        relative_rotations(torch.zeros(2), torch.zeros(3), torch.from_numpy(t),
                           torch.from_numpy(gyro))  # fmt: skip
