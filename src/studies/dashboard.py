"""A sweep's runs side by side on one static HTML page (``dashboard.html``), no server needed.

``python -m src.report <multirun folder>`` writes it beside ``ablation.md``
(:func:`src.studies.report.write_report`); open it in any browser, copy it anywhere (the
figures are embedded as PNG data). It holds:

- one row per job: its folder, column of the ablation table, the overrides that differ between
  the jobs (the others are listed once above the table), its validation and test EPE, the test
  input EPE and Ratio, the epochs it ran, its wall time and commit (``run_info.json``);
- the ablation table and its bar chart (the same numbers as ``ablation.md`` / ``ablation.png``);
- the validation EPE and training loss of every job per epoch, from the CSV logger's
  ``csv/version_*/metrics.csv`` (``logger=csv``, the ``debug=tiny`` preset; a W&B-only job has
  none, and the page says so).

Everything is read from the jobs' files; nothing is recomputed.
"""

from __future__ import annotations

import base64
import csv
import html
import io
import math
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from matplotlib.figure import Figure

from src.utils.io import save_text_atomic

__all__ = ["epoch_curves", "write_dashboard"]

# per-job columns of the run table: (metric key, heading)
_METRICS = (
    ("val/epe", "val EPE (px)"),
    ("test/epe", "test EPE (px)"),
    ("test/epe_input", "test input EPE (px)"),
    ("test/ratio", "test Ratio"),
)
_CURVES = (("val/epe", "validation EPE (px)"), ("train/loss", "training loss"))


def epoch_curves(job_folder: Path) -> dict[str, list[tuple[int, float]]]:
    """``{metric: [(epoch, value), ...]}`` of a job's CSV log (the last value of each epoch);
    ``{}`` when the job has no CSV log."""
    curves: dict[str, dict[int, float]] = {}
    for path in sorted(job_folder.glob("csv/version_*/metrics.csv")):
        with path.open(newline="") as f:
            for row in csv.DictReader(f):
                if not row.get("epoch"):
                    continue
                epoch = int(float(row["epoch"]))
                for key, _ in _CURVES:
                    for name in (key, f"{key}_epoch"):
                        if row.get(name):
                            curves.setdefault(key, {})[epoch] = float(row[name])
    return {k: sorted(v.items()) for k, v in curves.items()}


def _png(fig: Figure) -> str:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=100, bbox_inches="tight")
    return base64.b64encode(buf.getvalue()).decode("ascii")


def _curves_figure(names: Sequence[str], curves: Sequence[dict[str, Any]]) -> str | None:
    if not any(curves):
        return None
    fig = Figure(figsize=(10, 3.6))
    axes = fig.subplots(1, len(_CURVES))
    for ax, (key, label) in zip(axes, _CURVES, strict=True):
        for name, job_curves in zip(names, curves, strict=True):
            points = job_curves.get(key)
            if points:
                ax.plot([e for e, _ in points], [v for _, v in points], marker="o", label=name)
        ax.set_xlabel("epoch")
        ax.set_ylabel(label)
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=7)
    return _png(fig)


def _varying(overrides: Sequence[Sequence[str]]) -> tuple[list[list[str]], list[str]]:
    """Per job the overrides not shared by every job, and the shared ones."""
    shared = set(overrides[0]).intersection(*map(set, overrides[1:])) if overrides else set()
    return [[o for o in ov if o not in shared] for ov in overrides], sorted(shared)


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "" if not math.isfinite(value) else f"{value:.4g}"
    return html.escape("" if value is None else str(value))


def _table(header: Sequence[str], rows: Sequence[Sequence[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_cell(v)}</td>" for v in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def write_dashboard(
    folder: Path, jobs: Sequence[Any], ablation: dict[str, Any], chart: Path, out: Path
) -> Path:
    """Write ``out/dashboard.html`` comparing the ``jobs`` of the multirun ``folder``.

    Args:
        folder: the multirun folder (named in the page).
        jobs: its jobs (:class:`src.studies.report.Job`, as :func:`find_jobs` returns them).
        ablation: their ablation table (:func:`src.studies.report.ablation_table`).
        chart: the ablation bar chart PNG (embedded).
        out: output folder.
    """
    varying, shared = _varying([list(j.overrides) for j in jobs])
    curves = [epoch_curves(j.folder) for j in jobs]
    names = [j.folder.name for j in jobs]
    rows = []
    for job, diff, job_curves in zip(jobs, varying, curves, strict=True):
        epochs = job_curves.get("val/epe") or job_curves.get("train/loss") or []
        wall = job.run_info.get("wall_s")
        rows.append(
            [
                str(job.folder.relative_to(folder)) if job.folder != folder else ".",
                job.label,
                " ".join(diff),
                *(job.metrics.get(key) for key, _ in _METRICS),
                len(epochs) or "",
                f"{wall:.0f} s" if isinstance(wall, int | float) else "",
                str(job.run_info.get("commit") or "")[:10],
            ]
        )
    run_table = _table(
        ["job", "column", "overrides that differ", *(h for _, h in _METRICS), "epochs",
         "wall", "commit"],
        rows,
    )  # fmt: skip
    cols = list(ablation["columns"])
    abl_rows = []
    for n in ablation["sequences"]:
        abl_rows.append([f"{n:02d}", "EPE", ablation["input"][n],
                         *(ablation["epe"][c][n] for c in cols)])  # fmt: skip
        abl_rows.append([f"{n:02d}", "Ratio", "", *(ablation["ratio"][c][n] for c in cols)])
    curve_png = _curves_figure(names, curves)
    missing = [n for n, c in zip(names, curves, strict=True) if not c]
    parts = [
        "<!doctype html><html><head><meta charset='utf-8'>",
        f"<title>{html.escape(folder.name)}: sweep dashboard</title>",
        "<style>body{font-family:sans-serif;margin:2em}table{border-collapse:collapse;"
        "margin:1em 0}td,th{border:1px solid #ccc;padding:3px 8px;font-size:13px}"
        "th{background:#eee}img{max-width:100%}</style></head><body>",
        f"<h1>Sweep {html.escape(str(folder))}</h1>",
        f"<p>{len(jobs)} jobs. Shared by every job: <code>{html.escape(' '.join(shared))}"
        "</code></p>",
        "<h2>Runs</h2>",
        run_table,
        "<h2>Ablation table</h2>",
        _table(["seq", "metric", "input", *cols], abl_rows),
        f"<img alt='ablation chart' src='data:image/png;base64,"
        f"{base64.b64encode(chart.read_bytes()).decode('ascii')}'>",
        "<h2>Per epoch</h2>",
    ]
    if curve_png:
        parts.append(f"<img alt='curves per epoch' src='data:image/png;base64,{curve_png}'>")
    if missing:
        parts.append("<p>No CSV log (logger=csv) in: " + html.escape(", ".join(missing)) + ".</p>")
    parts.append("</body></html>")
    path = out / "dashboard.html"
    save_text_atomic(path, "\n".join(parts) + "\n")
    return path
