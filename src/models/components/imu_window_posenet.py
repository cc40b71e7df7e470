"""ImuWindowPoseNet (not in the paper): gyro-integration rotation plus a translation learned from
the IMU around the frame.

Why (docs/results/error_budget.md): on the simulated handheld data nearly all of gyro
integration's error is the camera's translation during the readout, which it ignores; the gyro's
noise and bias cost almost nothing. The translation over a 30 ms readout is the camera's velocity
at the first row times the row's time, ``t_v = v0 tau_v`` (the acceleration term, ``a tau^2 / 2``,
is under a millimetre). The velocity is not in one readout's IMU, but the accelerometer around the
frame constrains it: this network dead-reckons the window's accelerometer and learns how to turn
that into ``v0``.

Per frame (all in the rectified cam1 frame at the first row's time, ``s = 0``):

1. Rotation of each row: the row gyroscope integrated from row 0
   (:func:`src.geometry.imu.gyro_row_rotation_matrices`, the gyro-integration reference's own
   integration; nothing learned).
2. Orientation at every window sample: the window's gyroscope integrated from ``s = 0`` forwards
   and backwards (same function); the window's specific force rotated into the ``s = 0`` frame.
3. Gravity: the rotated specific force averaged over the window's valid samples, scaled to
   ``gravity`` m/s^2 (motion accelerations average out over a second, gravity does not); removed.
4. Dead reckoning: the velocity change since ``s = 0``, ``u(s) = int_0^s a``, by the trapezoidal
   rule, sampled at ``knots`` evenly spaced times of the window (linear interpolation).
5. Velocity at the first row: ``v0 = sum_j w_j u(s_j) + omega x r``. The weights ``w`` (shared by
   the three axes) start at ``-1 / knots`` (the prior that the velocity averages to zero over the
   window: then ``v0 = -mean_s u(s)``) and are learned; ``omega x r`` is the lever arm (the camera
   centre lies ``r`` from the IMU; ``omega`` = the mean row gyroscope of the readout; ``r`` learned,
   starting at 0). With
   ``lever_arm="calibration"`` there is no learned ``r``: the window's specific force is the
   camera centre's (moved there by each recording's own ``T_cam_imu``), so the dead-reckoned
   velocity already is the camera's.
6. Row translation ``t_v = v0 * v * row_delay_s``.

Inputs: ``image`` (checked, not used: the image adds nothing that this model could learn here, see
docs/results/beyond_gyro.md), ``imu (B, H, 6)`` the row IMU (``sensors="full"``),
``row_delay_s (B,)`` and ``imu_window (B, K, 7)`` (:mod:`src.data.imu_window`;
``data.imu_window`` must have the same ``past_s``, ``future_s``, ``rate_hz``). Output:
``(B, H, 6)`` row poses scaled by :data:`src.formats.processed.POSE_SCALE` (``T_v``: row ``v`` ->
row 0, as RsPoseNet).
"""

from __future__ import annotations

import numpy as np
import torch
from torch import nn

from src.data.imu_window import window_offsets
from src.formats.processed import POSE_SCALE
from src.geometry.imu import gyro_row_rotation_matrices, gyro_row_rotations
from src.models.spec import recorded_init
from src.utils.errors import UserError

__all__ = ["ImuWindowPoseNet"]


def _interp_matrix(offsets: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """``(J, K)``: row ``j`` linearly interpolates a signal on ``offsets`` at ``knots[j]``."""
    eye = np.eye(len(offsets))
    return np.stack([np.interp(knots, offsets, eye[k]) for k in range(len(offsets))], axis=1)


@recorded_init
class ImuWindowPoseNet(nn.Module):
    """Gyro-integration rotation and an IMU-window velocity (module docstring).

    Args:
        past_s, future_s, rate_hz: the IMU window (:func:`src.data.imu_window.window_offsets`);
            ``future_s = 0`` uses only the IMU up to the frame (a causal, real-time variant).
        knots: times of the window at which the dead-reckoned velocity is weighted.
        lever_arm: ``True``: learn the camera centre's offset from the IMU (``omega x r``, one
            rig's); ``False``: none; ``"calibration"``: the window's specific force is already the
            camera centre's, moved there with each recording's own ``T_cam_imu``
            (``data.imu_window.lever_arm: true``, :func:`src.data.imu_window.window_samples`;
            ``src.correct`` does the same), so the network serves any rig.
        gravity: magnitude of gravity (m/s^2).
    """

    sensors = "full"
    batch_inputs = ("row_delay_s", "imu_window")

    def __init__(
        self,
        past_s: float = 0.5,
        future_s: float = 0.5,
        rate_hz: float = 200.0,
        knots: int = 24,
        lever_arm: bool | str = True,
        gravity: float = 9.81,
    ) -> None:
        super().__init__()
        if lever_arm not in (True, False, "calibration"):
            raise UserError(
                f"ImuWindowPoseNet: lever_arm must be true, false or calibration, got {lever_arm!r}"
            )
        offsets = window_offsets(past_s, future_s, rate_hz)
        if len(offsets) < 3:
            raise UserError(
                f"ImuWindowPoseNet: the IMU window needs at least 3 samples, got {len(offsets)} "
                f"(past_s={past_s}, future_s={future_s}, rate_hz={rate_hz})"
            )
        if int(knots) < 1:
            raise UserError(f"ImuWindowPoseNet: knots must be >= 1, got {knots}")
        self.zero = int(np.argmin(np.abs(offsets)))
        self.dt = 1.0 / float(rate_hz)
        self.gravity = float(gravity)
        knot_s = np.linspace(offsets[0], offsets[-1], int(knots))
        self.register_buffer(
            "interp", torch.from_numpy(_interp_matrix(offsets, knot_s)).float(), persistent=False
        )
        self.weights = nn.Parameter(torch.full((int(knots),), -1.0 / int(knots)))
        self.lever = nn.Parameter(torch.zeros(3)) if lever_arm is True else None

    @property
    def window_size(self) -> int:
        return int(self.interp.shape[1])

    def _window_orientation(self, gyro: torch.Tensor) -> torch.Tensor:
        """``(B, K, 3)`` window gyroscope -> ``(B, K, 3, 3)`` orientation at each sample relative
        to the sample at ``s = 0`` (integrated forwards after it, backwards before it)."""
        p = self.zero
        if p == gyro.shape[1] - 1:  # a causal window ends at s = 0 (and an empty integration
            # does not export to ONNX): the orientation at s = 0 itself
            eye = torch.eye(3, dtype=gyro.dtype, device=gyro.device)
            fwd = eye.expand(gyro.shape[0], 1, 3, 3)
        else:
            fwd = gyro_row_rotation_matrices(gyro[:, p:], self.dt)  # s_p .. s_K-1
        if p == 0:
            return fwd
        # backwards in time: the rate reversed and negated, integrated from s_p down to s_0
        bwd = gyro_row_rotation_matrices(-gyro[:, : p + 1].flip(1), self.dt).flip(1)
        return torch.cat([bwd[:, :p], fwd], dim=1)

    def velocity(self, imu: torch.Tensor, imu_window: torch.Tensor) -> torch.Tensor:
        """The camera velocity at the first row in its own frame (m/s): ``(B, 3)``."""
        gyro, acc, valid = imu_window[..., :3], imu_window[..., 3:6], imu_window[..., 6:7] > 0.5
        if not bool(valid[:, self.zero].all()):
            raise UserError(
                "ImuWindowPoseNet: a frame's IMU window has no IMU at the frame's first row"
            )
        rot = self._window_orientation(gyro)
        force = (rot @ acc[..., None])[..., 0]  # specific force in the s = 0 frame
        w = valid.to(force.dtype)
        mean = (force * w).sum(1) / w.sum(1).clamp(min=1.0)
        g = -self.gravity * mean / mean.norm(dim=-1, keepdim=True).clamp(min=1e-6)
        a = (force + g[:, None]) * w
        inc = 0.5 * (a[:, 1:] + a[:, :-1]) * self.dt
        cum = torch.cat([torch.zeros_like(inc[:, :1]), inc.cumsum(1)], dim=1)
        u = cum - cum[:, self.zero : self.zero + 1]  # velocity change since s = 0
        v = torch.einsum("j,jk,bkc->bc", self.weights, self.interp.to(u.dtype), u)
        if self.lever is not None:
            omega = imu[..., :3].mean(1)
            v = v + torch.linalg.cross(omega, self.lever.to(v.dtype).expand_as(omega), dim=-1)
        return v

    def forward(
        self,
        image: torch.Tensor,
        imu: torch.Tensor,
        row_delay_s: torch.Tensor | float | None = None,
        imu_window: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """``(B, 1, H, W)``, ``(B, H, 6)``, ``(B,)``, ``(B, K, 7)`` -> ``(B, H, 6)`` row poses
        scaled by 10."""
        if image.ndim != 4 or image.shape[1] != 1:
            raise ValueError(
                f"ImuWindowPoseNet: image must have shape (B, 1, H, W), got {tuple(image.shape)}"
            )
        b, h = image.shape[0], image.shape[2]
        if imu is None or imu.shape != (b, h, 6):
            got = None if imu is None else tuple(imu.shape)
            raise ValueError(f"ImuWindowPoseNet: imu must have shape {(b, h, 6)}, got {got}")
        if imu_window is None or row_delay_s is None:
            raise UserError(
                "ImuWindowPoseNet needs row_delay_s and the IMU window around each frame "
                "(data.imu_window=... in training; src.correct, src.eval, src.export and "
                "src.report serve it from the recording's IMU)"
            )
        if imu_window.shape != (b, self.window_size, 7):
            raise UserError(
                f"ImuWindowPoseNet: imu_window must have shape {(b, self.window_size, 7)} (the "
                f"network's past_s / future_s / rate_hz), got {tuple(imu_window.shape)}: "
                "data.imu_window must match model.net"
            )
        dtype = imu.dtype if imu.is_floating_point() else torch.float32
        imu, win = imu.to(dtype), imu_window.to(dtype)
        dt = torch.as_tensor(row_delay_s, dtype=dtype, device=imu.device)
        dt = dt.expand(b) if dt.ndim == 0 else dt
        rot = gyro_row_rotations(imu[..., :3], dt)  # the gyro-integration reference's rows
        tau = torch.arange(h, dtype=dtype, device=imu.device)[None, :] * dt[:, None]  # (B, H)
        trans = self.velocity(imu, win)[:, None, :] * tau[..., None]
        return torch.cat([trans, rot], dim=-1) * POSE_SCALE
