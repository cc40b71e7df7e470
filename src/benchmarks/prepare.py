"""Benchmark ``target=prepare``: speed and memory of the dataset generation (src.data.prepare).

Measured on simulated sequences (recorded into ``cfg.raw_dir`` when absent) processed to 320 x 256:

- **geometry steps** per frame (bidirectional filter + triangulation, GS1 flow, GS1 image) on the
  frames' real DIS flows, wall and CPU time, with 1 and 2 torch threads. Baseline, measured in
  the same run on ``authors_frames`` of the same frames: :func:`authors_style_geometry`, the
  same three computations (bidirectional check, triangulation, RS -> GS1 flow) written as the
  authors' scripts write them, one Python loop iteration per pixel (their cost: ~4 s per frame,
  ``docs/paper.md``); its outputs are compared with ours (``agreement``), so the ratio compares
  the same work.
- **whole pipeline** frames/s (reading, rectification, optical flow, steps 5-8, writing) of
  ``prepare_dataset`` in a fresh process (its two-stage pipeline: the next frame's flow in a
  worker thread beside this frame's geometry; ``torch_threads`` / ``cv2_threads`` each).
- **peak memory** of that process (peak RSS and the tracemalloc peak of Python allocations) for
  two sequence lengths: streaming frame by frame, it must not grow with the length.
- **image correction** (step 7): ``src.correction.correct_image`` against the reference approach
  (the paper authors' rectification: nearest-pixel splatting of the inverted flow, column-wise
  linear interpolation of the holes, ``cv2.remap``;
  :func:`src.evaluation.references.reference_rectify`), frames/s ratio and PSNR / SSIM against
  the *true* GS1 image rendered by the simulator (global shutter at the first row's pose,
  rectified like the pipeline's images).
"""

from __future__ import annotations

import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch

from src.correction import correct_image
from src.data.images import read_gray
from src.data.prepare import RESOLUTION
from src.data.prepare.flow import build_flow
from src.data.prepare.pipeline import FrameProcessor, PrepareOptions
from src.data.processed import open_processed_sequence
from src.data.rectify import build_rectification
from src.data.tumrs import read_sequence
from src.evaluation.pipeline import image_quality
from src.evaluation.references import fill_columns_loop, fill_columns_vectorised, reference_rectify
from src.formats.processed import seq_dir_name
from src.geometry import pose6_to_matrix
from src.sim import SimTruth, record_dataset
from src.sim.renderer import Renderer
from src.sim.textures import texture_bank
from src.sim.truth import truth_gs1_image

__all__ = ["run"]


def authors_style_geometry(
    proc: FrameProcessor, forward: np.ndarray, backward: np.ndarray, poses: np.ndarray
) -> tuple[np.ndarray, np.ndarray]:
    """Steps 5-6 of one frame with a Python loop over the pixels (the authors' scripts' way).

    The same computation as :meth:`src.data.prepare.pipeline.FrameProcessor.geometry`'s filter,
    triangulation and GS1 flow (the bidirectional check with bilinear reads, the DLT depth along
    each pixel's scan-line pose, the projection into GS1), one pixel at a time in plain Python
    arithmetic: the per-pixel baseline the speed ratio is measured against.

    Args:
        proc: the frame processor (rectification, intrinsics, LUT, validity masks).
        forward, backward: ``(H, W, 2)`` flows RS -> GS0 and GS0 -> RS.
        poses: ``(H, 6)`` row poses of the frame.

    Returns:
        ``(depth (H, W), flow (H, W, 2))`` float64, NaN = unknown.
    """
    h, w = proc.lut.shape
    # plain Python numbers per pixel (lists, floats): the lean form of a per-pixel loop, so that
    # the ratio is not flattered by slow small-array numpy calls
    fw = np.asarray(forward, np.float64).tolist()
    bw = np.asarray(backward, np.float64).tolist()
    lut = proc.lut.numpy().tolist()
    valid_rs = proc.valid_rs.numpy().tolist()
    valid_gs0 = proc.valid_gs0.numpy().astype(np.float64).tolist()
    fx, fy, cx, cy = proc.k_rs[0].tolist()
    gx, gy, gcx, gcy = proc.k_gs0[0].tolist()
    pose4 = pose6_to_matrix(torch.from_numpy(np.asarray(poses, np.float64)))
    rows = (proc.T_rig @ pose4)[:, :3, :].reshape(-1, 12).tolist()  # rig x row pose, [R | t]
    row_poses = pose4[:, :3, :].reshape(-1, 12).tolist()
    cos_min = math.cos(math.radians(proc.opts.min_parallax_deg))
    thr = proc.opts.consistency_px
    depth = np.full((h, w), np.nan)
    flow = np.full((h, w, 2), np.nan)

    def bilinear(img, u, v):
        u0, v0 = min(int(u), w - 2), min(int(v), h - 2)
        a, b = u - u0, v - v0
        r0, r1 = img[v0], img[v0 + 1]
        return (
            (1 - a) * (1 - b),
            a * (1 - b),
            (1 - a) * b,
            a * b,
            r0[u0],
            r0[u0 + 1],
            r1[u0],
            r1[u0 + 1],
        )

    for v in range(h):
        for u in range(w):
            if not valid_rs[v][u]:
                continue
            du, dv = fw[v][u]
            u0, v0 = u + du, v + dv
            if not (0 <= u0 <= w - 1 and 0 <= v0 <= h - 1):
                continue
            w00, w01, w10, w11, p00, p01, p10, p11 = bilinear(bw, u0, v0)
            bu = w00 * p00[0] + w01 * p01[0] + w10 * p10[0] + w11 * p11[0]
            bv = w00 * p00[1] + w01 * p01[1] + w10 * p10[1] + w11 * p11[1]
            if math.hypot(du + bu, dv + bv) >= thr:
                continue
            w00, w01, w10, w11, g00, g01, g10, g11 = bilinear(valid_gs0, u0, v0)
            if w00 * g00 + w01 * g01 + w10 * g10 + w11 * g11 <= 0.999:
                continue
            r00, r01, r02, tx, r10, r11, r12, ty, r20, r21, r22, tz = rows[lut[v][u]]
            f0, f1 = (u - cx) / fx, (v - cy) / fy  # f = K_rs^-1 [u, v, 1], z = 1
            m0, m1 = (u0 - gcx) / gx, (v0 - gcy) / gy
            a0 = r00 * f0 + r01 * f1 + r02
            a1 = r10 * f0 + r11 * f1 + r12
            a2 = r20 * f0 + r21 * f1 + r22
            c0, c1 = a0 - m0 * a2, a1 - m1 * a2
            e0, e1 = tx - m0 * tz, ty - m1 * tz
            cc = c0 * c0 + c1 * c1
            if cc == 0.0:
                continue
            d = -(c0 * e0 + c1 * e1) / cc
            cos_par = (a0 * m0 + a1 * m1 + a2) / math.sqrt(
                (a0 * a0 + a1 * a1 + a2 * a2) * (m0 * m0 + m1 * m1 + 1.0)
            )
            if not (math.isfinite(d) and cos_par < cos_min and d > 0 and d * a2 + tz > 0):
                continue
            depth[v, u] = d
            q00, q01, q02, qx, q10, q11, q12, qy, q20, q21, q22, qz = row_poses[lut[v][u]]
            x0 = d * (q00 * f0 + q01 * f1 + q02) + qx
            x1 = d * (q10 * f0 + q11 * f1 + q12) + qy
            x2 = d * (q20 * f0 + q21 * f1 + q22) + qz
            flow[v, u] = (fx * x0 / x2 + cx - u, fy * x1 / x2 + cy - v)
    return depth, flow


def _authors_style_timing(proc: FrameProcessor, inputs, frames: int) -> dict[str, Any]:
    """Per-pixel baseline vs ours (filter + triangulation + GS1 flow) on the same frames."""
    inputs = inputs[:frames]
    t0 = time.perf_counter()
    theirs = [authors_style_geometry(proc, fw, bw, poses) for _, fw, bw, poses in inputs]
    base_s = (time.perf_counter() - t0) / len(inputs)
    torch.set_num_threads(1)
    proc.seconds.clear()
    ours = [proc.geometry(rs, fw, bw, poses) for rs, fw, bw, poses in inputs]
    ours_s = (proc.seconds["triangulate"] + proc.seconds["gs1_flow"]) / len(inputs)
    agree, known = 0, 0
    for (d_a, f_a), (d_o, f_o, _, _) in zip(theirs, ours, strict=True):
        both = np.isfinite(d_a) & np.isfinite(d_o)
        known += int((np.isfinite(d_a) | np.isfinite(d_o)).sum())
        close = np.abs(d_a[both] - d_o[both]) <= 1e-6 * d_o[both]
        close &= np.linalg.norm(f_a[both] - f_o[both], axis=-1) <= 1e-6
        agree += int(close.sum())
    return {
        "frames": len(inputs),
        "authors_style_s_per_frame": base_s,
        "ours_ms_per_frame": 1e3 * ours_s,
        "speedup": base_s / ours_s,
        # share of the pixels with a depth in either result where both agree (1e-6)
        "agreement": agree / max(known, 1),
    }


def _recording(root: Path, frames: int, cfg) -> Path:
    """A simulated recording of ``frames`` frames (made once; idempotent)."""
    record_dataset(
        root,
        seqs=(1,),
        frames=frames,
        seed=int(cfg.seed),
        raw_resolution=tuple(cfg.raw_resolution),
        progress=False,
        workers=int(cfg.record_workers),
    )
    return root


def _child_run(raw: Path, out: Path, torch_threads: int, cv2_threads: int) -> dict[str, Any]:
    """One prepare run in a fresh process (``src.benchmarks.prepare_child``): its timings and
    peak memory."""
    res = subprocess.run(
        [
            sys.executable,
            "-m",
            "src.benchmarks.prepare_child",
            str(raw),
            str(out),
            str(torch_threads),
            str(cv2_threads),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if res.returncode != 0:
        raise RuntimeError(f"prepare benchmark child failed:\n{res.stderr[-4000:]}")
    return json.loads(res.stdout.strip().splitlines()[-1])


def _geometry_timing(proc: FrameProcessor, inputs, threads: int, repeats: int) -> dict[str, Any]:
    torch.set_num_threads(threads)
    for rs, fw, bw, poses in inputs[:2]:  # warm-up
        proc.geometry(rs, fw, bw, poses)
    proc.seconds.clear()
    wall0, cpu0 = time.perf_counter(), time.process_time()
    for _ in range(repeats):
        for rs, fw, bw, poses in inputs:
            proc.geometry(rs, fw, bw, poses)
    n = repeats * len(inputs)
    wall = (time.perf_counter() - wall0) / n
    cpu = (time.process_time() - cpu0) / n
    steps = {k: 1e3 * v / n for k, v in proc.seconds.items()}
    return {
        # the geometry steps: filter + triangulation, GS1 flow, GS1 image (not step 8)
        "geometry_ms_per_frame_wall": sum(v for k, v in steps.items() if k != "cv_flow"),
        "all_steps_5_to_8_ms_per_frame_wall": 1e3 * wall,
        "all_steps_5_to_8_ms_per_frame_cpu": 1e3 * cpu,
        "step_ms_wall": steps,
    }


def run(cfg) -> dict[str, Any]:
    """Measure (see module docstring); returns the numbers and the pass criteria."""
    root = Path(cfg.raw_dir)
    lengths = sorted(int(x) for x in cfg.lengths)
    raws = {n: _recording(root / f"len{n}", n, cfg) for n in lengths}
    threads = int(cfg.threads)
    results: dict[str, Any] = {
        "raw_resolution": "x".join(str(x) for x in cfg.raw_resolution),
        "size": "320x256",
        "cpu_count": os.cpu_count(),
        "load_average_1min_at_start": os.getloadavg()[0],
    }

    # whole pipeline and memory, fresh processes, two sequence lengths
    Path(cfg.out_dir).mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=cfg.out_dir) as tmp:
        return _measure(cfg, raws, lengths, threads, Path(tmp), results)


def _measure(cfg, raws, lengths, threads, out_root: Path, results: dict) -> dict[str, Any]:
    longest = raws[lengths[-1]]
    pipeline = {}
    for n, raw in raws.items():
        pipeline[f"{n}_frames"] = _child_run(
            raw, out_root / f"len{n}", int(cfg.torch_threads), int(cfg.cv2_threads)
        )
    results["pipeline"] = pipeline
    first, last = pipeline[f"{lengths[0]}_frames"], pipeline[f"{lengths[-1]}_frames"]
    results["memory_growth_mb"] = {
        "peak_rss": last["peak_rss_mb"] - first["peak_rss_mb"],
        "tracemalloc_peak": last["tracemalloc_peak_mb"] - first["tracemalloc_peak_mb"],
    }

    # geometry steps on real frames (flows computed once, outside the timing)
    raw = read_sequence(longest / "dataset-seq1")
    rect = build_rectification(raw.calib, RESOLUTION)
    proc = FrameProcessor(rect, build_flow({"method": "dis"}), PrepareOptions())
    processed = open_processed_sequence(out_root / f"len{lengths[-1]}" / seq_dir_name(1))
    poses = np.load(processed.file("row_poses"))
    k = min(int(cfg.geometry_frames), len(raw.frame_ns))
    size = tuple(raw.calib.cam1.resolution)
    inputs, rs_imgs = [], []
    for i in range(k):
        rs, gs0 = proc.rectify(
            read_gray(raw.cam1_images[i], size), read_gray(raw.cam0_images[i], size)
        )
        fw, bw = proc.flow.pair(rs, gs0)
        inputs.append((rs, fw, bw, poses[i]))
        rs_imgs.append(rs)
    geometry = {
        f"{t}_threads": _geometry_timing(proc, inputs, t, int(cfg.repeats))
        for t in sorted({1, threads})
    }
    results["geometry"] = geometry
    best = min(g["geometry_ms_per_frame_wall"] for g in geometry.values())
    # the per-pixel baseline, measured now on the same frames (1 torch thread for ours)
    results["geometry_vs_authors_style"] = _authors_style_timing(
        proc, inputs, int(cfg.authors_frames)
    )

    # image correction vs the reference, scored against the rendered GS1 truth
    torch.set_num_threads(1)
    truth = SimTruth.load(longest / "dataset-seq1")
    renderer = Renderer(truth.scene, texture_bank(), truth.rig.cam1)
    m = min(int(cfg.correction_frames), k)
    gs_true = np.stack(
        [truth_gs1_image(truth, rect, renderer, int(raw.frame_ns[i])) for i in range(m)]
    )
    flows = np.stack([processed.flow(i) for i in range(m)])
    rs = np.stack(rs_imgs[:m])
    corr: dict[str, Any] = {"frames": m}
    reps = int(cfg.repeats)

    def fps_of(fn) -> tuple[float, np.ndarray]:
        out = fn()
        t0 = time.perf_counter()
        for _ in range(reps):
            fn()
        return m * reps / (time.perf_counter() - t0), out

    fps_ref, img_ref = fps_of(
        lambda: np.stack(
            [reference_rectify(r, f, fill_columns_loop) for r, f in zip(rs, flows, strict=True)]
        )
    )
    fps_vec, img_vec = fps_of(
        lambda: np.stack(
            [
                reference_rectify(r, f, fill_columns_vectorised)
                for r, f in zip(rs, flows, strict=True)
            ]
        )
    )
    rs_t, fl_t = torch.from_numpy(rs), torch.from_numpy(flows)
    batch = int(cfg.correction_batch)

    def ours() -> np.ndarray:
        with torch.inference_mode():
            outs = [
                correct_image(rs_t[i : i + batch], fl_t[i : i + batch]) for i in range(0, m, batch)
            ]
        return torch.cat(outs).numpy()

    fps_ours, img_ours = fps_of(ours)
    gs_t = torch.from_numpy(gs_true)
    for name, images, fps in (
        ("reference_authors (splat + column interp + remap)", img_ref, fps_ref),
        ("reference_vectorised", img_vec, fps_vec),
        ("ours (src.correction)", img_ours, fps_ours),
        ("input RS (no correction)", rs, float("nan")),
    ):
        psnr, ssim = image_quality(torch.from_numpy(np.ascontiguousarray(images)), gs_t)
        corr[name] = {"fps": fps, "psnr_db": float(psnr.mean()), "ssim": float(ssim.mean())}
    corr["speedup_vs_reference"] = fps_ours / fps_ref
    corr["speedup_vs_reference_vectorised"] = fps_ours / fps_vec
    results["correction"] = corr

    ref = corr["reference_authors (splat + column interp + remap)"]
    ok = corr["ours (src.correction)"]
    results["targets"] = {
        "geometry<=30ms/frame": bool(best <= 30.0),
        "pipeline>=10fps": bool(last["frames_per_s"] >= 10.0),
        "memory_flat(<20MB growth)": bool(results["memory_growth_mb"]["peak_rss"] < 20.0),
        "correction>=5x reference": bool(corr["speedup_vs_reference"] >= 5.0),
        "correction psnr>=reference": bool(ok["psnr_db"] >= ref["psnr_db"]),
        "correction ssim>=reference": bool(ok["ssim"] >= ref["ssim"]),
    }
    cv2.setNumThreads(-1)
    return results
