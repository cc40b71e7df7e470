"""The fast network variant: its networks (``src.models.components.fastnet``) and
``python -m src.bench target=fast_variant`` (EPE as trained, exported and int8-quantised)."""

from __future__ import annotations

import json

import pytest
import torch

from src.bench import run_benchmark
from src.data.datamodules.processed import ProcessedDataModule
from src.geometry.imu import gyro_flow
from src.models.checkpoints import save_checkpoint
from src.models.components.fastnet import FastDepthNet, FastRsPoseNet
from src.models.components.rsposenet import RsPoseNet
from src.models.depth_module import RsDepthLitModule
from src.models.metrics import RsCorrectionMetrics
from src.models.pose_module import RsPoseLitModule
from src.utils.errors import UserError
from tests.conftest import compose_config
from tests.models.tiny_data import TINY_SIZE, write_tiny

PHASES = [{"loss": "pose", "epochs": 1, "lr": 1e-4}]


def test_untrained_fast_pose_net_is_the_gyro_reference():
    torch.manual_seed(0)
    img, imu, dt = torch.rand(2, 1, 64, 96), 0.5 * torch.randn(2, 64, 6), torch.full((2,), 2e-4)
    fast = FastRsPoseNet("full").eval()
    ref = RsPoseNet("resnet18", None, "full", gyro_prior=True).eval()
    with torch.no_grad():
        a, b = fast(img, imu, dt), ref(img, imu, dt)
    assert a.shape == (2, 64, 6)
    assert torch.allclose(a, b, atol=1e-6)  # zero translation, the integrated gyro as rotation
    with torch.no_grad():  # a residual grows linearly over the rows (constant velocity)
        fast.head.bias.copy_(torch.tensor([0.3, -0.1, 0.2, 0.0, 0.0, 0.0]))
        c = fast(img, imu, dt)
    assert torch.allclose(c[:, 0, :3], torch.zeros(2, 3), atol=1e-7)
    assert torch.allclose(c[:, -1, :3], torch.tensor([0.3, -0.1, 0.2]).expand(2, 3), atol=1e-6)
    assert torch.allclose(c[:, 32, :3], c[:, -1, :3] * 32 / 63, atol=1e-6)


def test_fast_nets_refuse_bad_inputs():
    with pytest.raises(UserError, match=r"gyro prior.*sensors 'gyr' or 'full'"):
        FastRsPoseNet("acc")
    net = FastRsPoseNet("gyr")
    with pytest.raises(ValueError, match=r"imu must have shape \(1, 64, 3\)"):
        net(torch.rand(1, 1, 64, 64), torch.zeros(1, 64, 6), torch.ones(1))
    with pytest.raises(ValueError, match="row_delay_s"):
        net(torch.rand(1, 1, 64, 64), torch.zeros(1, 64, 3))
    with pytest.raises(ValueError, match="divisible by 32"):
        net(torch.rand(1, 1, 60, 64), torch.zeros(1, 60, 3), torch.ones(1))
    depth = FastDepthNet()
    out = depth(torch.rand(2, 1, 50, 70))  # padded to 64 x 96 inside, cropped back
    assert out.shape == (2, 50, 70) and bool((out > 0).all())
    with pytest.raises(ValueError, match=r"image must have shape \(B, 1, H, W\)"):
        depth(torch.rand(2, 3, 64, 64))


def _run_dir(root, name, module, camera, metrics):
    run = root / name
    save_checkpoint(run / "checkpoints" / "best.ckpt", module, camera)
    (run / "metrics.json").write_text(json.dumps(metrics))
    return run


@pytest.mark.slow  # ~30 s on 2 cores (ONNX export, int8 calibration, three evaluations)
def test_fast_variant_target_measures_every_variant(tmp_path):
    """On a tiny processed set: the untrained fast pose network scores exactly the gyro
    reference (computed here independently), its ONNX export the same, int8 close; the results
    file compares it with the baseline runs' metrics and says whether the goal is met."""
    data = write_tiny(tmp_path / "data")
    w, h = TINY_SIZE
    camera = {"width": w, "height": h, "intrinsics": [51.2, 51.2, 31.5, 31.5], "row_delay_s": 5e-4}
    torch.manual_seed(0)
    fast = _run_dir(tmp_path, "fast", RsPoseLitModule(FastRsPoseNet("full"), PHASES), camera,
                    {"test/epe": 0.0})  # fmt: skip
    depth = _run_dir(tmp_path, "depth", RsDepthLitModule(FastDepthNet()), camera, {})
    # the reference, independently: the row gyroscope integrated (src.geometry.imu)
    dm = ProcessedDataModule(root=data, sensors="full", test_seqs=[2, 7], batch_size=4,
                             num_workers=0)  # fmt: skip
    dm.prepare_data()
    dm.setup("fit")
    metrics = RsCorrectionMetrics(128)
    for batch in dm.test_dataloader():
        flow = gyro_flow(batch["gyro"].double(), batch["row_delay_s"].double(),
                         batch["intrinsics"].double(), batch["lut"])  # fmt: skip
        metrics.update(flow.float(), batch["flow"], batch["flow_mask"] & batch["depth_mask"],
                       batch["seq_id"])  # fmt: skip
    ref = metrics.compute()
    seq = {f"seq{int(g):02d}": float(r["epe"]) for g, r in ref["groups"].items()}
    base = {"test/epe": float(ref["epe"]), "test/epe_input": float(ref["epe_input"])}
    base.update({f"test/{k}/epe": 0.9 * v for k, v in seq.items()})  # a baseline 10 % better
    base.update({"test/gyro_integration/epe": float(ref["epe"])})
    base.update({f"test/{k}/gyro_integration/epe": v for k, v in seq.items()})
    gp = _run_dir(tmp_path, "gp", RsPoseLitModule(FastRsPoseNet("full"), PHASES), camera, base)
    out = tmp_path / "results"
    cfg = compose_config(
        "bench",
        [
            "target=fast_variant",
            f"target.fast_runs=[{fast}]",
            f"target.depth_run={depth}",
            f"target.gyro_prior_runs=[{gp}]",
            f"target.data_root={data}",
            "target.calibration_frames=4",
            "target.batch_size=4",
            "target.flops_size=[64,64]",
            f"target.out={out}",
        ],
        output_dir=tmp_path / "bench",
    )
    run_benchmark(cfg)
    report = json.loads((out / "fast_variant.json").read_text())
    rows = {(r["method"], r["variant"]): r for r in report["rows"]}
    torch_row = rows[("Fast (ours)", "PyTorch")]
    for k, v in seq.items():
        assert torch_row[k] == pytest.approx(v, rel=1e-5)
        assert rows[("Fast (ours)", "fp32")][k] == pytest.approx(v, rel=1e-4)
        assert rows[("Fast (ours)", "int8")][k] == pytest.approx(v, rel=0.02)
    # 1 / 0.9 = +11 % against the baseline: just outside the 10 % goal
    assert report["summary"]["PyTorch"]["within_goal"] is False
    assert all(r == pytest.approx(1 / 0.9, rel=1e-4)
               for r in report["summary"]["PyTorch"]["ratio_to_gyro_prior"].values())  # fmt: skip
    md = (out / "fast_variant.md").read_text()
    assert "MISSED" in md and "python -m src.bench" in md and "Fast (ours) + FastDepthNet" in md
    assert report["gflops"]["fast_share_of_paper"] < 0.05
    with pytest.raises(UserError, match=r"no checkpoints/best\.ckpt"):
        bad = compose_config("bench", ["target=fast_variant", f"target.fast_runs=[{tmp_path}]",
                                       f"target.depth_run={depth}",
                                       f"target.gyro_prior_runs=[{gp}]"])  # fmt: skip
        run_benchmark(bad)
