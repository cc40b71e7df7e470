"""The fast network variant (not in the paper): small networks for real-time correction on a CPU.

Two networks with the interfaces of RsDepthNet and RsPoseNet, so that training, checkpoints,
export and ``python -m src.correct method=network`` take them unchanged:

- :class:`FastRsPoseNet`: the gyro prior with a constant-velocity residual. Each row's rotation is
  the integrated gyroscope (:func:`src.geometry.imu.gyro_row_rotation_matrices`, the integration
  of RsPoseNet's gyro prior and of the gyro reference) composed with a residual rotation that
  grows linearly over the readout, ``R_v = R_gyro,v exp(tau_v w)``, and the translation grows
  linearly too, ``t_v = tau_v t`` (``tau_v = v / (H - 1)``, the readout fraction of row ``v``). The
  six numbers ``(t, w)`` of a frame come from a small strided CNN on the image average-pooled
  ``pool`` times (five 3x3 stride-2 conv + batch norm + ReLU stages, ``width`` .. ``8 width``
  channels, global average pooling) and the row IMU's
  mean and end-to-end change, through a two-layer MLP whose last layer starts at zero: the
  untrained network is exactly the gyro reference. Instead of RsPoseNet's ResNet body, five
  PoseConv blocks and two LSTMs over the rows (per-row freedom the gyroscope already fixes),
  a rolling-shutter readout of ~30 ms gets a constant-velocity residual (SMARSC's motion model,
  on top of the measured rotation).
- :class:`FastDepthNet`: a small U-Net (five 3x3 stride-2 stages of ``width`` .. ``8 width``
  channels, a decoder of three levels with bilinear upsampling and skip connections, a softplus
  depth at a quarter of the resolution, upsampled), in place of the DispNet-style RsDepthNet
  (about 1 % of its operations).

Both take images of any size divisible by 32 (``FastDepthNet`` pads others). Output conventions
are RsPoseNet's and RsDepthNet's: row poses scaled by :data:`src.formats.processed.POSE_SCALE`,
depth in metres.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from src.formats.processed import POSE_SCALE, SENSOR_CHANNELS, check_sensors
from src.geometry import axis_angle_to_matrix, matrix_to_axis_angle
from src.geometry.imu import gyro_row_rotation_matrices
from src.models.components.rsposenet import check_image
from src.models.spec import recorded_init
from src.utils.errors import UserError

__all__ = ["FastDepthNet", "FastRsPoseNet", "metric_depth"]

# images in [0, 1] are centred and scaled before the first convolution
_MEAN, _STD = 0.45, 0.25


def _stage(cin: int, cout: int, stride: int = 2) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=1, bias=False),
        nn.BatchNorm2d(cout),
        nn.ReLU(inplace=True),
    )


def _widths(width: int) -> list[int]:
    return [width, 2 * width, 4 * width, 4 * width, 8 * width]


class _Encoder(nn.Module):
    """Five 3x3 stride-2 stages: ``(B, 1, H, W) -> [(B, c_i, H / 2^i, W / 2^i)]``, i = 1..5."""

    def __init__(self, width: int) -> None:
        super().__init__()
        widths = _widths(width)
        self.stages = nn.ModuleList(
            _stage(a, b) for a, b in zip([1, *widths[:-1]], widths, strict=True)
        )

    def forward(self, image: torch.Tensor) -> list[torch.Tensor]:
        x = (image - _MEAN) / _STD
        feats = []
        for stage in self.stages:
            x = stage(x)
            feats.append(x)
        return feats


@recorded_init
class FastRsPoseNet(nn.Module):
    """Row poses from the gyro prior and a per-frame constant-velocity residual (module
    docstring).

    Args:
        sensors: IMU input, ``"gyr"`` or ``"full"`` (the gyro prior needs the gyroscope).
        width: channels of the first conv stage (the others 2, 4, 4, 8 times it).
        hidden: width of the MLP.
        pool: the image is average-pooled by this factor before the CNN (the residual needs
            global features only).
        gyro_scale, acc_scale: factors on the IMU statistics fed to the MLP (rad/s, m/s^2).
        gyro_prior: always True (the network is built on it); recorded so that exports and the
            correction pass ``row_delay_s``.

    Forward: ``image (B, 1, H, W)`` in [0, 1] (H, W divisible by 32), ``imu (B, H, C)``,
    ``row_delay_s (B,)`` seconds between rows -> ``(B, H, 6)`` row poses scaled by ``POSE_SCALE``.
    """

    def __init__(
        self,
        sensors: str = "full",
        width: int = 16,
        hidden: int = 64,
        pool: int = 2,
        gyro_scale: float = 1.0,
        acc_scale: float = 1.0 / 9.81,
        gyro_prior: bool = True,
    ) -> None:
        super().__init__()
        check_sensors(sensors)
        if sensors not in ("gyr", "full") or not gyro_prior:
            raise UserError(
                "FastRsPoseNet is built on the gyro prior: it needs sensors 'gyr' or 'full' and "
                f"gyro_prior=True, got sensors={sensors!r}, gyro_prior={gyro_prior}"
            )
        self.sensors = sensors
        self.gyro_prior = True
        self.imu_channels = len(SENSOR_CHANNELS[sensors])
        self.pool = int(pool)
        self.encoder = _Encoder(int(width))
        feat = _widths(int(width))[-1]
        self.mlp = nn.Sequential(
            nn.Linear(feat + 2 * self.imu_channels, hidden), nn.ReLU(inplace=True)
        )
        self.head = nn.Linear(hidden, 6)
        nn.init.zeros_(self.head.weight)  # the untrained network is the gyro reference
        nn.init.zeros_(self.head.bias)
        scale = [gyro_scale if c < 3 else acc_scale for c in SENSOR_CHANNELS[sensors]]
        self.register_buffer(
            "imu_scale", torch.tensor(scale, dtype=torch.float32), persistent=False
        )

    def frame_motion(self, image: torch.Tensor, imu: torch.Tensor) -> torch.Tensor:
        """``(B, 6)``: translation over the readout and residual rotation vector (both scaled by
        ``POSE_SCALE``)."""
        x = F.avg_pool2d(image, self.pool) if self.pool > 1 else image
        feat = self.encoder(x)[-1].mean(dim=(2, 3))
        scaled = imu.to(feat.dtype) * self.imu_scale
        stats = torch.cat([scaled.mean(dim=1), scaled[:, -1] - scaled[:, 0]], dim=-1)
        return self.head(self.mlp(torch.cat([feat, stats], dim=-1)))

    def forward(
        self,
        image: torch.Tensor,
        imu: torch.Tensor | None = None,
        row_delay_s: torch.Tensor | float | None = None,
    ) -> torch.Tensor:
        """``(B, 1, H, W)``, ``(B, H, C)``, ``(B,)`` -> ``(B, H, 6)`` row poses scaled by 10."""
        h, _ = check_image("FastRsPoseNet", image, 32)
        b = image.shape[0]
        if imu is None or imu.ndim != 3 or tuple(imu.shape) != (b, h, self.imu_channels):
            got = None if imu is None else tuple(imu.shape)
            raise ValueError(
                f"FastRsPoseNet(sensors={self.sensors!r}): imu must have shape "
                f"{(b, h, self.imu_channels)}, got {got}"
            )
        if row_delay_s is None:
            raise ValueError("FastRsPoseNet: row_delay_s (seconds between rows) is needed")
        motion = self.frame_motion(image, imu)  # (B, 6)
        tau = torch.linspace(0.0, 1.0, h, dtype=motion.dtype, device=motion.device)
        rows = tau[None, :, None] * motion[:, None, :]  # (B, H, 6) constant velocity
        gyro = imu[..., :3].to(motion.dtype)  # the gyroscope channels come first (gyr, full)
        r_gyro = gyro_row_rotation_matrices(gyro, row_delay_s)
        rot = matrix_to_axis_angle(r_gyro @ axis_angle_to_matrix(rows[..., 3:] / POSE_SCALE))
        return torch.cat([rows[..., :3], rot * POSE_SCALE], dim=-1)


@recorded_init
class FastDepthNet(nn.Module):
    """Depth of every pixel from a small U-Net (module docstring).

    Args:
        width: channels of the first conv stage (the others 2, 4, 4, 8 times it).
        init_depth: the depth (m) a zero decoder output means (the softplus output is scaled so
            that the untrained network starts near it).
        canonical_focal_px: None: the output is the depth in metres of the training camera's
            images. A focal length (px): the output is the depth the image would have if its
            camera had this focal length (a canonical camera, as Metric3D's); the depth of a
            camera of focal length ``fx`` is ``output * fx / canonical_focal_px``
            (:func:`metric_depth`). Trained so on several cameras, one network serves any.

    Forward: ``image (B, 1, H, W)`` in [0, 1] -> ``(B, H, W)`` depth (> 0).
    """

    def __init__(
        self, width: int = 16, init_depth: float = 3.0, canonical_focal_px: float | None = None
    ) -> None:
        super().__init__()
        if canonical_focal_px is not None and not float(canonical_focal_px) > 0:
            raise UserError(
                f"FastDepthNet: canonical_focal_px must be > 0 or null, got {canonical_focal_px}"
            )
        self.canonical_focal_px = None if canonical_focal_px is None else float(canonical_focal_px)
        widths = _widths(int(width))
        self.encoder = _Encoder(int(width))
        # decoder: from stride 32 up to stride 4, each level fusing the encoder's skip, with
        # 2, 1.5 and 1 times ``width`` channels (the decoder's cost stays below the encoder's)
        dec = [2 * width, 3 * width // 2, width]
        cin = [widths[4], dec[0], dec[1]]
        skips = [widths[3], widths[2], widths[1]]
        self.up = nn.ModuleList(
            _stage(a + s, b, stride=1) for a, s, b in zip(cin, skips, dec, strict=True)
        )
        self.pred = nn.Conv2d(dec[-1], 1, 3, padding=1)
        self.init_depth = float(init_depth)

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """``(B, 1, H, W)`` -> ``(B, H, W)`` depth."""
        if image.ndim != 4 or image.shape[1] != 1:
            raise ValueError(
                f"FastDepthNet: image must have shape (B, 1, H, W), got {tuple(image.shape)}"
            )
        h, w = image.shape[-2:]
        ph, pw = -h % 32, -w % 32
        x = F.pad(image, (0, pw, 0, ph), mode="replicate") if ph or pw else image
        feats = self.encoder(x)
        y = feats[-1]
        for level, skip in zip(self.up, (feats[3], feats[2], feats[1]), strict=True):
            y = F.interpolate(y, size=skip.shape[-2:], mode="bilinear", align_corners=False)
            y = level(torch.cat([y, skip], dim=1))
        # softplus(0) = log 2: scaled so that a zero output is init_depth
        depth = F.softplus(self.pred(y)) * (self.init_depth / 0.6931471805599453)
        depth = F.interpolate(depth, scale_factor=4, mode="bilinear", align_corners=False)
        return depth[:, 0, :h, :w]


def metric_depth(
    depth: torch.Tensor, intrinsics: torch.Tensor | None, canonical_focal_px: float | None
) -> torch.Tensor:
    """A depth network's output ``(B, H, W)`` in metres for cameras of ``intrinsics (B, 4)``.

    ``canonical_focal_px`` None: the output already is (a network of one training camera).
    Otherwise the output is the canonical camera's depth (:class:`FastDepthNet`) and is scaled by
    ``fx / canonical_focal_px``: an object of size ``S`` at depth ``Z`` spans ``f S / Z`` pixels,
    so the depth a network reads from its size is proportional to the focal length.
    """
    if canonical_focal_px is None:
        return depth
    if intrinsics is None:
        raise ValueError("a canonical-camera depth network needs the intrinsics of its images")
    fx = intrinsics[:, 0].to(depth.dtype)
    return depth * (fx / float(canonical_focal_px))[:, None, None]
