"""RsPoseNet: row-wise poses of a rolling-shutter image from the image and the row IMU.

ResNet body (stride 32) -> five PoseConv blocks (rows doubled, columns halved each: H/32 * 2^5 = H
rows, one column) -> 1x1 conv + tanh (the image-only pose of each row) -> concatenated with each
row's IMU vector -> two stacked LSTMs with 6 units over the rows -> one 6-vector per row.

With ``gyro_prior=True`` (default off: the paper's model) each row's rotation is the gyroscope
integrated from row 0 (:func:`src.geometry.imu.gyro_row_rotation_matrices`, the same integration as
the evaluation's gyro reference) composed with a learned residual rotation, ``R_v = R_gyro,v
exp(r_v)``; the translation stays learned. The residual head (a 6x6 linear layer after the LSTMs)
starts at zero, so an untrained model predicts exactly the gyro reference's row poses.

Conventions: the output is the row pose scaled by 10 (``10 * (tx, ty, tz, rx, ry, rz)``, the
paper's scaling that keeps poses inside tanh's range); divide by 10 for metres / radians. Row pose
``T_v`` maps a point from the camera frame at row v's time into the frame at row 0's time.
"""

from __future__ import annotations

import itertools

import torch
from torch import nn

from src.formats.processed import POSE_SCALE, SENSOR_CHANNELS, check_sensors
from src.geometry import axis_angle_to_matrix, matrix_to_axis_angle
from src.geometry.imu import gyro_row_rotation_matrices
from src.models.components.backbone import ResNetBackbone
from src.models.spec import recorded_init
from src.utils.errors import UserError

__all__ = ["PoseConv", "RsPoseNet", "check_image"]


def check_image(fn: str, image: torch.Tensor, multiple: int) -> tuple[int, int]:
    """Check ``image (B, 1, H, W)`` with H, W divisible by ``multiple``; return (H, W)."""
    if image.ndim != 4 or image.shape[1] != 1:
        raise ValueError(f"{fn}: image must have shape (B, 1, H, W), got {tuple(image.shape)}")
    h, w = image.shape[-2:]
    if h % multiple or w % multiple:
        raise ValueError(
            f"{fn}: image height and width must be divisible by {multiple}, got {h}x{w}"
        )
    return h, w


class PoseConv(nn.Module):
    """Conv 3x3 stride (1, 2) + ReLU (columns halved), transposed conv 3x3 stride (2, 1) (rows
    doubled), batch norm, ReLU. ``(B, C_in, h, w) -> (B, C_out, 2h, ceil(w/2))``."""

    def __init__(self, in_channels: int, out_channels: int) -> None:
        super().__init__()
        self.conv = nn.Conv2d(in_channels, out_channels, 3, stride=(1, 2), padding=1)
        self.deconv = nn.ConvTranspose2d(
            out_channels,
            out_channels,
            3,
            stride=(2, 1),
            padding=1,
            output_padding=(1, 0),
            bias=False,
        )
        self.bn = nn.BatchNorm2d(out_channels)
        self.relu = nn.ReLU(inplace=True)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        return self.relu(self.bn(self.deconv(self.relu(self.conv(x)))))


@recorded_init
class RsPoseNet(nn.Module):
    """Row-wise RS poses from one image and its row IMU.

    Args:
        backbone: ``"resnet34"`` (paper) or ``"resnet18"`` (quick runs).
        backbone_weights: see :class:`ResNetBackbone` (local file, ``"imagenet"`` or ``None``).
        sensors: IMU input: ``"none"`` (no IMU input at all), ``"acc"``, ``"gyr"`` or ``"full"``.
        filters: filters of the five PoseConv blocks.
        lstm_layers: stacked LSTMs (6 units each).
        gyro_scale, acc_scale: fixed factors applied to the IMU before the LSTM (rad/s and m/s^2
            are fed as ``gyro_scale * g`` and ``acc_scale * a``; the default 1/9.81 puts gravity at
            about 1 so that it does not saturate the LSTM gates).
        lstm_forget_bias: initial forget-gate bias of the LSTMs (the other biases start at 0).
            1.0 is Keras' ``unit_forget_bias`` (the authors' Keras implementation); a larger
            value starts the LSTMs closer to integrators over the rows (faster short trainings).
        lstm_init_scale: factor on the LSTMs' initial weights (PyTorch's uniform init). The
            target pose changes by ~1e-3 per row, so small initial weights (e.g. 0.03) start the
            row-wise integration near zero instead of spending the first hundreds of steps
            shrinking it; 1.0 = PyTorch's default.
        gyro_prior: rotation = integrated gyroscope composed with a learned residual (module
            docstring); needs the gyroscope (``sensors`` "gyr" or "full") and ``row_delay_s``.

    Forward: ``image (B, 1, H, W)`` float in [0, 1] with H, W divisible by 32, ``imu (B, H, C)``
    with C the sensors' channel count (ignored, and may be None, for ``sensors="none"``) and, for
    the gyro prior, ``row_delay_s (B,)`` seconds between rows -> ``(B, H, 6)`` row poses scaled by
    :data:`src.formats.processed.POSE_SCALE`.
    """

    def __init__(
        self,
        backbone: str = "resnet34",
        backbone_weights: str | None = "imagenet",
        sensors: str = "full",
        filters: tuple[int, ...] = (512, 256, 128, 64, 32),
        lstm_layers: int = 2,
        gyro_scale: float = 1.0,
        acc_scale: float = 1.0 / 9.81,
        lstm_forget_bias: float = 1.0,
        lstm_init_scale: float = 1.0,
        gyro_prior: bool = False,
    ) -> None:
        super().__init__()
        check_sensors(sensors)
        if gyro_prior and sensors not in ("gyr", "full"):
            raise UserError(
                f"gyro_prior=True integrates the gyroscope: it needs sensors 'gyr' or 'full', "
                f"got sensors={sensors!r}"
            )
        if len(filters) != 5:
            raise ValueError(
                f"filters must list the five PoseConv blocks' widths, got {list(filters)}"
            )
        self.sensors = sensors
        self.gyro_prior = bool(gyro_prior)
        self.imu_channels = len(SENSOR_CHANNELS[sensors])
        self.backbone = ResNetBackbone(backbone, backbone_weights)
        widths = [ResNetBackbone.out_channels, *filters]
        self.pose_convs = nn.Sequential(*(PoseConv(a, b) for a, b in itertools.pairwise(widths)))
        self.head = nn.Conv2d(filters[-1], 6, 1)
        self.lstm = nn.LSTM(6 + self.imu_channels, 6, num_layers=lstm_layers, batch_first=True)
        with torch.no_grad():  # gate order (input, forget, cell, output); bias = b_ih + b_hh
            for name, param in self.lstm.named_parameters():
                if name.startswith("weight"):
                    param.mul_(lstm_init_scale)
                else:
                    param.zero_()
                    if name.startswith("bias_ih"):
                        param[6:12] = lstm_forget_bias
        # the gyro prior's residual head: zero at the start, so the untrained model is the prior
        self.residual_head = nn.Linear(6, 6) if self.gyro_prior else None
        if self.residual_head is not None:
            nn.init.zeros_(self.residual_head.weight)
            nn.init.zeros_(self.residual_head.bias)
        scale = [gyro_scale if c < 3 else acc_scale for c in SENSOR_CHANNELS[sensors]]
        self.register_buffer(
            "imu_scale", torch.tensor(scale, dtype=torch.float32), persistent=False
        )

    def image_poses(self, image: torch.Tensor) -> torch.Tensor:
        """The image-only pose of each row (tanh range): ``(B, 1, H, W) -> (B, H, 6)``."""
        check_image("RsPoseNet", image, 32)
        x = self.pose_convs(self.backbone(image))
        x = torch.tanh(self.head(x)).mean(dim=3)  # one column after five blocks (a no-op mean)
        return x.transpose(1, 2)

    def forward(
        self,
        image: torch.Tensor,
        imu: torch.Tensor | None = None,
        row_delay_s: torch.Tensor | float | None = None,
    ) -> torch.Tensor:
        """``(B, 1, H, W)``, ``(B, H, C)``, ``(B,)`` -> ``(B, H, 6)`` row poses scaled by 10."""
        poses = self.image_poses(image)
        if self.imu_channels:
            if (
                imu is None
                or imu.ndim != 3
                or imu.shape[0] != poses.shape[0]
                or imu.shape[1:] != (poses.shape[1], self.imu_channels)
            ):
                got = None if imu is None else tuple(imu.shape)
                raise ValueError(
                    f"RsPoseNet(sensors={self.sensors!r}): imu must have shape "
                    f"{(poses.shape[0], poses.shape[1], self.imu_channels)}, got {got}"
                )
            poses = torch.cat([poses, imu.to(poses.dtype) * self.imu_scale], dim=-1)
        out, _ = self.lstm(poses)
        if self.residual_head is None:
            return out * POSE_SCALE
        if row_delay_s is None:
            raise ValueError(
                "RsPoseNet(gyro_prior=True): row_delay_s (seconds between rows) is needed"
            )
        res = self.residual_head(out)  # (B, H, 6) translation and residual rotation, scaled by 10
        gyro = imu[..., :3].to(res.dtype)  # the gyroscope channels come first (gyr and full)
        r_gyro = gyro_row_rotation_matrices(gyro, row_delay_s)
        rot = matrix_to_axis_angle(r_gyro @ axis_angle_to_matrix(res[..., 3:] / POSE_SCALE))
        return torch.cat([res[..., :3], rot * POSE_SCALE], dim=-1)
