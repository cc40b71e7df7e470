"""Benchmark ``target=threads``: the CPU thread defaults of ``python -m src.correct``, measured on
an idle machine and under load.

For each run (``torch``: ``method=network`` with random-weight checkpoints in PyTorch; ``onnx``:
their ONNX exports in onnxruntime; ``gyro``: ``method=gyro``) and each thread count (``threads``,
default ``1``, one core less than the machine, all its cores), the end-to-end frames/s of the real
stream (``src.inference.stream.correct_recording``: reading, undistorting and PNG writing in their
worker threads) on a simulated EuRoC recording, after an untimed warm-up run, in two conditions:

- ``idle``: nothing started by the bench (other jobs of the machine go on: the load average is
  recorded before and after, and an idle number is only idle when it is low);
- ``load``: ``load_procs`` busy-loop processes (a ``python -c`` counting loop, default one per
  core the process may use) run at the same priority for the whole condition, so that "a machine
  busy with other jobs" is reproducible.

Results per condition and run: ``threads_<n>`` frames/s, ``best`` (the fastest count),
``default`` (what ``src.inference.run.default_threads`` picks) and ``default_x_best`` (the
default's frames/s over the best one's, measured in the same run: 1.0 when the default is the
best). ``default_ok`` says whether the default is within ``tolerance`` of the best everywhere.
"""

from __future__ import annotations

import os
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from src.benchmarks.correct import random_checkpoints
from src.benchmarks.provenance import provenance
from src.data.recording import open_recording
from src.data.undistort import build_undistortion
from src.inference.backends import load_network
from src.inference.model_export import export_checkpoint
from src.inference.run import default_threads, usable_cores
from src.inference.stream import CorrectOptions, correct_recording
from src.sim import record_dataset
from src.utils.io import atomic_write, save_json_atomic

__all__ = ["busy_processes", "run", "write_results"]

# a busy loop that ends by itself when the bench that started it is gone (killed, crashed)
_BUSY = """
import os
parent = os.getppid()
i = 0
while True:
    i += 1
    if i % 2_000_000 == 0 and os.getppid() != parent:
        break
"""


def busy_processes(n: int) -> list[subprocess.Popen]:
    """Start ``n`` busy-loop processes (stop them with :func:`stop`; they also end within a
    fraction of a second of their parent's death)."""
    return [subprocess.Popen([sys.executable, "-c", _BUSY]) for _ in range(n)]


def stop(procs: list[subprocess.Popen]) -> None:
    for p in procs:
        p.terminate()
    for p in procs:
        p.wait()


def _loadavg() -> float | None:
    try:
        return float(Path("/proc/loadavg").read_text().split()[0])
    except (OSError, ValueError, IndexError):
        return os.getloadavg()[0] if hasattr(os, "getloadavg") else None


def _fps(rec, und, work: Path, tag: str, method: str, nets: dict, cfg: DictConfig) -> float:
    base = dict(method=method, batch_size=int(cfg.batch_size), device="cpu", progress=False)
    warm = CorrectOptions(**base, max_frames=int(cfg.warmup_frames))
    correct_recording(rec, work / f"{tag}_warm", und, warm, **nets)
    summary = correct_recording(rec, work / tag, und, CorrectOptions(**base), **nets)
    return float(summary["fps"]["total"])


def write_results(results: dict[str, Any], cfg: DictConfig) -> list[Path]:
    """``threads.md`` / ``threads.json`` in ``cfg.results_dir``: frames/s per condition, run and
    thread count, the best count, the default's share of it, the load, command, commit, machine."""
    out = Path(cfg.results_dir)
    out.mkdir(parents=True, exist_ok=True)
    made = provenance()
    counts = results["thread_counts"]
    lines = [
        "# CPU thread defaults of `python -m src.correct`, idle and under load",
        "",
        f"Written by `{made['command']}` (commit {made['commit']}) on "
        f"{made['machine'].get('cpu')} ({results['cores']} cores usable). End-to-end frames/s "
        f"of the stream (reading, undistorting and PNG writing in worker threads) on a simulated "
        f"{results['raw_resolution']} EuRoC recording of {results['frames']} frames; networks "
        f"(random-weight {results['backbone']} RsPoseNet + RsDepthNet) at {results['size']}. "
        f"`load`: {results['load_procs']} busy-loop processes started by the bench. `default`: "
        "the count `src.inference.run.default_threads` picks; `default / best`: its frames/s "
        "over the best count's, in the same run.",
        "",
        "| condition | run | " + " | ".join(f"{n} thread{'s' * (n > 1)}" for n in counts)
        + " | best | default | default / best | load average (before, after) |",
        "|---|---|" + "---|" * len(counts) + "---|---|---|---|",
    ]  # fmt: skip
    for condition in cfg.conditions:
        res = results[condition]
        for name in cfg.runs:
            r = res[name]
            cells = [f"{r[f'threads_{n}']:.2f}" for n in counts]
            lines.append(
                f"| {condition} | {name} | " + " | ".join(cells) + f" | {r['best']} | "
                f"{r['default']} | {r['default_x_best']:.2f} | "
                f"{res['loadavg_before']}, {res['loadavg_after']} |"
            )
    verdict = "within" if results["default_ok"] else "NOT within"
    lines += ["", f"The default is {verdict} {100 * results['tolerance']:.0f} % of the best "
              "count everywhere (`default_ok`)."]  # fmt: skip
    md, js = out / "threads.md", out / "threads.json"
    atomic_write(md, "\n".join(lines) + "\n")
    save_json_atomic(js, {**made, "results": results}, indent=1, default=str)
    return [md, js]


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure (see the module docstring); returns the numbers and the defaults' standing."""
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    seq = record_dataset(Path(cfg.raw_dir), seqs=(1,), fmt="euroc", progress=False, **sim)[0]
    rec = open_recording(seq)
    size = (int(cfg.size[0]), int(cfg.size[1]))
    und = build_undistortion(rec.camera, size)
    cores = usable_cores()
    counts = cfg.get("threads") or [1, cores - 1, cores]
    counts = sorted({max(1, int(n)) for n in counts})
    n_busy = int(cfg.load_procs) if cfg.get("load_procs") else cores
    runs = list(cfg.runs)
    results: dict[str, Any] = {
        "cores": cores,
        "load_procs": n_busy,
        "frames": len(rec),
        "size": f"{size[0]}x{size[1]}",
        "raw_resolution": f"{rec.camera.resolution[0]}x{rec.camera.resolution[1]}",
        "backbone": str(cfg.backbone),
        "thread_counts": counts,
    }
    saved = torch.get_num_threads()
    work = Path(tempfile.mkdtemp(prefix="bench_threads_"))
    ok = True
    try:
        ckpts = random_checkpoints(work, und.camera_spec(), str(cfg.backbone))
        files = {"torch": ckpts}
        if "onnx" in runs:
            for kind in ("pose", "depth"):
                export_checkpoint(ckpts[kind], "onnx", work / f"{kind}.onnx")
            files["onnx"] = {kind: work / f"{kind}.onnx" for kind in ("pose", "depth")}
        for condition in cfg.conditions:
            procs = busy_processes(n_busy) if condition == "load" else []
            try:
                time.sleep(float(cfg.settle_s) if procs else 0.0)
                res: dict[str, Any] = {"loadavg_before": _loadavg()}
                for name in runs:
                    method = "gyro" if name == "gyro" else "network"
                    default = default_threads(method, None if name == "gyro" else name, cores)
                    fps: dict[str, float] = {}
                    for n in sorted({*counts, default}):
                        torch.set_num_threads(n)
                        nets = {}
                        if method == "network":
                            nets = {k: load_network(files[name][k], k, f"{k}_ckpt", threads=n)
                                    for k in ("pose", "depth")}  # fmt: skip
                        tag = f"{condition}_{name}_{n}"
                        fps[f"threads_{n}"] = _fps(rec, und, work, tag, method, nets, cfg)
                    best = max(counts, key=lambda n: fps[f"threads_{n}"])
                    ratio = fps[f"threads_{default}"] / fps[f"threads_{best}"]
                    ok &= ratio >= 1.0 - float(cfg.tolerance)
                    res[name] = {**fps, "best": best, "default": default, "default_x_best": ratio}
                res["loadavg_after"] = _loadavg()
            finally:
                stop(procs)
            results[condition] = res
        results["default_ok"] = bool(ok)
        results["tolerance"] = float(cfg.tolerance)
        if cfg.get("results_dir"):
            results["results_files"] = [str(f) for f in write_results(results, cfg)]
    finally:
        shutil.rmtree(work, ignore_errors=True)
        torch.set_num_threads(saved)
    return results
