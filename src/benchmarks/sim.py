"""Simulator benchmark (``python -m src.bench target=sim``): recording speed and input EPE.

Recording speed: frames per second of ``record`` (both cameras rendered and written as PNG, text
files and planning included) at each raw resolution, in one process (``threads`` torch threads;
wall clock and per CPU second) and with ``workers`` processes (wall clock, worker start-up
included); a 1-frame recording first warms the caches up.
Input EPE: mean ``|RS -> GS1 flow|`` at 320 x 256 scale (``SimTruth.input_epe``) per motion preset,
averaged over ``epe_seqs`` sequences.
"""

from __future__ import annotations

import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch

from src.sim.config import SimConfig
from src.sim.record import plan_sequence, record
from src.sim.textures import texture_bank

__all__ = ["run"]


def _fps(resolution, frames: int, workers: int, cfg) -> tuple[float, float]:
    """``(wall, cpu)`` frames/s of recording ``frames`` frames after a 1-frame warm-up run.

    ``cpu`` divides by this process's CPU time (meaningful with one process): the rate on a
    core of its own, whatever else the machine is doing.
    """
    with tempfile.TemporaryDirectory() as tmp:
        base = dict(
            seqs=[1], seed=int(cfg.seed), preset=str(cfg.preset), raw_resolution=list(resolution),
            progress=False, threads=int(cfg.threads), workers=workers,
        )  # fmt: skip
        warm = SimConfig.from_mapping({**base, "frames": 1, "out_dir": str(Path(tmp) / "warm")})
        record(warm)
        timed = SimConfig.from_mapping({**base, "frames": frames, "out_dir": str(Path(tmp) / "t")})
        t0, c0 = time.perf_counter(), time.process_time()
        record(timed)
        return frames / (time.perf_counter() - t0), frames / (time.process_time() - c0)


def run(cfg) -> dict[str, Any]:
    """Measure; returns ``{"fps": {...}, "input_epe_px": {...}}``."""
    texture_bank()  # built once per process, not part of a recording's cost
    out: dict[str, Any] = {"fps": {}, "input_epe_px": {}}
    frames = int(cfg.frames)
    for w, h in cfg.resolutions:
        key = f"{w}x{h}"
        wall, cpu = _fps((w, h), frames, 1, cfg)
        out["fps"][f"{key}_1proc"] = wall
        out["fps"][f"{key}_1proc_per_cpu_second"] = cpu
        if int(cfg.workers) > 1:
            n = max(frames, 8 * int(cfg.workers))
            out["fps"][f"{key}_{int(cfg.workers)}proc"] = _fps((w, h), n, int(cfg.workers), cfg)[0]
    threads = torch.get_num_threads()
    torch.set_num_threads(int(cfg.threads))
    # planning checks any recording already in out_dir: plan in a folder of the benchmark's own,
    # never in the simulator's default (data/sim_raw may hold a recording made otherwise)
    with tempfile.TemporaryDirectory() as tmp:
        try:
            for preset in cfg.epe_presets:
                sim = SimConfig.from_mapping(
                    dict(preset=str(preset), frames=int(cfg.epe_frames), raw_resolution=[640, 512],
                         seed=int(cfg.seed), out_dir=str(Path(tmp) / str(preset)))
                )  # fmt: skip
                vals = [
                    plan_sequence(sim, seq).truth.input_epe(stride=int(cfg.epe_stride))
                    for seq in range(1, int(cfg.epe_seqs) + 1)
                ]
                out["input_epe_px"][str(preset)] = float(np.mean(vals))
        finally:
            torch.set_num_threads(threads)
    return out
