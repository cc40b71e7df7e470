"""Verification of a processed simulated sequence against the simulator's exact truth.

For every rectified cam1 pixel ``(u, v)`` the truth is made independently of the pipeline's
estimates (no optical flow, no spline, no LUT rounding): its ray ``R_rect^T K^-1 [u, v, 1]`` is
cast into the simulated scene from the true cam1 pose at the pixel's exact raw-row time
(``t_frame + raw_row * row_delay``, the unrounded raw row of the rectification map), which gives
the true z-depth; the hit point projected into the rectified cam1 at the frame time (GS1) gives the
true RS -> GS1 flow. A few frames also get the true GS1 image (rendered global-shutter at the
first row's pose, rectified like the pipeline's images) for PSNR / SSIM of ``images_gs``, measured
as the evaluation measures them (:func:`src.evaluation.metrics.image_quality`). The truth helpers
are the simulator's (:func:`src.sim.truth.truth_frame`, :func:`src.sim.truth.truth_gs1_image`).

The report (``verify_report.md`` + ``verify_report.json`` in the processed root) gives per
sequence: depth relative error (median, mean), GS1-flow error vs the exact flow (mean, p95), share
of pixels with ground truth, and the Table 1 quantities (input EPE = mean |flow| of the RS image,
EPE of the constant-velocity variant), next to the targets.
"""

from __future__ import annotations

import json
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import numpy as np
import torch

from src.data.processed import open_processed_sequence
from src.data.rectify import build_rectification
from src.data.tumrs import find_sequences, read_sequence
from src.evaluation.metrics import image_quality
from src.formats.processed import SPEC_FRAME_KINDS, seq_dir_name
from src.sim.renderer import Renderer
from src.sim.textures import texture_bank
from src.sim.truth import SimTruth, truth_frame, truth_gs1_image
from src.utils.errors import InputNotFoundError
from src.utils.io import save_text_atomic
from src.utils.tables import markdown_table

__all__ = ["IMAGE_MARGIN", "TARGETS", "verify_dataset", "verify_sequence"]

IMAGE_MARGIN = 8
"""Border (px) left out of the PSNR / SSIM of the GS1 images (no truth at the rectified edge)."""
TARGETS = {
    "gs1_flow_error_mean_px": ("<=", 0.1),
    "depth_rel_error_median": ("<=", 0.05),
    "gt_pixel_share": (">=", 0.60),
}
# the processed size (W, H) the targets are set for: the paper's
TARGET_RESOLUTION = (320, 256)


def _stats(values: np.ndarray) -> dict[str, float]:
    if values.size == 0:
        return {"mean": float("nan"), "median": float("nan"), "p95": float("nan")}
    return {
        "mean": float(np.mean(values)),
        "median": float(np.median(values)),
        "p95": float(np.percentile(values, 95)),
    }


def verify_sequence(
    raw_seq_dir: str | Path, processed_seq_dir: str | Path, image_frames: int = 2
) -> dict[str, Any]:
    """Compare one processed sequence with its simulator truth.

    Args:
        raw_seq_dir: the simulated ``dataset-seqN`` folder (with ``sim/``).
        processed_seq_dir: its processed ``seq<NN>`` folder.
        image_frames: frames (evenly spread) that also get PSNR / SSIM of ``images_gs`` against a
            rendered GS1 truth (rendering is the slow part; 0 = none).

    Returns:
        The measured numbers (see module docstring), JSON-ready.
    """
    seq = open_processed_sequence(processed_seq_dir, (*SPEC_FRAME_KINDS, "flows_rs2gs_cv"))
    meta = seq.meta
    if meta is None:
        raise InputNotFoundError(f"{seq.cam_dir}: no prepare_meta.json (not made by src.prepare?)")
    raw = read_sequence(raw_seq_dir, row_delay_s=meta["options"]["row_delay_s"])
    truth = SimTruth.load(raw_seq_dir)
    w, h = meta["resolution"]
    rect = build_rectification(
        raw.calib, (w, h), meta["options"]["balance"], meta["options"]["fov_scale"]
    )
    frame_index = seq.pose_w_cam1[:, 0].astype(int)
    n = len(frame_index)
    depth_rel, flow_err, cv_err_true = [], [], []
    input_epe, input_epe_true, cv_epe, shares = [], [], [], []
    for i, j in enumerate(frame_index):
        depth = seq.depth(i).astype(np.float64)
        flow = seq.flow(i).astype(np.float64)
        flow_cv = seq.flow_cv(i).astype(np.float64)
        d_true, f_true = truth_frame(truth, rect, int(raw.frame_ns[j]))
        known = np.isfinite(depth) & np.isfinite(d_true) & (d_true > 0)
        shares.append(float(known.mean()))
        depth_rel.append(np.abs(depth[known] / d_true[known] - 1.0))
        flow_err.append(np.linalg.norm(flow[known] - f_true[known], axis=-1))
        cv_err_true.append(np.linalg.norm(flow_cv[known] - f_true[known], axis=-1))
        if known.any():
            input_epe.append(float(np.linalg.norm(flow[known], axis=-1).mean()))
            cv_epe.append(float(np.linalg.norm(flow_cv[known] - flow[known], axis=-1).mean()))
        input_epe_true.append(float(np.linalg.norm(f_true, axis=-1).mean()))
    images: dict[str, Any] = {}
    if image_frames > 0 and n:
        renderer = Renderer(truth.scene, texture_bank(), truth.rig.cam1)
        gts, ours, rss = [], [], []
        for i in np.unique(np.linspace(0, n - 1, min(image_frames, n)).round().astype(int)):
            gts.append(truth_gs1_image(truth, rect, renderer, int(raw.frame_ns[frame_index[i]])))
            ours.append(seq.image_gs(int(i)))
            rss.append(seq.image(int(i)))
        m = (slice(None), slice(IMAGE_MARGIN, -IMAGE_MARGIN), slice(IMAGE_MARGIN, -IMAGE_MARGIN))
        gt = torch.from_numpy(np.stack(gts))[m]
        # the evaluation's PSNR / SSIM (torchmetrics), so that the numbers compare with src.eval's
        psnr, ssim = image_quality(torch.from_numpy(np.stack(ours))[m], gt)
        psnr_rs, ssim_rs = image_quality(torch.from_numpy(np.stack(rss))[m], gt)
        images = {
            "frames": len(gts),
            "psnr_gs1": float(np.mean(psnr)),
            "ssim_gs1": float(np.mean(ssim)),
            "psnr_rs_input": float(np.mean(psnr_rs)),
            "ssim_rs_input": float(np.mean(ssim_rs)),
        }
    d = _stats(np.concatenate(depth_rel) if depth_rel else np.zeros(0))
    f = _stats(np.concatenate(flow_err) if flow_err else np.zeros(0))
    c = _stats(np.concatenate(cv_err_true) if cv_err_true else np.zeros(0))
    return {
        "frames": n,
        "resolution": [int(w), int(h)],
        "depth_rel_error_median": d["median"],
        "depth_rel_error_mean": d["mean"],
        "gs1_flow_error_mean_px": f["mean"],
        "gs1_flow_error_p95_px": f["p95"],
        "gt_pixel_share": float(np.mean(shares)) if shares else float("nan"),
        "table1_input_epe_px": float(np.mean(input_epe)) if input_epe else float("nan"),
        "table1_input_epe_exact_px": float(np.mean(input_epe_true)) if n else float("nan"),
        "table1_cv_epe_px": float(np.mean(cv_epe)) if cv_epe else float("nan"),
        "cv_flow_error_vs_exact_mean_px": c["mean"],
        "images": images,
    }


def _verdict(name: str, value: float) -> str:
    op, target = TARGETS[name]
    ok = value <= target if op == "<=" else value >= target
    return f"{'met' if ok else 'MISSED'} ({op} {target:g})"


def report_markdown(results: dict[int, dict[str, Any]]) -> str:
    """The Markdown report of :func:`verify_dataset`'s results."""
    lines = [
        "# Processed data vs simulator truth",
        "",
        "Depth and GS1 flow over the pixels with a ground-truth depth; Table 1 quantities as in",
        "the paper (input EPE = mean |flow| of the RS image; CV EPE = constant-velocity flow vs",
        "GS1 flow).",
        "",
    ]
    rows = [
        ("frames", "frames", "{:d}"),
        ("depth relative error, median", "depth_rel_error_median", "{:.4f}"),
        ("depth relative error, mean", "depth_rel_error_mean", "{:.4f}"),
        ("GS1-flow error vs exact, mean (px)", "gs1_flow_error_mean_px", "{:.4f}"),
        ("GS1-flow error vs exact, p95 (px)", "gs1_flow_error_p95_px", "{:.4f}"),
        ("share of pixels with ground truth", "gt_pixel_share", "{:.3f}"),
        ("Table 1: input EPE (px)", "table1_input_epe_px", "{:.3f}"),
        ("Table 1: input EPE, exact flow (px)", "table1_input_epe_exact_px", "{:.3f}"),
        ("Table 1: EPE of constant-velocity GT (px)", "table1_cv_epe_px", "{:.3f}"),
        ("CV flow error vs exact, mean (px)", "cv_flow_error_vs_exact_mean_px", "{:.3f}"),
    ]
    seqs = sorted(results)
    table = []
    for label, key, f in rows:
        verdict = ""
        if key in TARGETS:
            verdict = ", ".join(f"seq{s:02d} {_verdict(key, results[s][key])}" for s in seqs)
        table.append([label, *(f.format(results[s][key]) for s in seqs), verdict])
    img_rows = [
        ("GS1 image PSNR vs rendered GS1 (dB)", "psnr_gs1"),
        ("GS1 image SSIM", "ssim_gs1"),
        ("RS input PSNR vs rendered GS1 (dB)", "psnr_rs_input"),
        ("RS input SSIM", "ssim_rs_input"),
    ]
    if any(results[s]["images"] for s in seqs):
        for label, key in img_rows:
            vals = [
                f"{results[s]['images'][key]:.3f}" if results[s]["images"] else "-" for s in seqs
            ]
            table.append([label, *vals, ""])
    header = ["quantity", *(f"seq{s:02d}" for s in seqs), "target"]
    lines.append(markdown_table(header, table))
    sizes = sorted({tuple(results[s].get("resolution", TARGET_RESOLUTION)) for s in seqs})
    if any(size != TARGET_RESOLUTION for size in sizes):
        tw, th = TARGET_RESOLUTION
        lines += [
            "",
            f"The targets are set for {tw} x {th} images; these are "
            + ", ".join(f"{w} x {h}" for w, h in sizes)
            + ". Triangulated depth gets coarser with the pixels (its relative error grows at a "
            "smaller size) while the flow error in pixels shrinks, so a MISSED here compares "
            f"against a {tw} x {th} target and is no fault by itself "
            "(docs/guide/experiments.md: checking the data).",
        ]
    return "\n".join(lines) + "\n"


def verify_dataset(
    raw_dir: str | Path,
    out_dir: str | Path,
    seqs: Iterable[int] | None = None,
    image_frames: int = 2,
) -> dict[int, dict[str, Any]]:
    """Verify processed sequences of ``out_dir`` against the truth of ``raw_dir``'s recordings.

    Writes ``verify_report.md`` and ``verify_report.json`` into ``out_dir``.

    Returns:
        Sequence number -> the numbers of :func:`verify_sequence`.
    """
    found = find_sequences(raw_dir)
    wanted = sorted(found) if seqs is None else sorted(int(s) for s in seqs)
    results = {
        s: verify_sequence(found[s], Path(out_dir) / seq_dir_name(s), image_frames) for s in wanted
    }
    save_text_atomic(
        Path(out_dir) / "verify_report.json",
        json.dumps({f"seq{s:02d}": r for s, r in results.items()}, indent=2) + "\n",
    )
    save_text_atomic(Path(out_dir) / "verify_report.md", report_markdown(results))
    return results
