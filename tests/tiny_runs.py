"""Real runs of the entry points on tiny data, as subprocesses (the way a user starts them)."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

from tests.conftest import ROOT


def tiny_args(root: Path, sweep_dir: Path) -> list[str]:
    """Overrides of a seconds-long training run on the tiny processed folder ``root``."""
    return [
        "data=tumrs",
        f"data.root={root}",
        "data.test_seqs=[2]",
        "data.num_workers=0",
        "data.batch_size=4",
        "model.backbone=resnet18",
        "model.backbone_weights=null",
        "model.log_images=0",
        "model.phases=[{loss: pose, epochs: 1, lr: 1e-3}, {loss: epe, epochs: 1, lr: 1e-4}]",
        "trainer.max_epochs=2",
        "trainer.accelerator=cpu",
        "extras.print_config=false",
        "callbacks.rich_progress_bar=null",
        f"hydra.sweep.dir={sweep_dir}",
        "torch_threads=1",
    ]


def run_train(args: list[str], timeout: int = 600) -> subprocess.CompletedProcess:
    """`python -m src.train <args>` in the repository; fails the test with its output tail."""
    env = {**os.environ, "WANDB_MODE": "offline", "WANDB_SILENT": "true", "PYTHONUNBUFFERED": "1"}
    out = subprocess.run(
        [sys.executable, "-m", "src.train", *args],
        cwd=ROOT,
        capture_output=True,
        text=True,
        timeout=timeout,
        env=env,
    )
    assert out.returncode == 0, out.stdout[-3000:] + out.stderr[-3000:]
    return out


def job_dirs(sweep_dir: Path) -> list[Path]:
    """The job folders of a multirun folder (``<number>`` or ``<number>_<swept overrides>``), in
    job order."""
    jobs = [p for p in sweep_dir.iterdir() if p.is_dir() and p.name.split("_", 1)[0].isdigit()]
    return sorted(jobs, key=lambda p: int(p.name.split("_", 1)[0]))
