"""The networks: shapes for any size divisible by 32, IMU handling, constant velocity, weights."""

from __future__ import annotations

import pytest
import torch
import torchvision

from src.geometry import constant_velocity_row_poses
from src.models.components import RsDepthNet, RsPoseNet, VelocityNet
from src.models.components.backbone import ResNetBackbone


@pytest.fixture(scope="module")
def nets() -> dict[str, RsPoseNet]:
    torch.manual_seed(0)
    return {s: RsPoseNet("resnet18", None, sensors=s).eval() for s in ("none", "gyr", "full")}


@pytest.mark.parametrize(("h", "w"), [(64, 64), (96, 160), (128, 96)])
def test_rsposenet_one_pose_per_row(nets, h, w):
    image = torch.rand(2, 1, h, w)
    imu = torch.randn(2, h, 6)
    with torch.no_grad():
        out = nets["full"](image, imu)
    assert out.shape == (2, h, 6)
    # LSTM output (tanh range) scaled by 10
    assert out.abs().max() <= 10.0
    # one pose per row, in row order: the LSTM runs down the rows, so the IMU of row k moves the
    # poses of rows k.. and none above; the other image of the batch is untouched
    k = h // 2
    bumped = imu.clone()
    bumped[0, k] += 1.0
    with torch.no_grad():
        moved = (nets["full"](image, bumped) - out).abs().amax(-1)
    assert moved[0, :k].max() == 0 and moved[0, k] > 1e-4 and moved[0, k:].min() > 0
    assert moved[1].max() == 0


def test_rsposenet_rejects_sizes_not_divisible_by_32(nets):
    with pytest.raises(ValueError, match="divisible by 32"):
        nets["none"](torch.rand(1, 1, 64, 70))
    with pytest.raises(ValueError, match=r"\(B, 1, H, W\)"):
        nets["none"](torch.rand(1, 3, 64, 64))


def test_sensors_none_ignores_the_imu(nets):
    net = nets["none"]
    assert net.lstm.input_size == 6
    image = torch.rand(2, 1, 64, 64)
    with torch.no_grad():
        a = net(image, torch.randn(2, 64, 0))
        b = net(image, None)
        c = net(image, torch.randn(2, 64, 6) * 100)
    assert torch.equal(a, b) and torch.equal(a, c)


def test_gyr_imu_changes_the_output(nets):
    net = nets["gyr"]
    assert net.lstm.input_size == 9
    image = torch.rand(2, 1, 64, 64)
    imu = torch.randn(2, 64, 3)
    with torch.no_grad():
        a = net(image, imu)
        b = net(image, imu + 1.0)
        a2 = net(image, imu.clone())
    assert torch.equal(a, a2)
    assert (a - b).abs().max() > 1e-4
    with pytest.raises(ValueError, match=r"imu must have shape \(2, 64, 3\)"):
        net(image, torch.randn(2, 64, 6))
    with pytest.raises(ValueError, match="imu must have shape"):
        net(image, None)


def test_unknown_sensors_rejected():
    with pytest.raises(ValueError, match="sensors must be one of"):
        RsPoseNet("resnet18", None, sensors="mag")


def test_velocitynet_constant_velocity_rows():
    torch.manual_seed(0)
    net = VelocityNet("resnet18", None).eval()
    image = torch.rand(3, 1, 64, 96)
    with torch.no_grad():
        rows = net(image)
        xi = net.velocity(image)
    assert rows.shape == (3, 64, 6)
    torch.testing.assert_close(rows, constant_velocity_row_poses(xi, 64))
    torch.testing.assert_close(rows[:, 0], torch.zeros(3, 6))
    torch.testing.assert_close(rows[:, -1], xi)
    # linear in the row index
    torch.testing.assert_close(rows[:, 32], xi * 32 / 63)


@pytest.mark.parametrize(("h", "w"), [(64, 64), (96, 160)])
def test_rsdepthnet_full_size_nonnegative(h, w):
    torch.manual_seed(0)
    net = RsDepthNet().eval()
    with torch.no_grad():
        depth = net(torch.rand(2, 1, h, w))
        scales = net.forward_multiscale(torch.rand(1, 1, 128, 128))
    assert depth.shape == (2, h, w)
    assert (depth >= 0).all() and depth.max() > 0 and depth.std() > 0  # ReLU output, not dead
    # stride 64 down to stride 2, one prediction per level (coarsest + five decoder levels)
    assert [s.shape[-1] for s in scales] == [2, 4, 8, 16, 32, 64]
    # full size: pixel (v, u) of the output is the depth of input pixel (v, u) (the padding to a
    # multiple of 64 goes right and down, and is cropped off); each image of a batch on its own
    image = torch.rand(2, 1, h, w)
    pad = (0, -w % 64, 0, -h % 64)
    with torch.no_grad():
        depth = net(image)
        padded = net(torch.nn.functional.pad(image, pad, mode="replicate"))
        first = net(image[:1])
    torch.testing.assert_close(padded[:, :h, :w], depth, rtol=0, atol=1e-6)
    torch.testing.assert_close(first, depth[:1], rtol=0, atol=1e-6)


def test_backbone_weights_from_a_local_file(tmp_path):
    torch.manual_seed(1)
    ref = torchvision.models.resnet18(weights=None)
    path = tmp_path / "r18.pth"
    torch.save(ref.state_dict(), path)
    net = ResNetBackbone("resnet18", str(path))
    torch.testing.assert_close(net.body[0].weight, ref.conv1.weight)
    torch.testing.assert_close(net.body[7][1].conv2.weight, ref.layer4[1].conv2.weight)
    # a Lightning-style checkpoint holding the state dict works too
    torch.save({"state_dict": ref.state_dict()}, tmp_path / "ckpt.pth")
    net2 = ResNetBackbone("resnet18", str(tmp_path / "ckpt.pth"))
    torch.testing.assert_close(net2.body[0].weight, ref.conv1.weight)
    # ResNet-34 weights do not fit ResNet-18
    torch.save(torchvision.models.resnet34(weights=None).state_dict(), tmp_path / "r34.pth")
    with pytest.raises(ValueError, match="do not fit resnet18"):
        ResNetBackbone("resnet18", str(tmp_path / "r34.pth"))
    with pytest.raises(FileNotFoundError, match="no such file"):
        ResNetBackbone("resnet18", str(tmp_path / "absent.pth"))


def test_unreachable_imagenet_weights_stop_a_paper_run(tmp_path, monkeypatch, caplog):
    """``imagenet`` (the paper experiments) refuses to start from random weights; only
    ``random`` or the quick start's ``imagenet_or_random`` train without them."""
    import urllib.error

    import hydra
    from torchvision.models import _api

    from src.utils.errors import UserError, find_user_error
    from tests.conftest import compose_config

    def offline(*args, **kwargs):  # the network: unreachable, as on an offline machine
        raise urllib.error.URLError("no route to host")

    monkeypatch.setenv("TORCH_HOME", str(tmp_path))  # and nothing in the torch hub cache
    monkeypatch.setattr(_api, "load_state_dict_from_url", offline)
    with pytest.raises(
        UserError, match=r"imagenet: .* not reachable .* model.backbone_weights=random"
    ):
        ResNetBackbone("resnet18", "imagenet")
    with caplog.at_level("WARNING"):
        ResNetBackbone("resnet34", "imagenet_or_random")
    assert "ImageNet weights not reachable" in caplog.text
    ResNetBackbone("resnet18", "random")
    for exp in ("paper_rsposenet", "paper_smarsc", "paper_ablation_gyr"):
        cfg = compose_config("train", [f"experiment={exp}", "model.backbone=resnet18"])
        assert cfg.model.backbone_weights == "imagenet"
        with pytest.raises(Exception) as info:
            hydra.utils.instantiate(cfg.model)
        assert "backbone_weights=random" in str(find_user_error(info.value))
    assert compose_config("train", []).model.backbone_weights == "imagenet_or_random"


def test_backbone_gray_input_equals_replicated_rgb():
    torch.manual_seed(2)
    ref = torchvision.models.resnet18(weights=None).eval()
    net = ResNetBackbone("resnet18", None).eval()
    net.load_state_dict({f"body.{k}": v for k, v in _body_state(ref).items()})
    gray = torch.rand(2, 1, 64, 96)
    rgb = gray.expand(-1, 3, -1, -1)
    mean = torch.tensor([0.485, 0.456, 0.406]).view(1, 3, 1, 1)
    std = torch.tensor([0.229, 0.224, 0.225]).view(1, 3, 1, 1)
    body = torch.nn.Sequential(*list(ref.children())[:-2])
    with torch.no_grad():
        torch.testing.assert_close(net(gray), body((rgb - mean) / std))
    assert net(gray).shape == (2, 512, 2, 3)


def _body_state(ref: torch.nn.Module) -> dict[str, torch.Tensor]:
    names = ["conv1", "bn1", "relu", "maxpool", "layer1", "layer2", "layer3", "layer4"]
    out = {}
    for i, name in enumerate(names):
        for k, v in getattr(ref, name).state_dict().items():
            out[f"{i}.{k}"] = v
    return out


def test_lstm_initialisation():
    torch.manual_seed(3)
    ref = RsPoseNet("resnet18", None, sensors="gyr")
    torch.manual_seed(3)
    net = RsPoseNet("resnet18", None, sensors="gyr", lstm_forget_bias=5.0, lstm_init_scale=0.03)
    for name, p in net.lstm.named_parameters():
        if name.startswith("weight"):
            torch.testing.assert_close(p, 0.03 * dict(ref.lstm.named_parameters())[name])
        elif name.startswith("bias_ih"):  # gates (input, forget, cell, output), 6 units each
            assert p[6:12].tolist() == [5.0] * 6
            assert p[:6].abs().sum() == 0 and p[12:].abs().sum() == 0
        else:
            assert p.abs().sum() == 0
    # Keras-like default: forget bias 1, other biases 0
    assert ref.lstm.bias_ih_l1[6:12].tolist() == [1.0] * 6 and ref.lstm.bias_hh_l1.abs().sum() == 0


@pytest.mark.parametrize("sensors", ["gyr", "full"])
@pytest.mark.parametrize(("dtype", "tol"), [(torch.float64, 1e-9), (torch.float32, 3e-5)])
def test_gyro_prior_untrained_equals_the_gyro_reference(sensors, dtype, tol):
    """Exact in float64; float32 rounds pixel coordinates of ~100 px at ~1e-5 px."""
    from src.data.datamodules.synthetic import synthetic_lut
    from src.geometry import rs_to_gs_flow
    from src.geometry.imu import gyro_flow

    torch.manual_seed(1)
    net = RsPoseNet("resnet18", None, sensors=sensors, gyro_prior=True).eval().to(dtype)
    h, w = 64, 96
    gyro = torch.randn(2, h, 3) * 2.0 + 3.0 * torch.linspace(-1, 1, h)[None, :, None] + 4.0
    imu = torch.cat([gyro, torch.randn(2, h, 3) + 9.81], -1)[..., : net.imu_channels]
    row_delay_s = torch.tensor([1.2e-4, 2.4e-4])
    k = torch.tensor([[80.0, 81.0, 47.5, 31.5]] * 2, dtype=dtype)
    lut = torch.from_numpy(synthetic_lut(h, w))
    depth = 1.0 + torch.rand(2, h, w, dtype=dtype) * 3.0
    with torch.no_grad():
        poses = net(torch.rand(2, 1, h, w, dtype=dtype), imu.to(dtype), row_delay_s) / 10.0
    assert poses[..., :3].abs().max() == 0.0  # translation starts at zero
    flow = rs_to_gs_flow(depth, poses, k, lut)
    ref = gyro_flow(gyro.to(dtype), row_delay_s.to(dtype), k, lut)
    assert ref.abs().max() > 5.0  # a real distortion, not a trivial zero flow
    assert (flow - ref).abs().max() < tol


def test_gyro_prior_learns_a_residual_and_needs_the_gyro():
    torch.manual_seed(2)
    net = RsPoseNet("resnet18", None, sensors="gyr", gyro_prior=True)
    image, imu, dt = torch.rand(2, 1, 64, 64), torch.randn(2, 64, 3), torch.full((2,), 1e-4)
    net(image, imu, dt).square().mean().backward()
    assert net.residual_head.weight.grad.abs().max() > 0  # the residual head trains from zero
    with pytest.raises(ValueError, match="row_delay_s"):
        net(image, imu)
    for sensors in ("none", "acc"):
        with pytest.raises(
            ValueError, match=f"needs sensors 'gyr' or 'full', got sensors='{sensors}'"
        ):
            RsPoseNet("resnet18", None, sensors=sensors, gyro_prior=True)
    # the paper's model (default) has no prior and ignores row_delay_s
    plain = RsPoseNet("resnet18", None, sensors="gyr")
    assert plain.residual_head is None and not plain.gyro_prior
