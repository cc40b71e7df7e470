"""RsDepthNet: DispNet-style encoder-decoder predicting the depth of every RS pixel.

Encoder (ReLU after every conv): 7x7/2 (64), 5x5/2 (128), 5x5/2 (256), 3x3 (256), 3x3/2 (512),
3x3 (512), 3x3/2 (512), 3x3 (512), 3x3/2 (1024), 3x3 (1024): stride 64. A 3x3 conv gives the
coarsest prediction. Decoder at five levels (strides 32 .. 2): transposed conv 4x4/2 + BN + ReLU,
concatenated with the bilinearly upsampled coarser prediction and the encoder skip, a 3x3 conv
(+ ReLU), and a 3x3 conv to a 1-channel ReLU depth prediction. The last prediction (stride 2) is
upsampled 2x to full size.

Inputs whose height or width is not a multiple of 64 are padded (edge replication) and the output
cropped back.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from src.models.spec import recorded_init

__all__ = ["RsDepthNet"]


def _conv(cin: int, cout: int, k: int, stride: int = 1) -> nn.Sequential:
    return nn.Sequential(
        nn.Conv2d(cin, cout, k, stride=stride, padding=k // 2), nn.ReLU(inplace=True)
    )


def _pred(cin: int) -> nn.Sequential:
    return nn.Sequential(nn.Conv2d(cin, 1, 3, padding=1), nn.ReLU())


class _UpLevel(nn.Module):
    """One decoder level: up-conv of the coarser features, concat [up, upsampled prediction, skip],
    3x3 conv, 3x3 conv to the 1-channel depth of this level."""

    def __init__(self, cin: int, cout: int, skip: int) -> None:
        super().__init__()
        self.up = nn.Sequential(
            nn.ConvTranspose2d(cin, cout, 4, stride=2, padding=1, bias=False),
            nn.BatchNorm2d(cout),
            nn.ReLU(inplace=True),
        )
        self.iconv = _conv(cout + 1 + skip, cout, 3)
        self.pred = _pred(cout)

    def forward(
        self, x: torch.Tensor, coarse: torch.Tensor, skip: torch.Tensor
    ) -> tuple[torch.Tensor, torch.Tensor]:
        up = self.up(x)
        coarse = F.interpolate(coarse, size=up.shape[-2:], mode="bilinear", align_corners=False)
        feat = self.iconv(torch.cat([up, coarse, skip], dim=1))
        return feat, self.pred(feat)


@recorded_init
class RsDepthNet(nn.Module):
    """Depth of every pixel of an RS image.

    Forward: ``image (B, 1, H, W)`` float in [0, 1] -> ``(B, H, W)`` depth (>= 0, ReLU output).
    ``forward_multiscale`` also returns the coarser predictions (strides 64 .. 2), ``(B, 1, h, w)``.
    """

    def __init__(self, in_channels: int = 1) -> None:
        super().__init__()
        spec = [  # (out, kernel, stride); skips taken after the marked layers
            (64, 7, 2), (128, 5, 2), (256, 5, 2), (256, 3, 1), (512, 3, 2),
            (512, 3, 1), (512, 3, 2), (512, 3, 1), (1024, 3, 2), (1024, 3, 1),
        ]  # fmt: skip
        layers, cin = [], in_channels
        for cout, k, s in spec:
            layers.append(_conv(cin, cout, k, s))
            cin = cout
        self.encoder = nn.ModuleList(layers)
        self.skip_after = (
            0,
            1,
            3,
            5,
            7,
        )  # conv1 (1/2), conv2 (1/4), conv3b (1/8), conv4b (1/16), conv5b (1/32)
        self.pred6 = _pred(1024)
        self.levels = nn.ModuleList(
            [_UpLevel(1024, 512, 512), _UpLevel(512, 256, 512), _UpLevel(256, 128, 256),
             _UpLevel(128, 64, 128), _UpLevel(64, 32, 64)]
        )  # fmt: skip

    def forward_multiscale(self, image: torch.Tensor) -> list[torch.Tensor]:
        """Predictions from coarse (stride 64) to fine (stride 2), each ``(B, 1, h, w)`` of the
        padded input."""
        x, skips = image, []
        for i, layer in enumerate(self.encoder):
            x = layer(x)
            if i in self.skip_after:
                skips.append(x)
        preds = [self.pred6(x)]
        for level, skip in zip(self.levels, reversed(skips), strict=True):
            x, p = level(x, preds[-1], skip)
            preds.append(p)
        return preds

    def forward(self, image: torch.Tensor) -> torch.Tensor:
        """``(B, 1, H, W)`` -> ``(B, H, W)`` depth."""
        if image.ndim != 4 or image.shape[1] != self.encoder[0][0].in_channels:
            raise ValueError(
                f"RsDepthNet: image must have shape (B, 1, H, W), got {tuple(image.shape)}"
            )
        h, w = image.shape[-2:]
        ph, pw = -h % 64, -w % 64
        x = F.pad(image, (0, pw, 0, ph), mode="replicate") if ph or pw else image
        depth = self.forward_multiscale(x)[-1]
        depth = F.interpolate(depth, scale_factor=2, mode="bilinear", align_corners=False)
        return depth[:, 0, :h, :w]
