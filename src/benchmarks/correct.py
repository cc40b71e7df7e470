"""Benchmark ``target=correct``: end-to-end frames/s of ``python -m src.correct``, per stage.

On a simulated EuRoC recording (``raw_dir``, recorded when absent) at the network size ``size``:

- ``torch``: ``method=network`` with random-weight checkpoints (ResNet-34 RsPoseNet with the full
  IMU + RsDepthNet) in PyTorch;
- ``onnx``: the same networks exported by ``src.inference.model_export`` and run by onnxruntime;
- ``gyro``: ``method=gyro`` (no network), with ``gyro_threads`` torch threads (1: what
  ``src.correct`` uses for that method unless ``threads`` is set).

Each run goes through the real pipeline (``src.inference.stream.correct_recording``:
reading and PNG writing in worker threads, the rest in the main thread) into a fresh folder, after
an untimed warm-up run of ``warmup_frames`` frames. ``<run>/fps/<stage>`` are frames per second of
each stage's own work, ``<run>/fps/total`` frames over the wall time of the run. The baseline,
measured in the same run: ``networks_alone`` (RsDepthNet and RsPoseNet forward passes on
in-memory batches of ``alone_batch``, PyTorch); ``<run>/x_networks_alone`` is the end-to-end rate
over the two networks' combined rate ``1 / (1 / depth + 1 / pose)``.
"""

from __future__ import annotations

import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from src.data.recording import open_recording
from src.data.undistort import build_undistortion
from src.evaluation.checkpoints import save_checkpoint
from src.inference.backends import load_network
from src.inference.model_export import export_checkpoint
from src.inference.stream import CorrectOptions, correct_recording
from src.models.components.rsdepthnet import RsDepthNet
from src.models.components.rsposenet import RsPoseNet
from src.models.components.velocitynet import VelocityNet
from src.models.depth_module import RsDepthLitModule
from src.models.pose_module import RsPoseLitModule
from src.sim import record_dataset

__all__ = ["networks_alone", "random_checkpoints", "run"]


def random_checkpoints(
    folder: Path, camera: dict[str, Any], backbone: str, velocity: bool = False
) -> dict[str, Path]:
    """Random-weight checkpoints (``pose``: RsPoseNet with the full IMU, ``depth``: RsDepthNet,
    and with ``velocity`` ``smarsc``: VelocityNet) whose input camera is ``camera``."""
    torch.manual_seed(0)
    phases = [{"loss": "pose", "epochs": 1, "lr": 1e-4}]  # never trained: hyper-parameters only
    modules = {
        "pose": RsPoseLitModule(RsPoseNet(backbone, None, "full", lstm_init_scale=0.03), phases),
        "depth": RsDepthLitModule(RsDepthNet()),
    }
    if velocity:
        modules["smarsc"] = RsPoseLitModule(VelocityNet(backbone, None), phases, sensors="none")
    return {k: save_checkpoint(folder / f"{k}.ckpt", m, camera) for k, m in modules.items()}


def networks_alone(
    depth: torch.nn.Module, pose: torch.nn.Module, size: tuple[int, int], batch: int,
    batches: int, device: torch.device,
) -> dict[str, float]:  # fmt: skip
    """Images/s of each network's forward pass alone (one warm-up batch first)."""
    w, h = size
    g = torch.Generator().manual_seed(0)
    image = torch.rand(batch, 1, h, w, generator=g).to(device)
    imu = (0.1 * torch.randn(batch, h, 6, generator=g)).to(device)
    out = {}
    for name, call in (("depth_net", lambda: depth(image)), ("pose_net", lambda: pose(image, imu))):
        with torch.inference_mode():
            call()
            if device.type == "cuda":
                torch.cuda.synchronize(device)
            t0 = time.perf_counter()
            for _ in range(batches):
                call()
            if device.type == "cuda":
                torch.cuda.synchronize(device)
        out[name] = batch * batches / (time.perf_counter() - t0)
    out["combined"] = 1.0 / (1.0 / out["depth_net"] + 1.0 / out["pose_net"])
    return out


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure (see the module docstring); returns the numbers, baseline and goals included."""
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    raw = Path(cfg.raw_dir)
    seq = record_dataset(raw, seqs=(1,), fmt="euroc", progress=False, **sim)[0]
    rec = open_recording(seq)
    size = (int(cfg.size[0]), int(cfg.size[1]))
    und = build_undistortion(rec.camera, size)
    dev = torch.device(cfg.device)
    threads = torch.get_num_threads()
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    run_threads = torch.get_num_threads()
    results: dict[str, Any] = {
        "size": f"{size[0]}x{size[1]}",
        "frames": len(rec),
        "raw_resolution": f"{rec.camera.resolution[0]}x{rec.camera.resolution[1]}",
        "backbone": cfg.backbone,
        "threads": torch.get_num_threads(),
        "device": str(dev),
    }
    work = Path(tempfile.mkdtemp(prefix="bench_correct_"))
    try:
        ckpts = random_checkpoints(work, und.camera_spec(), str(cfg.backbone))
        nets = {k: load_network(ckpts[k], k, k, device=dev) for k in ("pose", "depth")}
        alone = networks_alone(
            nets["depth"], nets["pose"], size, int(cfg.alone_batch), int(cfg.alone_batches), dev
        )
        results["networks_alone"] = alone
        runs = list(cfg.runs)
        if "onnx" in runs:
            for kind in ("pose", "depth"):
                export_checkpoint(ckpts[kind], "onnx", work / f"{kind}.onnx")
        for name in runs:
            method = "gyro" if name == "gyro" else "network"
            torch.set_num_threads(int(cfg.gyro_threads if method == "gyro" else run_threads))
            nets: dict[str, Any] = {}
            if method == "network":
                files = ckpts if name == "torch" else {k: work / f"{k}.onnx" for k in ckpts}
                nets = {
                    kind: load_network(files[kind], kind, f"{kind}_ckpt", device=dev,
                                       autocast=cfg.get("autocast"), threads=cfg.get("threads"))
                    for kind in ("pose", "depth")
                }  # fmt: skip
            base = dict(method=method, batch_size=int(cfg.batch_size), device=str(dev),
                        progress=False)  # fmt: skip
            warm = CorrectOptions(**base, max_frames=int(cfg.warmup_frames))
            correct_recording(rec, work / f"{name}_warm", und, warm, **nets)
            summary = correct_recording(rec, work / name, und, CorrectOptions(**base), **nets)
            fps = summary["fps"]
            results[name] = {
                "fps": fps,
                "frames": summary["frames_written"],
                "threads": torch.get_num_threads(),
                "x_networks_alone": fps["total"] / alone["combined"],
                "goal_fps": float(cfg.goals[name]),
                "meets_goal": bool(fps["total"] >= float(cfg.goals[name])),
            }
        if "torch" in results and "onnx" in results:
            results["onnx_x_torch"] = (
                results["onnx"]["fps"]["total"] / results["torch"]["fps"]["total"]
            )
    finally:
        shutil.rmtree(work, ignore_errors=True)
        torch.set_num_threads(threads)
    return results
