"""VelocityNet (SMARSC baseline, Zhuang et al. 2019, as the paper re-implements it).

ResNet body -> five conv-BN-ReLU layers (512, 256, 128, 64, 32 filters, kernel 3) -> 1x1 conv to 6
channels -> global average pooling: one 6-vector per image, the "velocity" = the pose of the last
row. Row poses follow by the constant-velocity model ``pose_v = (v / (H - 1)) * velocity``
(:func:`src.geometry.constant_velocity_row_poses`).

Conventions: like :class:`RsPoseNet`, outputs are poses scaled by 10 (the scaling is linear, so it
commutes with the constant-velocity interpolation).
"""

from __future__ import annotations

import torch
from torch import nn

from src.geometry import constant_velocity_row_poses
from src.models.components.backbone import ResNetBackbone
from src.models.components.rsposenet import check_image
from src.models.spec import recorded_init

__all__ = ["VelocityNet"]


@recorded_init
class VelocityNet(nn.Module):
    """Constant-velocity row poses from one image (no IMU).

    Args:
        backbone, backbone_weights: see :class:`ResNetBackbone`.
        filters: filters of the five conv-BN-ReLU layers.

    Forward: ``image (B, 1, H, W)`` (H, W divisible by 32), ``imu`` ignored -> ``(B, H, 6)`` row
    poses scaled by 10.
    """

    sensors = "none"

    def __init__(
        self,
        backbone: str = "resnet34",
        backbone_weights: str | None = "imagenet",
        filters: tuple[int, ...] = (512, 256, 128, 64, 32),
    ) -> None:
        super().__init__()
        self.backbone = ResNetBackbone(backbone, backbone_weights)
        layers: list[nn.Module] = []
        width = ResNetBackbone.out_channels
        for f in filters:
            layers += [
                nn.Conv2d(width, f, 3, padding=1, bias=False),
                nn.BatchNorm2d(f),
                nn.ReLU(inplace=True),
            ]
            width = f
        self.convs = nn.Sequential(*layers)
        self.head = nn.Conv2d(width, 6, 1)

    def velocity(self, image: torch.Tensor) -> torch.Tensor:
        """The last row's pose, scaled by 10: ``(B, 1, H, W) -> (B, 6)``."""
        check_image("VelocityNet", image, 32)
        return self.head(self.convs(self.backbone(image))).mean(dim=(2, 3))

    def forward(self, image: torch.Tensor, imu: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, 1, H, W)`` -> ``(B, H, 6)`` constant-velocity row poses scaled by 10."""
        return constant_velocity_row_poses(self.velocity(image), image.shape[-2])
