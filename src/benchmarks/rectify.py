"""Benchmark ``target=rectify``: image correction of ``src.correction`` vs the reference approach.

Both turn the same forward RS->GS1 flow (the processed flow of simulated test frames) into a
corrected image, and both are scored against the GS1 image (PSNR and SSIM, torchmetrics): the
simulator's true GS1 render (``true_gs1``; the processed ``images_gs`` were made by
``src.correction`` itself and would favour it) when the recording's truth is on disk:

- **reference** (the paper authors' rectification, reproduced with numpy + OpenCV,
  :func:`src.evaluation.references.reference_rectify`): the flow is
  inverted by nearest-pixel splatting (each RS pixel writes ``-F(p)`` into the GS pixel nearest to
  ``p + F(p)``, later writes win), the holes are filled column by column by linear interpolation
  over the rows (``np.interp`` per column, as the reference does), and the RS image is resampled
  with ``cv2.remap`` (bilinear). The paper-facts spec measured 58 frames/s for it at 320 x 256 on a
  2-core machine.
- **reference_vectorised**: the same algorithm with the column-wise interpolation vectorised
  (running maximum / minimum of the known row indices): identical output, shown so that the
  speed-up is not only the cost of a Python loop over columns.
- **ours**: ``src.correction.correct_image`` (block means of the flow, push-pull fill of the empty
  blocks, fixed-point inversion at nodes 4 px apart, bilinear upsampling and resampling; batched
  torch on ``device``).

``run(cfg)`` returns frames/s, mean PSNR (dB) and SSIM of each (whole image, and ``*_inner``
without a ``margin`` px border), the speed ratios and the pass criteria of the issue (ours >=
``min_speedup`` x the reference's frames/s at equal or better PSNR and SSIM, whole image).
"""

from __future__ import annotations

import logging
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from omegaconf import DictConfig

from src.correction.inverse_warp import correct_image
from src.evaluation.pipeline import image_quality
from src.evaluation.references import fill_columns_loop, fill_columns_vectorised, reference_rectify
from src.evaluation.runner import open_test_sequences

log = logging.getLogger(__name__)

__all__ = ["run"]


def _true_gs1(raw_dir: Path, seq, frames: list[int]) -> np.ndarray | None:
    """The simulator's true GS1 images of processed frames (global-shutter render at the first
    row's pose, rectified as the processed images), or None without simulator truth."""
    from src.data.rectify import build_rectification
    from src.data.tumrs import find_sequences, read_sequence
    from src.sim import SimTruth
    from src.sim.renderer import Renderer
    from src.sim.textures import texture_bank
    from src.sim.truth import truth_gs1_image

    meta = seq.meta
    raw_dirs = find_sequences(raw_dir) if Path(raw_dir).is_dir() else {}
    if meta is None or seq.seq_id not in raw_dirs:
        return None
    try:
        truth = SimTruth.load(raw_dirs[seq.seq_id])
    except FileNotFoundError:
        return None
    opts = meta["options"]
    raw = read_sequence(raw_dirs[seq.seq_id], row_delay_s=opts.get("row_delay_s"))
    rect = build_rectification(
        raw.calib, tuple(meta["resolution"]), opts["balance"], opts["fov_scale"]
    )
    renderer = Renderer(truth.scene, texture_bank(), truth.rig.cam1)
    raw_index = seq.pose_w_cam1[:, 0].astype(int)
    return np.stack(
        [truth_gs1_image(truth, rect, renderer, int(raw.frame_ns[raw_index[i]])) for i in frames]
    )


def _load_frames(cfg: DictConfig) -> tuple[np.ndarray, np.ndarray, np.ndarray, list[str], str]:
    """RS images, GS1 images and flows ``(N, H, W)``, ``(N, H, W)``, ``(N, H, W, 2)`` of the
    test sequences of ``cfg.data`` (made by the simulator + prepare when absent), and which GS1
    the images are: the simulator's true render (``"true"``) or the processed ``images_gs``
    (``"processed"``, made by ``src.correction`` itself: biased towards ours)."""
    rs, gs, flows, names = [], [], [], []
    kinds = set()
    per_seq = int(cfg.frames_per_seq)
    for s, seq in open_test_sequences(cfg).items():
        idx = np.linspace(0, seq.n_frames - 1, min(per_seq, seq.n_frames)).round().astype(int)
        idx = [int(i) for i in np.unique(idx)]
        true = _true_gs1(Path(cfg.data.raw_dir), seq, idx) if cfg.true_gs1 else None
        kinds.add("processed" if true is None else "true")
        for k, i in enumerate(idx):
            rs.append(seq.image(i))
            gs.append(seq.image_gs(i) if true is None else true[k])
            flows.append(seq.flow(i))
            names.append(f"seq{s:02d}/{i}")
    kind = kinds.pop() if len(kinds) == 1 else "mixed"
    if kind != "true":
        log.warning(
            "no simulator truth for some frames: scored against the processed GS1 images, which "
            "src.correction made (biased towards ours)"
        )
    return np.stack(rs), np.stack(gs), np.stack(flows), names, kind


def _interleaved_fps(passes: dict[str, Callable[[], Any]], frames: int, repeats: int):
    """Frames/s of each pass (the fastest of ``repeats`` timings): the passes take turns within
    every repeat, so that a slow spell of the shared machine hits all of them alike."""
    best = dict.fromkeys(passes, float("inf"))
    for _ in range(repeats):
        for name, once in passes.items():
            t0 = time.perf_counter()
            once()
            best[name] = min(best[name], time.perf_counter() - t0)
    return {name: frames / t for name, t in best.items()}


def _reference_pass(rs, flows, fill) -> Callable[[], np.ndarray]:
    return lambda: np.stack([reference_rectify(r, f, fill) for r, f in zip(rs, flows, strict=True)])


def _ours_pass(rs, flows, device: torch.device, batch: int, iters: int):
    rs_t = torch.from_numpy(rs).to(device)
    fl_t = torch.from_numpy(flows).to(device)

    @torch.inference_mode()
    def once() -> np.ndarray:
        outs = [
            correct_image(rs_t[i : i + batch], fl_t[i : i + batch], iters=iters)
            for i in range(0, len(rs), batch)
        ]
        if device.type == "cuda":
            torch.cuda.synchronize(device)
        return torch.cat(outs).cpu().numpy()

    return once


def run(cfg: DictConfig) -> dict[str, Any]:
    """Measure both approaches on the same frames (see module docstring)."""
    rs, gs, flows, names, gs_kind = _load_frames(cfg)
    h, w = rs.shape[1:]
    log.info(f"rectify benchmark: {len(rs)} frames of {w}x{h} ({names[0]} ... {names[-1]})")
    device = torch.device(cfg.device)
    repeats = int(cfg.repeats)
    if cfg.get("threads"):
        # the same CPU threads for both: torch (ours) and OpenCV (the reference's remap)
        torch.set_num_threads(int(cfg.threads))
        cv2.setNumThreads(int(cfg.threads))
    gs_t = torch.from_numpy(gs)
    results: dict[str, Any] = {
        "frames": len(rs),
        "size": f"{w}x{h}",
        "device": str(device),
        "gs1": gs_kind,
    }
    passes = {
        "reference": _reference_pass(rs, flows, fill_columns_loop),
        "reference_vectorised": _reference_pass(rs, flows, fill_columns_vectorised),
        "ours": _ours_pass(rs, flows, device, int(cfg.batch_size), int(cfg.iters)),
    }
    outputs = {name: once() for name, once in passes.items()}  # warm-up, and the images scored
    rates = _interleaved_fps(passes, len(rs), repeats)
    ref_loop, ref_vec, ours = (outputs[k] for k in passes)
    fps_loop, fps_vec, fps_ours = (rates[k] for k in passes)
    if not np.array_equal(ref_loop, ref_vec):
        diff = np.abs(ref_loop.astype(int) - ref_vec.astype(int)).max()
        log.warning(f"vectorised reference differs from the loop by up to {diff} grey levels")
    m = int(cfg.margin)
    inner = (slice(None), slice(m, h - m), slice(m, w - m))
    for name, images, fps in (
        ("input", rs, None),
        ("reference", ref_loop, fps_loop),
        ("reference_vectorised", ref_vec, fps_vec),
        ("ours", ours, fps_ours),
    ):
        psnr, ssim = image_quality(torch.from_numpy(images), gs_t)
        psnr_i, ssim_i = image_quality(torch.from_numpy(images[inner].copy()), gs_t[inner])
        results[name] = {} if fps is None else {"fps": fps}
        results[name].update(
            psnr=float(psnr.mean()),
            ssim=float(ssim.mean()),
            psnr_inner=float(psnr_i.mean()),
            ssim_inner=float(ssim_i.mean()),
        )
    results["speedup_vs_reference"] = fps_ours / fps_loop
    results["speedup_vs_reference_vectorised"] = fps_ours / fps_vec
    target = float(cfg.min_speedup)
    results["pass"] = {
        f"speed>={target:g}x": bool(fps_ours >= target * fps_loop),
        "psnr>=reference": bool(results["ours"]["psnr"] >= results["reference"]["psnr"]),
        "ssim>=reference": bool(results["ours"]["ssim"] >= results["reference"]["ssim"]),
    }
    return results
