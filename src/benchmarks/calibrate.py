"""Benchmark ``target=calibrate``: seconds of the calibration (``python -m src.calibrate``) per
stage, on a simulated EuRoC recording (``raw_dir``, recorded when absent):

- ``calibrate``: the whole estimation on every frame (``src.calibration.estimate``), with the
  seconds and share of each stage (``read`` frame decoding, ``track`` corners and Lucas-Kanade,
  ``coarse`` offset / axes search, ``row_delay`` grid, ``refine`` least squares, ``uncertainty``,
  ``windows``);
- ``check``: the estimate of ``src.correct timing=check`` (``check_windows`` blocks of
  ``check_frames`` frames);
- the baseline, in the same run: ``correct_gyro``, ``src.correct method=gyro`` of the same frames
  (reading, undistortion, correction, PNG writing), and ``correct_network`` (``method=network``
  on ``network_frames`` frames): the per-frame costs of the ``timing=auto`` cost model
  (``src.calibration.timing``).

``<run>/x_correct_gyro`` is the run's seconds over the baseline's; ``load_average`` is read before
and after (the machine may be shared). ``real``: the same for each real clip listed (the whole
``src.calibrate`` estimation and ``src.correct method=gyro`` of the same frames, in the same run,
against the clip's ``goal_s``; ``input=<recording>`` with its input keys, given to ``src.bench``,
replaces them: ``src/bench.py`` ``target_config``); with ``results_dir`` the numbers go to
``calibrate_bench.md`` / ``.json`` there (command, commit and machine included).
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from src.benchmarks.provenance import provenance
from src.calibration.estimate import CalibOptions, calibrate_recording
from src.calibration.timing import check_frames
from src.data.recording import open_recording
from src.sim import record_dataset
from src.utils.errors import UserError
from src.utils.io import atomic_write, save_json_atomic

__all__ = ["run"]


def _network_run(seq: Path, frames: int) -> dict[str, float]:
    """Seconds per frame of ``src.correct method=network`` (random-weight ResNet-34 RsPoseNet +
    RsDepthNet at 320 x 256, ``src.benchmarks.correct.random_checkpoints``) on ``frames``
    frames: the per-frame cost of the network methods in the timing=auto cost model."""
    from src.benchmarks.correct import random_checkpoints
    from src.inference.run import correct_config, run_correct

    work = Path(tempfile.mkdtemp(prefix="bench_calibrate_net_"))
    try:
        camera = {"width": 320, "height": 256, "intrinsics": [156.5, 156.5, 159.5, 127.5],
                  "row_delay_s": None}  # fmt: skip
        ck = random_checkpoints(work, camera, "resnet34")
        t0 = time.perf_counter()
        run_correct(correct_config({
            "input": str(seq), "out_dir": str(work / "out"), "method": "network",
            "pose_ckpt": str(ck["pose"]), "depth_ckpt": str(ck["depth"]), "timing": "stated",
            "progress": False, "max_frames": frames, "threads": 1,
        }))  # fmt: skip
        sec = time.perf_counter() - t0
    finally:
        shutil.rmtree(work, ignore_errors=True)
    return {"frames": frames, "seconds": sec, "seconds_per_frame": sec / frames}


def _gyro_seconds(inp: str, args: dict[str, Any]) -> float:
    """Seconds of ``src.correct method=gyro`` on every frame of ``inp`` (PNG frames written)."""
    from src.inference.run import correct_config, run_correct

    work = Path(tempfile.mkdtemp(prefix="bench_calibrate_"))
    try:
        t0 = time.perf_counter()
        run_correct(correct_config({"input": inp, **args, "out_dir": str(work), "method": "gyro",
                                    "timing": "stated", "progress": False}))  # fmt: skip
        return time.perf_counter() - t0
    finally:
        shutil.rmtree(work, ignore_errors=True)


def _real(clip: DictConfig) -> dict[str, Any]:
    """One real clip: the calibration's seconds per stage and ``method=gyro``'s, or why it could
    not be opened."""
    opened = clip.get("open")
    args = OmegaConf.to_container(opened, resolve=True) if opened is not None else {}
    try:
        rec = open_recording(str(clip.input), require_row_delay=False, **args)
    except UserError as err:
        return {"input": str(clip.input), "not_measured": f"{type(err).__name__}: {err}"}
    load0 = os.getloadavg()[0]
    t0 = time.perf_counter()
    cal = calibrate_recording(rec, CalibOptions(), progress=False)
    total = time.perf_counter() - t0
    rec.close()
    gyro_args = dict(args)
    if rec.camera.row_delay_s is None:  # src.correct needs a readout: the estimate's
        gyro_args["row_delay_s"] = cal.row_delay_s or 1e-5
    if rec.camera.T_cam_imu is None:  # and the IMU axes: the estimate's
        gyro_args["T_cam_imu"] = np.asarray(cal.R_cam_imu).tolist()
    base = _gyro_seconds(str(clip.input), gyro_args)
    return {
        "input": str(clip.input), "frames": len(rec), "seconds": total,
        "stages_s": cal.stats["seconds"], "correct_gyro_s": base, "x_correct_gyro": total / base,
        "goal_s": float(clip.goal_s), "met": bool(total <= float(clip.goal_s)),
        "load_average": {"start": load0, "end": os.getloadavg()[0]},
    }  # fmt: skip


def write_results(results: dict[str, Any], cfg: DictConfig) -> list[Path]:
    """``calibrate_bench.md`` / ``.json`` in ``cfg.results_dir``."""
    out = Path(cfg.results_dir)
    out.mkdir(parents=True, exist_ok=True)
    made = provenance()
    cal, gyro = results["calibrate"], results["correct_gyro"]
    lines = [
        "# Seconds of `python -m src.calibrate`, against `src.correct method=gyro` in the same run",
        "",
        f"Written by `{made['command']}` (commit {made['commit']}) on "
        f"{made['machine'].get('cpu')}, {made['machine'].get('cores')} cores, shared; "
        f"{results['threads']} torch thread(s).",
        "",
        "| recording | frames | calibrate (s) | method=gyro, same frames (s) | ratio | goal (s) "
        "| verdict | load average (start, end) | stages (s) |",
        "|---|---|---|---|---|---|---|---|---|",
        f"| simulated {results['raw_resolution']} | {results['frames']} | {cal['seconds']:.1f} | "
        f"{gyro['seconds']:.1f} | {cal['x_correct_gyro']:.2f} | {results['goal']['seconds']:g} "
        f"| {'met' if results['goal']['met'] else 'MISSED'} | "
        f"{results['load_average']['start']:.1f}, {results['load_average']['end']:.1f} | "
        + ", ".join(f"{k} {v:.1f}" for k, v in cal["stages_s"].items()) + " |",
    ]  # fmt: skip
    for name, r in results.get("real", {}).items():
        if "not_measured" in r:
            lines.append(f"| {name} | - | not measured: {r['not_measured']} | | | | | | |")
            continue
        lines.append(
            f"| {name} | {r['frames']} | {r['seconds']:.1f} | {r['correct_gyro_s']:.1f} | "
            f"{r['x_correct_gyro']:.2f} | {r['goal_s']:g} | {'met' if r['met'] else 'MISSED'} | "
            f"{r['load_average']['start']:.1f}, {r['load_average']['end']:.1f} | "
            + ", ".join(f"{k} {v:.1f}" for k, v in r["stages_s"].items()) + " |"
        )  # fmt: skip
    lines += ["", f"The timing=check estimate ({results['check']['frames']} frames): "
              f"{results['check']['seconds']:.1f} s."]  # fmt: skip
    md, js = out / "calibrate_bench.md", out / "calibrate_bench.json"
    atomic_write(md, "\n".join(lines) + "\n")
    save_json_atomic(js, {**made, "results": results}, indent=1, default=str)
    return [md, js]


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure (see the module docstring); returns the numbers, baseline and goal included."""
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    seq = record_dataset(Path(cfg.raw_dir), seqs=(1,), fmt="euroc", progress=False, **sim)[0]
    rec = open_recording(seq)
    threads = torch.get_num_threads()
    torch.set_num_threads(int(cfg.threads))
    load0 = os.getloadavg()[0]
    out: dict[str, Any] = {
        "frames": len(rec),
        "raw_resolution": f"{rec.camera.resolution[0]}x{rec.camera.resolution[1]}",
        "threads": torch.get_num_threads(),
    }
    try:
        t0 = time.perf_counter()
        cal = calibrate_recording(rec, CalibOptions(), progress=False)
        total = time.perf_counter() - t0
        stages = cal.stats["seconds"]
        out["calibrate"] = {
            "seconds": total,
            "stages_s": stages,
            "share": {k: v / total for k, v in stages.items()},
            "model": cal.stats.get("model"),
        }
        frames = check_frames(len(rec), int(cfg.check_windows), int(cfg.check_frames))
        t0 = time.perf_counter()
        calibrate_recording(
            rec, CalibOptions(min_window_pairs=int(cfg.check_frames) - 2), frames=frames,
            progress=False,
        )  # fmt: skip
        out["check"] = {"frames": len(frames), "seconds": time.perf_counter() - t0}
        from src.inference.run import correct_config, run_correct

        work = Path(tempfile.mkdtemp(prefix="bench_calibrate_"))
        try:
            t0 = time.perf_counter()
            run_correct(correct_config({"input": str(seq), "out_dir": str(work), "method": "gyro",
                                        "timing": "stated", "progress": False}))  # fmt: skip
            base = time.perf_counter() - t0
        finally:
            shutil.rmtree(work, ignore_errors=True)
        out["correct_gyro"] = {"seconds": base, "seconds_per_frame": base / len(rec)}
        out["correct_network"] = _network_run(seq, int(cfg.network_frames))
        out["calibrate"]["x_correct_gyro"] = total / base
        out["check"]["x_correct_gyro"] = out["check"]["seconds"] / base
        out["goal"] = {
            "seconds": float(cfg.goal_s),
            "met": bool(total <= float(cfg.goal_s)),
        }
        out["load_average"] = {"start": load0, "end": os.getloadavg()[0]}
        real = cfg.get("real") or {}
        if cfg.get("input"):  # python -m src.bench target=calibrate input=<recording> ...
            own = {"input": str(cfg.input), "open": cfg.get("open") or {}, "goal_s": cfg.goal_s}
            real = {Path(str(cfg.input)).name: OmegaConf.create(own)}
        out["real"] = {str(k): _real(v) for k, v in real.items()}
    finally:
        torch.set_num_threads(threads)
    if cfg.get("results_dir"):
        write_results(out, cfg)
    return out
