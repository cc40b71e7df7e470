"""End-point error, Ratio and the paper's Table 2 (EPE / Ratio per test sequence).

Definitions (processed-format spec, paper Eq. 5/6)
- EPE of one image = mean over the pixels with a finite ground-truth flow of
  ``||flow_pred - flow_gt||_2``. Pixels where the *prediction* is undefined (a NaN predicted flow,
  e.g. with ``depth=gt`` at pixels of unknown depth) are left out as well; the share of the
  ground-truth pixels kept is reported as ``coverage``.
- A sequence's EPE = mean of its images' EPEs.
- "Input" EPE = EPE of a zero flow (no correction).
- Ratio = share of images whose EPE after correction is below their input EPE.

The per-image EPE is ``src.models.metrics.per_image_epe`` (the training metric), with the mask of
pixels where both flows are finite. Per-image values are kept (``SequenceScores``) so that every
number of a table can be recomputed from them, and the metric keys written to ``metrics.json``
follow the training logs: ``test/seq02/epe``, ``test/seq02/ratio``, ``test/seq02/epe_input``;
every method also appears with its name inside the key: ``test/seq02/<method>/epe``.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from torchmetrics.functional.image import (
    peak_signal_noise_ratio,
    structural_similarity_index_measure,
)

from src.models.metrics import per_image_epe
from src.utils.tables import csv_table, fmt_pct, markdown_table

__all__ = [
    "SequenceScores",
    "epe_per_image",
    "image_quality",
    "metric_dict",
    "ratio",
    "table2_layout",
    "table_csv",
    "table_markdown",
]


def epe_per_image(
    flow_pred: torch.Tensor, flow_gt: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """End-point error of each image of a batch.

    Args:
        flow_pred: ``(B, H, W, 2)`` predicted RS->GS1 flow; NaN = undefined (pixel left out).
        flow_gt: ``(B, H, W, 2)`` ground-truth flow; NaN = unknown (pixel left out).

    Returns:
        ``(epe, coverage)``, both ``(B,)`` float64: the mean end-point error over the pixels where
        both flows are finite (NaN for an image without such a pixel), and the share of the
        ground-truth-known pixels where the prediction is finite (NaN without known pixel).
    """
    if flow_pred.ndim != 4 or flow_pred.shape[-1] != 2 or flow_pred.shape != flow_gt.shape:
        raise ValueError(
            "epe_per_image: flow_pred and flow_gt must both have shape (B, H, W, 2), got "
            f"{tuple(flow_pred.shape)} and {tuple(flow_gt.shape)}"
        )
    pred = flow_pred.to(torch.float64)
    gt = flow_gt.to(torch.float64)
    known = torch.isfinite(gt).all(dim=-1)
    both = known & torch.isfinite(pred).all(dim=-1)
    epe, n_both = per_image_epe(torch.where(both[..., None], pred, 0.0), gt, both)
    n_known = known.sum(dim=(1, 2)).to(torch.float64)
    nan = torch.full_like(n_known, math.nan)
    epe = torch.where(n_both > 0, epe, nan)
    coverage = torch.where(n_known > 0, n_both / n_known.clamp_min(1), nan)
    return epe, coverage


def image_quality(pred: torch.Tensor, target: torch.Tensor) -> tuple[np.ndarray, np.ndarray]:
    """PSNR (dB) and SSIM per image of ``(B, H, W)`` uint8 images (torchmetrics, range [0, 1]).

    float32 (SSIM's Gaussian filtering in float64 is ~20x slower on a CPU for no visible gain).
    """
    p = pred.float()[:, None] / 255.0
    t = target.float()[:, None] / 255.0
    psnr = peak_signal_noise_ratio(p, t, data_range=1.0, reduction="none", dim=(1, 2, 3))
    ssim = structural_similarity_index_measure(p, t, data_range=1.0, reduction="none")
    return psnr.cpu().numpy(), ssim.cpu().numpy()


def ratio(epe: np.ndarray, input_epe: np.ndarray) -> float:
    """Share of images whose EPE is below their input EPE (images with a NaN EPE left out).

    Args:
        epe: ``(n,)`` EPE after correction.
        input_epe: ``(n,)`` EPE of the zero flow.

    Returns:
        The share in ``[0, 1]``; NaN if no image has both values.
    """
    epe = np.asarray(epe, dtype=np.float64)
    input_epe = np.asarray(input_epe, dtype=np.float64)
    if epe.shape != input_epe.shape:
        raise ValueError(f"ratio: epe {epe.shape} and input_epe {input_epe.shape} differ")
    ok = np.isfinite(epe) & np.isfinite(input_epe)
    if not ok.any():
        return math.nan
    return float(np.mean(epe[ok] < input_epe[ok]))


def _nanmean(x: np.ndarray) -> float:
    x = np.asarray(x, dtype=np.float64)
    x = x[np.isfinite(x)]
    return float(x.mean()) if x.size else math.nan


@dataclass
class SequenceScores:
    """Per-image scores of one test sequence.

    Attributes:
        seq_id: sequence number N.
        input_epe: ``(n,)`` EPE of the zero flow per image.
        epe: method name -> ``(n,)`` EPE per image (insertion order = column order).
        coverage: method name -> ``(n,)`` share of ground-truth pixels with a defined prediction.
    """

    seq_id: int
    input_epe: np.ndarray
    epe: dict[str, np.ndarray] = field(default_factory=dict)
    coverage: dict[str, np.ndarray] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        return len(self.input_epe)

    def summary(self, method: str) -> dict[str, float]:
        """``{"epe", "ratio", "coverage"}`` of ``method`` on this sequence."""
        if method not in self.epe:
            raise KeyError(f"sequence {self.seq_id}: no method {method!r}, have {list(self.epe)}")
        cov = self.coverage.get(method)
        return {
            "epe": _nanmean(self.epe[method]),
            "ratio": ratio(self.epe[method], self.input_epe),
            "coverage": _nanmean(cov) if cov is not None else math.nan,
        }


def _methods(scores: Sequence[SequenceScores]) -> list[str]:
    names: list[str] = []
    for s in scores:
        names += [m for m in s.epe if m not in names]
    return names


def metric_dict(scores: Sequence[SequenceScores], prefix: str = "test") -> dict[str, float]:
    """Flat metrics of a set of sequences (the ``metrics.json`` keys, see module docstring).

    The first method is the primary one (``test/seq02/epe``); every method also appears under its
    own name (``test/seq02/<method>/epe``). Over all sequences: ``test/epe_input`` and
    ``test/<method>/epe`` are the means over all images, ``test/<method>/ratio`` the share of all
    images.
    """
    methods = _methods(scores)
    out: dict[str, float] = {}
    for s in scores:
        key = f"{prefix}/seq{s.seq_id:02d}"
        out[f"{key}/epe_input"] = _nanmean(s.input_epe)
        out[f"{key}/n_frames"] = float(s.n_frames)
        for i, m in enumerate(methods):
            if m not in s.epe:
                continue
            summ = s.summary(m)
            for name, value in summ.items():
                out[f"{key}/{m}/{name}"] = value
                if i == 0 and name != "coverage":
                    out[f"{key}/{name}"] = value
    if scores:
        all_input = np.concatenate([s.input_epe for s in scores])
        out[f"{prefix}/epe_input"] = _nanmean(all_input)
        for i, m in enumerate(methods):
            have = [s for s in scores if m in s.epe]
            epe = np.concatenate([s.epe[m] for s in have])
            inp = np.concatenate([s.input_epe for s in have])
            out[f"{prefix}/{m}/epe"] = _nanmean(epe)
            out[f"{prefix}/{m}/ratio"] = ratio(epe, inp)
            if i == 0:
                out[f"{prefix}/epe"] = out[f"{prefix}/{m}/epe"]
                out[f"{prefix}/ratio"] = out[f"{prefix}/{m}/ratio"]
    return out


def table2_layout(
    columns: Sequence[str],
    sequences: Sequence[int],
    input_epe: Mapping[int, float],
    epe: Mapping[str, Mapping[int, float]],
    ratio_: Mapping[str, Mapping[int, float]],
) -> tuple[list[str], list[list[object]], set[tuple[int, int]]]:
    """The paper's Table 2 layout: per sequence an EPE row (px) and a Ratio row (%).

    Header ``Seq. | | Input | <columns...>``; the best EPE (lowest) and Ratio (highest) of a row
    are marked bold. Used by the evaluation's ``results.md`` and the sweep report alike.

    Args:
        columns: column names, in order.
        sequences: sequence numbers, in order.
        input_epe: sequence -> input EPE.
        epe, ratio_: column -> sequence -> value (missing = NaN).

    Returns:
        ``(header, rows, bold)`` for :func:`src.utils.tables.markdown_table` (ratios as
        percentages).
    """
    header = ["Seq.", "", "Input", *columns]
    rows: list[list[object]] = []
    bold: set[tuple[int, int]] = set()
    for n in sequences:
        e = [float(epe.get(c, {}).get(n, math.nan)) for c in columns]
        r = [float(ratio_.get(c, {}).get(n, math.nan)) for c in columns]
        for values, pick in ((e, min), (r, max)):
            finite = [v for v in values if math.isfinite(v)]
            if finite:
                best = pick(finite)
                bold |= {(len(rows), 3 + j) for j, v in enumerate(values) if v == best}
            rows.append(
                [f"{n:02d}", "EPE", float(input_epe.get(n, math.nan)), *e]
                if values is e
                else ["", "Ratio", "-", *(fmt_pct(v) for v in r)]
            )
    return header, rows, bold


def _summaries(scores: Sequence[SequenceScores]):
    methods = _methods(scores)
    summ = {s.seq_id: {m: s.summary(m) for m in methods if m in s.epe} for s in scores}
    epe = {m: {n: summ[n][m]["epe"] for n in summ if m in summ[n]} for m in methods}
    rat = {m: {n: summ[n][m]["ratio"] for n in summ if m in summ[n]} for m in methods}
    inp = {s.seq_id: _nanmean(s.input_epe) for s in scores}
    return methods, [s.seq_id for s in scores], inp, epe, rat


def table_markdown(
    scores: Sequence[SequenceScores],
    labels: Mapping[str, str] | None = None,
    title: str | None = None,
) -> str:
    """The paper's Table 2 as Markdown (:func:`table2_layout`) of one set of test sequences.

    Args:
        scores: one entry per test sequence.
        labels: method name -> column header (default: the name).
        title: an optional line above the table.
    """
    methods, seqs, inp, epe, rat = _summaries(scores)
    labels = dict(labels or {})
    cols = [labels.get(m, m) for m in methods]
    header, rows, bold = table2_layout(
        cols,
        seqs,
        inp,
        {labels.get(m, m): v for m, v in epe.items()},
        {labels.get(m, m): v for m, v in rat.items()},
    )
    table = markdown_table(header, rows, bold)
    return f"{title}\n\n{table}" if title else table


def table_csv(scores: Sequence[SequenceScores]) -> str:
    """The same table as CSV with plain numbers: ``seq,metric,input,<methods...>`` (ratio 0..1)."""
    methods, seqs, inp, epe, rat = _summaries(scores)
    rows = []
    for n in seqs:
        rows.append([n, "epe", inp[n], *(epe[m].get(n, math.nan) for m in methods)])
        rows.append([n, "ratio", math.nan, *(rat[m].get(n, math.nan) for m in methods)])
    return csv_table(["seq", "metric", "input", *methods], rows)
