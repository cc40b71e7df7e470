"""The serving path's speed-ups keep its results (issue 29, item 4): the torch backend's
channels-last convolutions (src.inference.backends) give the plain module's outputs."""

from __future__ import annotations

import torch

from src.inference.backends import torch_network
from src.models.checkpoints import load_checkpoint_model, save_checkpoint
from src.models.components.fastnet import FastDepthNet
from src.models.depth_module import RsDepthLitModule


def test_channels_last_depth_gives_the_plain_modules_depth(tmp_path):
    torch.manual_seed(0)
    net = FastDepthNet(width=8, canonical_focal_px=100.0).eval()
    with torch.no_grad():  # a decoder that is not all zero: every layer matters
        for p in net.parameters():
            p.add_(0.05 * torch.randn_like(p))
    ckpt = save_checkpoint(tmp_path / "d.ckpt", RsDepthLitModule(net), camera=None)
    loaded = load_checkpoint_model(ckpt, "depth", "depth_ckpt")
    depth = torch_network(loaded)
    convs = [m for m in loaded.net.modules() if isinstance(m, torch.nn.Conv2d)]
    assert convs and all(
        c.weight.is_contiguous(memory_format=torch.channels_last) for c in convs
    )  # the torch backend runs it channels-last on the CPU
    image = torch.rand(3, 1, 45, 70)
    k = torch.tensor([[60.0, 60.0, 34.5, 22.0]]).expand(3, 4)
    with torch.inference_mode():
        plain = net(image) * (k[:, 0, None, None] / 100.0)  # net: the same weights, contiguous
        got = depth(image, intrinsics=k)
    torch.testing.assert_close(got, plain, rtol=1e-5, atol=1e-6)
