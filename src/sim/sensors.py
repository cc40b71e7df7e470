"""Sensor models of the simulated rig: IMU (gyroscope + accelerometer) and motion capture.

Conventions
- IMU readings are in the IMU frame: ``gyro = diag(1 + s) M omega + b_g + n_g`` (rad/s; scale
  error ``s`` and misalignment ``M`` are identity by default, see ``ImuConfig``),
  ``acc = R^T (a - g) + b_a + n_a`` (m/s^2, specific force, gravity ``(0, 0, -9.81)``).
- IMU stamps are in the IMU clock: the sample stamped ``ns`` was taken at camera (and mocap) time
  ``ns - time_offset_s`` (Kalibr's ``t_imu = t_cam + timeshift_cam_imu``).
- Motion capture records ``T_world_imu`` (position, quaternion scalar first) with small noise:
  ``p + n_p`` and ``R exp(n_r)`` (rotation noise in the body frame).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import torch

from src.geometry import axis_angle_to_matrix, matrix_to_quaternion_wxyz
from src.sim.config import ImuConfig, MocapConfig
from src.sim.trajectory import SinusoidTrajectory

__all__ = ["ImuData", "MocapData", "sample_times", "simulate_imu", "simulate_mocap"]


def sample_times(start_ns: int, end_ns: int, rate_hz: float) -> np.ndarray:
    """``(M,)`` int64 times ``start + round(j * 1e9 / rate)`` for all ``j`` with time <= end."""
    step = 1e9 / rate_hz
    n = math.floor((end_ns - start_ns) / step) + 1
    return start_ns + np.round(np.arange(n) * step).astype(np.int64)


@dataclass(frozen=True)
class ImuData:
    """IMU samples with their true biases: ``ns (M,)`` int64, the others ``(M, 3)`` float64."""

    ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray
    bias_gyro: np.ndarray
    bias_acc: np.ndarray


@dataclass(frozen=True)
class MocapData:
    """Mocap samples: ``ns (K,)`` int64, ``t (K, 3)``, ``q_wxyz (K, 4)`` float64."""

    ns: np.ndarray
    t: np.ndarray
    q_wxyz: np.ndarray


def simulate_imu(
    traj: SinusoidTrajectory, ns: np.ndarray, cfg: ImuConfig, rng: np.random.Generator
) -> ImuData:
    """IMU readings stamped ``ns`` (int64, IMU clock) with white noise, a drifting bias and the
    calibration errors of ``cfg`` (see module doc)."""
    tau = torch.from_numpy((ns - traj.t0_ns).astype(np.float64) * 1e-9 - cfg.time_offset_s)
    omega = traj.angular_velocity(tau).numpy()
    mis = axis_angle_to_matrix(torch.tensor(cfg.gyro_misalignment_rad, dtype=torch.float64))
    omega = (omega @ mis.numpy().T) * (1.0 + np.asarray(cfg.gyro_scale_error, dtype=np.float64))
    force = traj.specific_force(tau).numpy()
    m = ns.shape[0]
    dt = 1.0 / cfg.rate_hz

    def bias(init_std: float, rw: float) -> np.ndarray:
        b0 = rng.normal(0.0, 1.0, size=3) * init_std
        steps = rng.normal(0.0, 1.0, size=(m, 3)) * (rw * math.sqrt(dt))
        steps[0] = 0.0
        return b0 + np.cumsum(steps, axis=0)

    b_g = bias(cfg.gyro_bias_init_std, cfg.gyro_bias_rw)
    b_a = bias(cfg.acc_bias_init_std, cfg.acc_bias_rw)
    n_g = rng.normal(0.0, 1.0, size=(m, 3)) * (cfg.gyro_noise_density * math.sqrt(cfg.rate_hz))
    n_a = rng.normal(0.0, 1.0, size=(m, 3)) * (cfg.acc_noise_density * math.sqrt(cfg.rate_hz))
    return ImuData(ns, omega + b_g + n_g, force + b_a + n_a, b_g, b_a)


def simulate_mocap(
    traj: SinusoidTrajectory, ns: np.ndarray, cfg: MocapConfig, rng: np.random.Generator
) -> MocapData:
    """Noisy ``T_world_imu`` samples at ``ns`` (int64)."""
    tau = torch.from_numpy((ns - traj.t0_ns).astype(np.float64) * 1e-9)
    k = ns.shape[0]
    pos = traj.position(tau).numpy() + rng.normal(0.0, 1.0, size=(k, 3)) * cfg.pos_noise_std
    noise = torch.from_numpy(rng.normal(0.0, 1.0, size=(k, 3)) * cfg.rot_noise_std)
    rot = traj.rotation(tau) @ axis_angle_to_matrix(noise)
    q = matrix_to_quaternion_wxyz(rot).numpy()
    return MocapData(ns, pos, q)
