"""ImuWindowPoseNet against independent references: SciPy's rotations and cumulative trapezoid
(float64), and the gyro-integration reference for the rotation part."""

from __future__ import annotations

import numpy as np
import pytest
import torch
from scipy.integrate import cumulative_trapezoid
from scipy.spatial.transform import Rotation

from src.data.imu_window import window_offsets
from src.formats.processed import POSE_SCALE
from src.geometry.imu import gyro_row_rotations
from src.models.components.imu_window_posenet import ImuWindowPoseNet
from src.utils.errors import UserError

G = 9.81
H = 32


def _net(**kw) -> ImuWindowPoseNet:
    return ImuWindowPoseNet(past_s=0.5, future_s=0.5, rate_hz=200.0, knots=11, **kw).double()


def _window(offsets: np.ndarray, omega: np.ndarray, acc_s0: np.ndarray, g0: np.ndarray):
    """An IMU window of a constant body rate ``omega`` with the acceleration ``acc_s0(s)`` (in the
    s = 0 frame) and gravity ``g0`` (s = 0 frame): the body-frame specific force
    ``R(s)^T (a - g)`` with ``R(s) = exp(omega s)`` (SciPy)."""
    rot = Rotation.from_rotvec(np.outer(offsets, omega))  # body at s -> frame at s = 0
    force = rot.inv().apply(acc_s0 - g0)
    win = np.zeros((1, len(offsets), 7))
    win[0, :, :3] = omega
    win[0, :, 3:6] = force
    win[0, :, 6] = 1.0
    return torch.from_numpy(win)


def test_velocity_is_the_weighted_dead_reckoning_of_the_window():
    """With a zero-mean acceleration over whole periods and a rotating body, the net's velocity
    equals the weights applied to SciPy's cumulative trapezoid of the acceleration (s = 0 frame),
    sampled at the knots; gravity is removed exactly."""
    offsets = window_offsets(0.5, 0.5, 200.0)
    omega = np.array([0.4, -1.1, 0.3])
    w = 2 * np.pi * 2.0  # 2 Hz: whole periods over the 1 s window
    amp = np.array([0.8, -0.5, 0.3])
    acc = np.sin(w * offsets)[:, None] * amp
    g0 = np.array([0.5, 9.7, 1.3])
    g0 = g0 / np.linalg.norm(g0) * G
    net = _net(lever_arm=False)
    with torch.no_grad():
        net.weights.copy_(torch.linspace(-0.3, 0.2, 11, dtype=torch.float64))
    imu = torch.zeros(1, H, 6, dtype=torch.float64)
    imu[..., :3] = torch.from_numpy(omega)
    v = net.velocity(imu, _window(offsets, omega, acc, g0)).detach().numpy()[0]
    u = cumulative_trapezoid(acc, offsets, axis=0, initial=0.0)
    u -= u[np.argmin(np.abs(offsets))]
    knots = np.linspace(offsets[0], offsets[-1], 11)
    u_k = np.stack([np.interp(knots, offsets, u[:, c]) for c in range(3)], -1)
    expected = net.weights.detach().numpy() @ u_k
    np.testing.assert_allclose(v, expected, atol=2e-5)
    # the prior at the start (weights -1/knots) is minus the mean dead-reckoned velocity
    prior = _net(lever_arm=False)
    v0 = prior.velocity(imu, _window(offsets, omega, acc, g0)).detach().numpy()[0]
    np.testing.assert_allclose(v0, -u_k.mean(0), atol=2e-5)


def test_lever_arm_adds_omega_cross_r():
    offsets = window_offsets(0.5, 0.5, 200.0)
    omega = np.array([0.0, 1.5, -0.5])
    g0 = np.array([0.0, G, 0.0])
    win = _window(offsets, omega, np.zeros((len(offsets), 3)), g0)
    imu = torch.zeros(1, H, 6, dtype=torch.float64)
    imu[..., :3] = torch.from_numpy(omega)
    net = _net(lever_arm=True)
    r = np.array([0.05, -0.01, 0.04])
    with torch.no_grad():
        net.lever.copy_(torch.from_numpy(r))
    v = net.velocity(imu, win).detach().numpy()[0]
    np.testing.assert_allclose(v, np.cross(omega, r), atol=1e-6)


def test_rows_rotation_is_gyro_integration_and_translation_is_velocity_times_row_time():
    torch.manual_seed(0)
    offsets = window_offsets(0.5, 0.5, 200.0)
    net = _net()
    with torch.no_grad():
        net.weights.normal_()
        net.lever.normal_(std=0.05)
    gyro = torch.randn(2, H, 3, dtype=torch.float64)
    imu = torch.cat([gyro, torch.randn(2, H, 3, dtype=torch.float64)], -1)
    win = torch.cat([_window(offsets, np.array([0.1, 0.2, 0.3]), np.zeros((len(offsets), 3)),
                             np.array([0.0, G, 0.0]))] * 2)  # fmt: skip
    win[1, :, 3:6] += 0.3  # another frame, another velocity
    dt = torch.tensor([2.4e-4, 2.0e-4], dtype=torch.float64)
    out = net(torch.zeros(2, 1, H, 40, dtype=torch.float64), imu, dt, win) / POSE_SCALE
    torch.testing.assert_close(out[..., 3:], gyro_row_rotations(gyro, dt), rtol=0, atol=1e-15)
    v = net.velocity(imu, win)
    tau = torch.arange(H, dtype=torch.float64)[None, :, None] * dt[:, None, None]
    torch.testing.assert_close(out[..., :3], v[:, None] * tau)
    assert not torch.allclose(v[0], v[1])
    out.sum().backward()  # differentiable in the learned weights and lever arm
    assert net.weights.grad is not None and net.weights.grad.abs().sum() > 0
    assert net.lever.grad is not None and net.lever.grad.abs().sum() > 0


def test_causal_window_integrates_backwards_only():
    """A window that ends at s = 0: its orientation before s = 0 is exp(omega s) (SciPy)."""
    net = ImuWindowPoseNet(past_s=0.25, future_s=0.0, rate_hz=200.0).double()
    offsets = window_offsets(0.25, 0.0, 200.0)
    assert offsets[-1] == 0.0 and net.zero == len(offsets) - 1
    omega = np.array([0.7, -0.2, 1.9])
    gyro = torch.from_numpy(np.tile(omega, (1, len(offsets), 1)))
    rot = net._window_orientation(gyro)[0].numpy()
    expected = Rotation.from_rotvec(np.outer(offsets, omega)).as_matrix()
    np.testing.assert_allclose(rot, expected, atol=1e-9)


def test_bad_inputs_are_refused_with_what_to_set():
    net = _net()
    image, imu = torch.zeros(1, 1, H, 40), torch.zeros(1, H, 6)
    with pytest.raises(UserError, match=r"data.imu_window=\.\.\..*src.correct"):
        net(image, imu, 1e-4, None)
    with pytest.raises(UserError, match="needs row_delay_s and the IMU window"):
        net(image, imu)  # as a network without extra inputs is called
    with pytest.raises(
        UserError, match=r"imu_window must have shape \(1, 201, 7\).*match model.net"
    ):
        net(image, imu, 1e-4, torch.zeros(1, 101, 7))
    with pytest.raises(ValueError, match=r"imu must have shape \(1, 32, 6\)"):
        net(image, torch.zeros(1, H, 3), 1e-4, torch.zeros(1, 201, 7))
    win = torch.zeros(1, 201, 7)
    win[..., 6] = 1.0
    win[0, 100, 6] = 0.0  # no IMU at the first row's time
    with pytest.raises(UserError, match="no IMU at the frame's first row"):
        net(image, imu, 1e-4, win)
    with pytest.raises(UserError, match="at least 3 samples"):
        ImuWindowPoseNet(past_s=0.0, future_s=0.0)
