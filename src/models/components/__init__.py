"""Networks as plain ``nn.Module``s (no training logic): RsPoseNet, VelocityNet, RsDepthNet."""

from src.models.components.backbone import ResNetBackbone
from src.models.components.rsdepthnet import RsDepthNet
from src.models.components.rsposenet import PoseConv, RsPoseNet
from src.models.components.velocitynet import VelocityNet

__all__ = [
    "PoseConv",
    "ResNetBackbone",
    "RsDepthNet",
    "RsPoseNet",
    "VelocityNet",
]
