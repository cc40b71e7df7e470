"""Verification of a processed simulated sequence against the simulator's exact truth.

For every rectified cam1 pixel ``(u, v)`` the truth is made independently of the pipeline's
estimates (no optical flow, no spline, no LUT rounding): its ray ``R_rect^T K^-1 [u, v, 1]`` is
cast into the simulated scene from the true cam1 pose at the pixel's exact raw-row time
(``t_frame + raw_row * row_delay``, the unrounded raw row of the rectification map), which gives
the true z-depth; the hit point projected into the rectified cam1 at the frame time (GS1) gives the
true RS -> GS1 flow. A few frames also get the true GS1 image (rendered global-shutter at the
first row's pose, rectified like the pipeline's images) for PSNR / SSIM of ``images_gs``.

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

import cv2
import numpy as np
import torch
from skimage.metrics import peak_signal_noise_ratio, structural_similarity

from src.data.prepare.rectify import StereoRectification, build_rectification
from src.data.prepare.writer import save_text_atomic, seq_dir_name
from src.data.tumrs import find_sequences, read_sequence
from src.geometry import pinhole_project, pinhole_unproject, pixel_grid, transform_points
from src.sim.renderer import Renderer
from src.sim.textures import texture_bank
from src.sim.truth import SimTruth

__all__ = ["TARGETS", "truth_frame", "verify_dataset", "verify_sequence"]

_ROW_STEPS = 16
TARGETS = {
    "gs1_flow_error_mean_px": ("<=", 0.1),
    "depth_rel_error_median": ("<=", 0.05),
    "gt_pixel_share": (">=", 0.60),
}
# the processed size (W, H) the targets are set for: the paper's
TARGET_RESOLUTION = (320, 256)


def truth_frame(
    truth: SimTruth, rect: StereoRectification, frame_ns: int
) -> tuple[np.ndarray, np.ndarray]:
    """Exact z-depth and RS -> GS1 flow of every rectified cam1 pixel of one frame.

    Args:
        truth: the sequence's truth.
        rect: the rectification the processed set was made with.
        frame_ns: the frame's time (first row).

    Returns:
        ``(depth (H, W), flow (H, W, 2))`` float64 in the rectified cam1 frame.
    """
    w, h = rect.size
    k = torch.from_numpy(rect.intrinsics)
    grid = pixel_grid(h, w, dtype=torch.float64)
    ray_rect = pinhole_unproject(grid, torch.ones(h, w, dtype=torch.float64), k)  # z = 1
    R = torch.from_numpy(rect.R_rect_cam1)
    ray_cam = (ray_rect @ R).reshape(-1, 3)  # R^T applied to each ray
    # pixel times on a 1/16 raw-row grid (< 2 us, far below any effect) so that the poses are
    # evaluated once per distinct time
    rows = np.round(rect.raw_row_cam1.reshape(-1) * _ROW_STEPS) / _ROW_STEPS
    t = int(frame_ns) * 1e-9 + rows * truth.row_delay_s
    z_cam = torch.from_numpy(truth.depth_cam("cam1", t, ray_cam.numpy()))
    depth = z_cam / ray_cam[:, 2]  # z in the rectified frame (ray_rect has unit z)
    X_cam = ray_cam * (z_cam / ray_cam[:, 2])[:, None]
    uniq, inv = np.unique(t, return_inverse=True)
    T_pix = torch.from_numpy(truth.T_world_cam("cam1", uniq))[torch.from_numpy(inv.reshape(-1))]
    X_world = transform_points(T_pix, X_cam[:, None, :])[:, 0]
    T0 = torch.from_numpy(truth.T_world_cam("cam1", np.array([int(frame_ns)]))[0])
    X_gs = transform_points(torch.linalg.inv(T0), X_world) @ R.T
    uv = pinhole_project(X_gs, k)
    flow = uv.reshape(h, w, 2) - grid
    return depth.reshape(h, w).numpy(), flow.numpy()


def truth_gs1_image(
    truth: SimTruth, rect: StereoRectification, renderer: Renderer, frame_ns: int
) -> np.ndarray:
    """The true GS1 image: a global-shutter cam1 render at the frame time, rectified."""
    T0 = truth.T_world_cam("cam1", np.array([int(frame_ns)]))[0]
    raw = renderer.render(torch.from_numpy(T0[:3, :3]), torch.from_numpy(T0[:3, 3]))
    return rect.rectify(raw, 1)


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
    cam_dir = Path(processed_seq_dir) / "cam1"
    meta_path = cam_dir / "prepare_meta.json"
    if not meta_path.is_file():
        raise FileNotFoundError(f"{meta_path}: not found (not made by src.prepare?)")
    meta = json.loads(meta_path.read_text())
    raw = read_sequence(raw_seq_dir, row_delay_s=meta["options"]["row_delay_s"])
    truth = SimTruth.load(raw_seq_dir)
    w, h = meta["resolution"]
    rect = build_rectification(
        raw.calib, (w, h), meta["options"]["balance"], meta["options"]["fov_scale"]
    )
    frame_index = np.loadtxt(cam_dir / "pose_w_cam1.txt", delimiter=",", ndmin=2)[:, 0].astype(int)
    n = len(frame_index)
    depth_rel, flow_err, cv_err_true = [], [], []
    input_epe, input_epe_true, cv_epe, shares = [], [], [], []
    for i, j in enumerate(frame_index):
        depth = np.load(cam_dir / "depth" / f"{i}.npy").astype(np.float64)
        flow = np.load(cam_dir / "flows_rs2gs" / f"{i}.npy").astype(np.float64)
        flow_cv = np.load(cam_dir / "flows_rs2gs_cv" / f"{i}.npy").astype(np.float64)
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
        psnr, ssim, psnr_rs, ssim_rs = [], [], [], []
        for i in np.unique(np.linspace(0, n - 1, min(image_frames, n)).round().astype(int)):
            gt = truth_gs1_image(truth, rect, renderer, int(raw.frame_ns[frame_index[i]]))
            ours = cv2.imread(str(cam_dir / "images_gs" / f"{i}.png"), cv2.IMREAD_GRAYSCALE)
            rs = cv2.imread(str(cam_dir / "images" / f"{i}.png"), cv2.IMREAD_GRAYSCALE)
            m = (slice(8, -8), slice(8, -8))
            psnr.append(peak_signal_noise_ratio(gt[m], ours[m], data_range=255))
            ssim.append(structural_similarity(gt[m], ours[m], data_range=255))
            psnr_rs.append(peak_signal_noise_ratio(gt[m], rs[m], data_range=255))
            ssim_rs.append(structural_similarity(gt[m], rs[m], data_range=255))
        images = {
            "frames": len(psnr),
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
    lines.append("| quantity | " + " | ".join(f"seq{s:02d}" for s in seqs) + " | target |")
    lines.append("|---|" + "---|" * len(seqs) + "---|")
    for label, key, fmt in rows:
        vals = [fmt.format(results[s][key]) for s in seqs]
        verdict = ""
        if key in TARGETS:
            verdict = ", ".join(f"seq{s:02d} {_verdict(key, results[s][key])}" for s in seqs)
        lines.append(f"| {label} | " + " | ".join(vals) + f" | {verdict} |")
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
            lines.append(f"| {label} | " + " | ".join(vals) + " | |")
    sizes = sorted({tuple(results[s].get("resolution", TARGET_RESOLUTION)) for s in seqs})
    if any(size != TARGET_RESOLUTION for size in sizes):
        tw, th = TARGET_RESOLUTION
        lines += [
            "",
            f"The targets are set for {tw} x {th} images; these are "
            + ", ".join(f"{w} x {h}" for w, h in sizes)
            + ". Triangulated depth gets coarser with the pixels (its relative error grows at a "
            "smaller size) while the flow error in pixels shrinks, so a MISSED here compares "
            f"against a {tw} x {th} target and is no fault by itself (README: checking the data).",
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
