"""ResNet feature extractor (torchvision) for single-channel images in [0, 1].

The grayscale image is replicated to three channels and normalised with ImageNet's statistics, so
ImageNet weights apply unchanged. The pooling and classifier are dropped: features at stride 32
(512 x H/32 x W/32 for ResNet-18/34).
"""

from __future__ import annotations

import logging
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

import torch
import torchvision
from torch import nn

from src.utils.errors import InputNotFoundError, UserError

log = logging.getLogger(__name__)

_TORCHVISION_WEIGHTS = {"resnet18": "ResNet18_Weights", "resnet34": "ResNet34_Weights"}
WEIGHTS = ("imagenet", "imagenet_or_random", "random", None, "<file>")
"""The accepted ``backbone_weights``."""
_SAID: set[str] = set()


_WEIGHTS_FOLLOW = [0]  # > 0 inside weights_follow(): the caller loads trained weights next


def _say_once(msg: str) -> None:
    """Log ``msg`` once per process (networks are built several times in a run: train, test)."""
    if msg not in _SAID:
        _SAID.add(msg)
        log.warning(msg)


@contextmanager
def weights_follow() -> Iterator[None]:
    """Build backbones without initial weights and without saying so: trained weights follow.

    For rebuilding a network from a checkpoint (``src.models.checkpoints``): its initial
    weights do not matter, so neither the "random initialisation" nor the "ImageNet weights not
    reachable" message applies. Build with ``backbone_weights=None`` inside this context.
    """
    _WEIGHTS_FOLLOW[0] += 1
    try:
        yield
    finally:
        _WEIGHTS_FOLLOW[0] -= 1


class ResNetBackbone(nn.Module):
    """ResNet-18/34 body without its pooling and classifier.

    Args:
        name: ``"resnet18"`` or ``"resnet34"``.
        weights: where the initial weights come from (:data:`WEIGHTS`): a path to a local file (a
            torchvision ResNet ``state_dict``, or a checkpoint holding one under
            ``"state_dict"``; ``fc.*`` keys are ignored); ``"imagenet"`` for torchvision's
            ImageNet weights (downloaded into the torch hub cache), refused with a message when
            they are not reachable; ``"imagenet_or_random"``: ImageNet where reachable, else
            random init, said once (the quick start's choice); ``"random"`` or ``None`` for
            random init (``None``: the weights come from elsewhere, e.g. a checkpoint).

    Input ``(B, 1, H, W)`` float in [0, 1]; output ``(B, 512, H/32, W/32)``.
    """

    out_channels = 512
    stride = 32

    def __init__(self, name: str = "resnet34", weights: str | None = "imagenet") -> None:
        super().__init__()
        if name not in _TORCHVISION_WEIGHTS:
            raise UserError(f"backbone must be one of {sorted(_TORCHVISION_WEIGHTS)}, got {name!r}")
        net = getattr(torchvision.models, name)(weights=None)
        self._load(net, name, weights)
        self.body = nn.Sequential(
            net.conv1,
            net.bn1,
            net.relu,
            net.maxpool,
            net.layer1,
            net.layer2,
            net.layer3,
            net.layer4,
        )
        self.register_buffer(
            "mean", torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1), persistent=False
        )
        self.register_buffer(
            "std", torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1), persistent=False
        )

    @staticmethod
    def _load(net: nn.Module, name: str, weights: str | None) -> None:
        if weights is None or weights == "random":
            if not _WEIGHTS_FOLLOW[0]:
                _say_once(f"{name}: random initialisation (backbone_weights={weights})")
            return
        if weights in ("imagenet", "imagenet_or_random"):
            enum = getattr(torchvision.models, _TORCHVISION_WEIGHTS[name]).IMAGENET1K_V1
            try:
                state = enum.get_state_dict(progress=False)
            except Exception as err:  # no network and not in the torch hub cache
                why = f"{type(err).__name__}: {err}"
                if weights == "imagenet":
                    raise UserError(
                        f"backbone_weights=imagenet: torchvision's ImageNet weights of {name} are "
                        f"not reachable ({why}; url {enum.url}). Put the file into the torch hub "
                        "cache (torch.hub.get_dir()/checkpoints), pass it with "
                        "model.backbone_weights=<file>, or start from random weights on purpose "
                        "with model.backbone_weights=random"
                    ) from err
                _say_once(
                    f"{name}: ImageNet weights not reachable ({why}); random initialisation "
                    "(backbone_weights=imagenet_or_random)"
                )
                return
        else:
            path = Path(weights)
            if not path.is_file():
                raise InputNotFoundError(f"backbone_weights: no such file {path}")
            state = torch.load(path, map_location="cpu", weights_only=True)
            if isinstance(state, dict) and "state_dict" in state:
                state = state["state_dict"]
        state = {k: v for k, v in state.items() if not k.startswith("fc.")}
        missing, unexpected = net.load_state_dict(state, strict=False)
        missing = [k for k in missing if not k.startswith("fc.")]
        if missing or unexpected:
            raise UserError(
                f"backbone_weights {weights!r} do not fit {name}: "
                f"missing {missing[:5]}, unexpected {unexpected[:5]}"
            )
        _say_once(f"{name}: initialised from {weights}")

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """``(B, 1, H, W)`` in [0, 1] -> ``(B, 512, H/32, W/32)``."""
        if image.ndim != 4 or image.shape[1] != 1:
            raise ValueError(
                f"ResNetBackbone: image must have shape (B, 1, H, W), got {tuple(image.shape)}"
            )
        x = (image.expand(-1, 3, -1, -1) - self.mean) / self.std
        return self.body(x)
