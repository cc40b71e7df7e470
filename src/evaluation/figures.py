"""Figures of the evaluation: the ablation bar chart and the Fig. 8 style edge overlay.

Figures are drawn on ``matplotlib.figure.Figure`` objects (no pyplot state, and the backend a
notebook or a user chose is left alone); every figure is written to a temporary name and renamed
(an interrupted job leaves no half-written PNG).
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path

import cv2
import numpy as np
from matplotlib.figure import Figure

__all__ = ["bar_chart", "edge_overlay", "save_png"]


def save_png(path: str | Path, image: np.ndarray) -> Path:
    """Write an 8-bit grey ``(H, W)`` or BGR ``(H, W, 3)`` image atomically (temp name + rename)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.png")
    if not cv2.imwrite(str(tmp), image):
        raise OSError(f"could not write {tmp}")
    os.replace(tmp, path)
    return path


def bar_chart(
    path: str | Path,
    groups: Sequence[str],
    series: Mapping[str, Sequence[float]],
    ylabel: str,
    title: str | None = None,
    reference: Sequence[float] | None = None,
    reference_label: str = "Input",
    errors: Mapping[str, Sequence[float]] | None = None,
) -> Path:
    """Grouped bar chart (one group per sequence, one bar per method), written as PNG.

    Args:
        path: output PNG.
        groups: group labels (e.g. ``["seq 02", "seq 07"]``).
        series: method label -> one value per group (NaN = no bar).
        ylabel: y axis label.
        title: figure title.
        reference: optional one value per group drawn as a dashed line (e.g. the input EPE).
        reference_label: legend label of ``reference``.
        errors: optional method label -> one error-bar half length per group (e.g. the std over
            seeds; NaN = none).
    """
    n_groups, n_series = len(groups), max(len(series), 1)
    width = 0.8 / n_series
    x = np.arange(n_groups)
    fig = Figure(figsize=(max(4.0, 1.6 * n_groups * n_series / 2 + 2), 3.6))
    ax = fig.subplots()
    for i, (label, values) in enumerate(series.items()):
        vals = np.array(
            [v if v is not None and math.isfinite(v) else np.nan for v in values], float
        )
        err = None
        if errors is not None and label in errors:
            err = np.nan_to_num(np.array(errors[label], dtype=float), nan=0.0)
        bars = ax.bar(x - 0.4 + width * (i + 0.5), vals, width, label=label, yerr=err, capsize=2)
        ax.bar_label(bars, fmt="%.2f", fontsize=7)
    if reference is not None:
        for j, ref in enumerate(reference):
            ax.hlines(
                ref,
                j - 0.45,
                j + 0.45,
                colors="k",
                linestyles="--",
                label=reference_label if j == 0 else None,
            )
    ax.set_xticks(x, list(groups))
    ax.set_ylabel(ylabel)
    if title:
        ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{os.getpid()}.png")
    fig.savefig(tmp, dpi=120)
    os.replace(tmp, path)
    return path


def edge_overlay(
    corrected: np.ndarray, reference_gs: np.ndarray, low: int = 50, high: int = 150
) -> np.ndarray:
    """Fig. 8 of the paper: the edges of the GS image (``cv2.Canny``) drawn in red over an image.

    Args:
        corrected: ``(H, W)`` uint8 image (the corrected, or the RS input for comparison).
        reference_gs: ``(H, W)`` uint8 ground-truth GS image.
        low, high: Canny thresholds.

    Returns:
        ``(H, W, 3)`` uint8 BGR image.
    """
    if corrected.shape != reference_gs.shape or corrected.ndim != 2:
        raise ValueError(
            "edge_overlay: both images must be (H, W) of one size, got "
            f"{corrected.shape} and {reference_gs.shape}"
        )
    edges = cv2.Canny(reference_gs, low, high) > 0
    out = cv2.cvtColor(corrected, cv2.COLOR_GRAY2BGR)
    out[edges] = (0, 0, 255)
    return out
