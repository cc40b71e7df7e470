"""Generalisation to WHU-style sequences without fine-tuning (paper §4.4, Fig. 8).

``python -m src.eval experiment=generalization_whu pose_ckpt=... depth_ckpt=...``: the
trained-on-TUM checkpoints run on WHU-style sequences, grouped by motion (``whu.groups``: e.g.
rotation-dominant and pure-translation sequences, simulated with ``src.sim`` presets ``rotation``
and ``translation`` when absent and ``whu.simulate`` is on). Each sequence is converted to the
processed layout at the networks' image size (``src.data.whu.convert``) and evaluated by the one
pipeline (``src.evaluation.pipeline``): PSNR / SSIM of the corrected images against the GS
images, EPE where the sequence has a ground-truth flow (simulator truth), per group.

Writes into the run folder: ``results.md`` (per group: image quality and the EPE table),
``results.csv``, ``metrics.json`` (``whu/<group>/...``), the corrected images and
``fig8_<group>.png`` (RS inputs on top, corrected images below, the GS image's Canny edges in red
over both, as the paper's Fig. 8).
"""

from __future__ import annotations

import logging
import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf

from src.data.whu import find_sequences
from src.data.whu.convert import convert_whu_sequence
from src.evaluation.figures import edge_overlay, save_png
from src.evaluation.metrics import metric_dict, table_csv, table_markdown
from src.evaluation.pipeline import (
    REFERENCES,
    SequenceRun,
    StageTimer,
    corrected_path,
    evaluate_sequence,
)
from src.evaluation.runner import (
    EvalError,
    check_imu,
    fps_metrics,
    load_models,
    method_labels,
    window_models,
)
from src.formats.processed import check_size
from src.utils.io import save_text_atomic
from src.utils.tables import fmt, markdown_table

log = logging.getLogger(__name__)

__all__ = ["fig8", "run_generalization"]


def fig8(
    rs: list[np.ndarray],
    corrected: list[np.ndarray],
    gs: list[np.ndarray],
    gap: int = 4,
    canny: tuple[int, int] = (50, 150),
) -> np.ndarray:
    """Paper Fig. 8: RS images (top row) and corrected images (bottom row), each with the GS
    image's edges (``cv2.Canny`` thresholds ``canny``) in red. Returns a BGR ``uint8`` image."""
    top = [edge_overlay(r, g, *canny) for r, g in zip(rs, gs, strict=True)]
    bottom = [edge_overlay(c, g, *canny) for c, g in zip(corrected, gs, strict=True)]
    sep = np.full((rs[0].shape[0], gap, 3), 255, np.uint8)

    def row(images: list[np.ndarray]) -> np.ndarray:
        parts = []
        for i, im in enumerate(images):
            parts += [sep, im] if i else [im]
        return np.concatenate(parts, axis=1)

    a, b = row(top), row(bottom)
    return np.concatenate([a, np.full((gap, a.shape[1], 3), 255, np.uint8), b], axis=0)


def _group_sequences(cfg: DictConfig, name: str, group: DictConfig) -> dict[int, Path]:
    root = Path(group.root)
    seqs = [int(s) for s in group.seqs]
    if not root.is_dir() or any(s not in _safe_find(root) for s in seqs):
        if not cfg.whu.simulate:
            raise EvalError(
                f"whu.groups.{name}: sequences {seqs} not found in {root}; record them with "
                f"python -m src.simulate format=whu preset={group.get('preset')} or set "
                "whu.simulate=true"
            )
        from src.sim import record_dataset

        log.info(f"whu.groups.{name}: simulating {seqs} (preset {group.preset}) into {root}")
        record_dataset(
            root,
            seqs=tuple(seqs),
            frames=int(cfg.whu.frames),
            seed=int(cfg.whu.seed),
            preset=str(group.preset),
            raw_resolution=tuple(cfg.whu.raw_resolution),
            fmt="whu",
            **OmegaConf.to_container(cfg.whu.sim, resolve=True),
        )
    found = _safe_find(root)
    missing = [s for s in seqs if s not in found]
    if missing:
        raise EvalError(
            f"whu.groups.{name}: sequences {missing} not in {root} (have {sorted(found)})"
        )
    return {s: found[s] for s in seqs}


def _safe_find(root: Path) -> dict[int, Path]:
    try:
        return find_sequences(root, None)
    except (FileNotFoundError, ValueError):
        return {}


def run_generalization(cfg: DictConfig) -> tuple[dict[str, float], dict[str, Any]]:
    """The generalisation task (see module docstring); returns ``(metrics, objects)``."""
    out = Path(cfg.paths.output_dir)
    out.mkdir(parents=True, exist_ok=True)
    device = str(cfg.device)
    pose, depth = load_models(cfg, None, device)
    models = [m for m in [*pose.values(), depth] if m is not None]
    size = cfg.whu.get("resolution")
    if size is None:
        trained = [m.train_size for m in models if m.train_size]
        if not trained:
            raise EvalError(
                "whu.resolution=null takes the checkpoints' training image size, which is not "
                "known here: set whu.resolution=[W,H]"
            )
        size = trained[0]
    size = check_size(size, "whu.resolution")
    for m in models:
        if m.train_size is not None and tuple(m.train_size) != size:
            raise EvalError(
                f"{m.ckpt} was trained on {m.train_size[0]}x{m.train_size[1]} images but "
                f"whu.resolution={list(size)}"
            )
    references = [str(r) for r in cfg.references if r in REFERENCES]
    if cfg.depth == "gt" and "oracle" in references:
        references.remove("oracle")
    if window_models(pose):
        names = ", ".join(f"{k} ({pose[k].ckpt})" for k in window_models(pose))
        raise EvalError(
            f"{names}: an ImuWindowPoseNet reads the IMU around each frame, which the WHU "
            "conversion does not keep; evaluate it with python -m src.eval on processed TUM-RS "
            "sequences (raw_dir=...) or correct the recording with python -m src.correct"
        )
    labels = method_labels(pose, str(cfg.depth))
    metrics: dict[str, float] = {}
    md = [
        "# Generalisation to WHU-style sequences (no fine-tuning)",
        "",
        f"pose_ckpt={cfg.get('pose_ckpt')}, depth_ckpt={cfg.get('depth_ckpt')}, depth={cfg.depth}; "
        f"images {size[0]}x{size[1]}; corrected images of the first method vs the GS images.",
        "",
    ]
    timer = StageTimer(torch.device(device))
    csv_parts = []
    runs_all: dict[str, list[SequenceRun]] = {}
    for name, group in cfg.whu.groups.items():
        seqs = _group_sequences(cfg, name, group)
        runs: list[SequenceRun] = []
        for s, seq_dir in seqs.items():
            proc = convert_whu_sequence(
                seq_dir,
                Path(cfg.whu.processed_dir) / name / f"{size[0]}x{size[1]}",
                s,
                size,
                balance=float(cfg.whu.balance),
                max_frames=cfg.whu.get("max_frames"),
            )
            check_imu(pose, [proc])
            run = evaluate_sequence(
                proc,
                out / "whu" / name,
                pose_models=pose,
                depth_model=depth,
                references=references,
                depth=str(cfg.depth),
                batch_size=int(cfg.batch_size),
                device=device,
                save_images="primary",
                cache_dir=cfg.whu.get("cache_dir"),
            )
            timer.merge(run.timer)
            runs.append(run)
            if run.images:
                _figure(
                    out / f"fig8_{name}_seq{s:02d}.png",
                    proc,
                    run,
                    int(cfg.whu.figure_frames),
                    tuple(int(t) for t in cfg.whu.canny),
                )
        runs_all[name] = runs
        m = metric_dict([r.scores for r in runs], prefix=f"whu/{name}")
        metrics.update(m)
        q = {
            k: float(np.nanmean(np.concatenate([r.quality[k] for r in runs])))
            for k in runs[0].quality
        }
        metrics.update({f"whu/{name}/quality/{k}": v for k, v in q.items()})
        has_truth = math.isfinite(m.get(f"whu/{name}/epe_input", math.nan))
        md += [
            f"## {name} ({', '.join(f'seq{s:02d}' for s in seqs)})",
            "",
            markdown_table(
                ["", "PSNR (dB)", "SSIM"],
                [
                    ["RS input", fmt(q["psnr_input"], 2), fmt(q["ssim_input"], 4)],
                    ["corrected", fmt(q["psnr"], 2), fmt(q["ssim"], 4)],
                ],
            ),
        ]
        if has_truth:
            md += [table_markdown([r.scores for r in runs], labels), ""]
            csv_parts.append(f"# {name}\n" + table_csv([r.scores for r in runs]))
        else:
            md += ["No ground-truth flow in these sequences: EPE not available.", ""]
    metrics.update(fps_metrics(timer, pose))
    save_text_atomic(out / "results.md", "\n".join(md))
    save_text_atomic(out / "results.csv", "".join(csv_parts))
    return metrics, {"cfg": cfg, "runs": runs_all, "pose": pose, "depth": depth}


def _figure(path: Path, seq, run: SequenceRun, n: int, canny: tuple[int, int]) -> None:
    folder = run.images[0].parent
    idx = np.unique(np.linspace(0, seq.n_frames - 1, min(n, seq.n_frames)).round().astype(int))
    rs = [seq.image(int(i)) for i in idx]
    gs = [seq.image_gs(int(i)) for i in idx]
    corrected = [cv2.imread(str(corrected_path(folder, i)), cv2.IMREAD_GRAYSCALE) for i in idx]
    save_png(path, fig8(rs, corrected, gs, canny=canny))
