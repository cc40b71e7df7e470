"""Networks as plain ``nn.Module``s (no training logic): RsPoseNet, VelocityNet, RsDepthNet, and
the fast variant's FastRsPoseNet and FastDepthNet."""

from src.models.components.backbone import ResNetBackbone
from src.models.components.fastnet import FastDepthNet, FastRsPoseNet
from src.models.components.rsdepthnet import RsDepthNet
from src.models.components.rsposenet import PoseConv, RsPoseNet
from src.models.components.velocitynet import VelocityNet

__all__ = [
    "FastDepthNet",
    "FastRsPoseNet",
    "PoseConv",
    "ResNetBackbone",
    "RsDepthNet",
    "RsPoseNet",
    "VelocityNet",
]
