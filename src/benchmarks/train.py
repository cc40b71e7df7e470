"""Benchmark ``target=train``: training throughput of RsPoseNet and data-loader throughput.

- ``train/<W>x<H>_<backbone>/{pose,epe}_samples_per_s``: full training steps (forward, loss,
  backward, Adam step) of RsPoseNet with the full IMU on in-memory batches, for the pose loss and
  for the EPE loss (the latter projects every pixel through :func:`src.geometry.rs_to_gs_flow`).
- ``loader/samples_per_s``: the processed-data DataLoader alone (``ProcessedDataModule``, memory-
  mapped pack files, ``loader_workers`` workers) on synthetic frames in the processed layout.
- ``loader/x_training``: loader samples/s over the slowest training samples/s at the loader's
  size: how many times faster the data come than the model consumes them (target >= 5).

``python -m src.bench target=train [target.batch_size=16 target.threads=2 ...]``
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig

from src.data.datamodules import ProcessedDataModule
from src.data.datamodules.synthetic import synthetic_lut, write_synthetic_processed
from src.models.components import RsPoseNet
from src.models.losses import epe_loss, pose_loss

__all__ = ["loader_throughput", "run", "training_throughput"]


def _batch(batch_size: int, width: int, height: int) -> dict[str, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    return {
        "image": torch.rand(batch_size, 1, height, width, generator=g),
        "imu": torch.randn(batch_size, height, 6, generator=g),
        "row_poses": 0.01 * torch.randn(batch_size, height, 6, generator=g),
        "depth": 1.0 + 3.0 * torch.rand(batch_size, height, width, generator=g),
        "depth_mask": torch.ones(batch_size, height, width, dtype=torch.bool),
        "flow": torch.randn(batch_size, height, width, 2, generator=g),
        "flow_mask": torch.ones(batch_size, height, width, dtype=torch.bool),
        "intrinsics": torch.tensor([[0.8 * width, 0.8 * width, width / 2, height / 2]]).repeat(
            batch_size, 1
        ),
        "lut": torch.from_numpy(synthetic_lut(height, width))
        .to(torch.int16)
        .expand(batch_size, -1, -1),
    }


def training_throughput(
    width: int, height: int, backbone: str, batch_size: int, steps: int, warmup: int, loss: str
) -> float:
    """Training samples/s of RsPoseNet (full IMU) with the ``"pose"`` or ``"epe"`` loss."""
    torch.manual_seed(0)
    net = RsPoseNet(backbone, None, sensors="full").train()
    opt = torch.optim.Adam(net.parameters(), lr=1e-4)
    b = _batch(batch_size, width, height)

    def step() -> None:
        opt.zero_grad(set_to_none=True)
        pred = net(b["image"], b["imu"])
        if loss == "pose":
            value = pose_loss(pred, b["row_poses"])
        else:
            value = epe_loss(
                pred,
                b["depth"],
                b["depth_mask"],
                b["flow"],
                b["flow_mask"],
                b["intrinsics"],
                b["lut"],
            )
        value.backward()
        opt.step()

    for _ in range(warmup):
        step()
    start = time.perf_counter()
    for _ in range(steps):
        step()
    return steps * batch_size / (time.perf_counter() - start)


def loader_throughput(
    width: int, height: int, frames: int, workers: int, batch_size: int, epochs: int
) -> dict[str, float]:
    """Samples/s of the processed-data loader on ``frames`` synthetic frames (two sequences)."""
    with tempfile.TemporaryDirectory() as tmp:
        root = Path(tmp)
        write_synthetic_processed(root, seqs=(1, 2), n_frames=frames, size=(width, height))
        dm = ProcessedDataModule(
            root,
            sensors="full",
            test_seqs=[2],
            val_range=[0.0, 0.0],
            batch_size=batch_size,
            num_workers=workers,
        )
        dm.prepare_data()
        dm.setup("fit")
        loader = dm.train_dataloader()
        iterator = iter(loader)
        next(iterator)  # worker start-up and the first batch are not timed
        for _ in iterator:
            pass
        n, start = 0, time.perf_counter()
        for _ in range(epochs):
            for batch in loader:
                n += len(batch["frame"])
        elapsed = time.perf_counter() - start
    return {
        "samples_per_s": n / elapsed,
        "samples": n,
        "workers": workers,
        "batch_size": batch_size,
    }


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure (see the module docstring); returns nested results for ``src.bench``."""
    threads_before = torch.get_num_threads()
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    results: dict[str, Any] = {"train": {}, "torch_threads": torch.get_num_threads()}
    try:
        for (w, h), backbone in zip(cfg.sizes, cfg.backbones, strict=True):
            entry = {
                f"{loss}_samples_per_s": training_throughput(
                    int(w),
                    int(h),
                    str(backbone),
                    int(cfg.batch_size),
                    int(cfg.steps),
                    int(cfg.warmup),
                    loss,
                )
                for loss in ("pose", "epe")
            }
            results["train"][f"{w}x{h}_{backbone}"] = entry
    finally:
        torch.set_num_threads(threads_before)
    lw, lh = (int(x) for x in cfg.loader_size)
    results["loader"] = loader_throughput(
        lw,
        lh,
        int(cfg.loader_frames),
        int(cfg.loader_workers),
        int(cfg.loader_batch_size),
        int(cfg.loader_epochs),
    )
    same_size = [v for k, v in results["train"].items() if k.startswith(f"{lw}x{lh}_")]
    if same_size:
        slowest = min(min(v.values()) for v in same_size)
        results["loader"]["x_training"] = results["loader"]["samples_per_s"] / slowest
    return results
