"""Networks as plain ``nn.Module``s (no training logic): RsPoseNet, VelocityNet, RsDepthNet."""

from src.models.components.backbone import ResNetBackbone
from src.models.components.rsdepthnet import RsDepthNet
from src.models.components.rsposenet import SENSOR_CHANNELS, PoseConv, RsPoseNet
from src.models.components.velocitynet import VelocityNet

__all__ = [
    "SENSOR_CHANNELS",
    "PoseConv",
    "ResNetBackbone",
    "RsDepthNet",
    "RsPoseNet",
    "VelocityNet",
]
