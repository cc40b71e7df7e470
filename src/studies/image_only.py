"""Why image-only learns nothing here (``python -m src.report <curve multirun> --image-only
--prior <multirun> [--cue-rich <multirun>] [--fit <multirun>]``; ``docs/results/image_only.md``).

None (RsPoseNet without IMU) and SMARSC (VelocityNet, constant velocity) learn the row motion from
the RS image alone. On the simulated Table 2 data they stay at the input EPE, while the paper's
reach 27-41 % of it on TUM-RS. The study asks why:

- **Data volume** (``sweep=image_only_curve``): the EPE over the number of training frames (250,
  1,000, 4,000), every job the same optimiser steps (``data.epoch_frames``).
- **A motion prior** (``sweep=motion_prior``): trained and tested on motion with a consistent
  non-zero mean (``walk_pan``: a camera that mostly pans one way, as a handheld dataset's does),
  against the *training-mean motion* (every test frame corrected with the mean ground-truth row
  poses of the training frames: the prior alone, no image).
- **Single-image cues** (``sweep=cue_rich``, optional): the corridor scene with the pan motion.
- **Can they fit at all** (``sweep=image_only_fit``, optional): training-set EPE per epoch and
  8-frame overfits.

Rows are the jobs' own test metrics (``metrics.json``, gyro integration on the same frames
beside them); the training-set EPE is the CSV logger's ``train/epe`` (``model.train_epe``); the
training-mean motion is computed here from the job's data. The conclusion paragraph is written
from the measured numbers by :func:`_conclusion`.
"""

from __future__ import annotations

import csv
import math
import shlex
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import hydra
import numpy as np
import torch
from matplotlib.figure import Figure

from src.geometry import rs_to_gs_flow
from src.models.labels import ReportError
from src.models.metrics import RsCorrectionMetrics
from src.studies.beyond_gyro import (
    METHOD_LABELS,
    _header,
    _metric_rows,
    _provenance,
    _resolved,
    _row,
    _seed,
    _wall_lines,
    _write_png,
    job_method,
)
from src.studies.report import plus_minus
from src.utils.io import save_text_atomic
from src.utils.tables import csv_table, fmt, fmt_pct, markdown_table

__all__ = ["CUE_RICH_GOAL", "IMAGE_ONLY_COLUMNS", "PAPER_NONE_SHARE", "write_image_only"]

# issue 19: the image-only methods must reach <= 70 % of the input EPE on the cue-rich setting
CUE_RICH_GOAL = 0.70
# the paper's None on TUM-RS (docs/paper.md, Table 2): 2.327 / 5.738 px (seq 02) and
# 1.802 / 6.593 px (seq 07) of the input EPE; the motion-prior goal is the larger share
PAPER_NONE_SHARES = (2.327 / 5.738, 1.802 / 6.593)
PAPER_NONE_SHARE = max(PAPER_NONE_SHARES)
IMAGE_ONLY_COLUMNS = (
    "setting", "method", "train_frames", "seq", "seed", "epe", "epe_input", "ratio", "overrides",
)  # fmt: skip
_IMAGE_ONLY = ("none", "smarsc")
# the sections of the optional sweeps: title, intro, goal (share of the input EPE), the goal's
# words, the figure panel's title
_SETTINGS = {
    "motion_prior": (
        "(b) A motion prior: motion with a consistent mean",
        [
            "The Table 2 sizes with the `walk_pan` motion (`conf/data/motion_prior.yaml`: a",
            "steady 1.5 rad/s turn about the camera's vertical axis, the same way in every",
            "sequence, with a 1 rad/s handheld shake on top), trained and tested on it.",
        ],
        PAPER_NONE_SHARE,
        f"None and SMARSC EPE <= {100 * PAPER_NONE_SHARE:.1f}% of the input EPE, the paper's None",
        "(b) training curves (walk_pan)",
    ),
    "cue_rich": (
        "(c) Single-image cues: the cue-rich setting",
        [
            "The `corridor` scene with the `pan` motion (`conf/data/cue_rich.yaml`: long",
            "straight vertical edges, an upright camera, a dominant yaw whose direction",
            "changes within every sequence, so that the lean of vertical edges tells the",
            "motion); twice Table 2's schedule.",
        ],
        CUE_RICH_GOAL,
        f"None and SMARSC EPE <= {100 * CUE_RICH_GOAL:.0f}% of the input EPE",
        "(c) training curves (cue-rich)",
    ),
}


def _epoch_curves(job: Any) -> dict[str, list[tuple[int, float]]]:
    """Per-epoch ``train/epe``, ``val/epe`` and ``val/epe_input`` of a job's CSV logger."""
    files = sorted(Path(job.folder).glob("csv/version_*/metrics.csv"))
    if not files:
        raise ReportError(f"{job.folder}: no csv/version_*/metrics.csv (run with logger=csv)")
    curves: dict[str, dict[int, float]] = {}
    with files[-1].open(newline="") as f:
        for r in csv.DictReader(f):
            if not r.get("epoch"):
                continue
            for key in ("train/epe", "train/epe_input", "val/epe", "val/epe_input"):
                v = r.get(key)
                if v not in (None, ""):
                    curves.setdefault(key, {})[int(float(r["epoch"]))] = float(v)
    return {k: sorted(v.items()) for k, v in curves.items()}


def _mean_motion_rows(job: Any, setting: str) -> list[dict[str, Any]]:
    """The training-mean motion reference: every test frame gets the mean of the training
    frames' ground-truth row poses (the motion prior alone, no image)."""
    dm = hydra.utils.instantiate(_resolved(job, "data"))
    dm.prepare_data()
    dm.setup("fit")  # the splits (train frames) and the test loader
    train = dm.splits["train"]
    mean = torch.stack([train.poses[k][f] for k, f in train.index]).double().mean(0)
    m = RsCorrectionMetrics()
    for batch in dm.test_dataloader():
        d = torch.where(batch["depth_mask"], batch["depth"], 1.0).double()
        poses = mean.expand(batch["image"].shape[0], -1, -1)
        flow = rs_to_gs_flow(d, poses, batch["intrinsics"].double(), batch["lut"])
        m.update(flow, batch["flow"], batch["flow_mask"] & batch["depth_mask"], batch["seq_id"])
    res = _metric_rows(m.compute())
    return [_row("mean_motion", s, _seed(job), r, "", setting) for s, r in res.items()]


def _fit_table(jobs: Sequence[Any], ax_curve, ax_overfit) -> list[str]:
    """Markdown lines: per job its training-set EPE (first, last, best epoch), its last
    validation EPE and its test EPE over the input; the curves drawn on ``ax_curve`` (overfit
    runs, ``data.val_on_train``, on ``ax_overfit``)."""
    ftable = []
    for job in jobs:
        method = job_method(job.config)
        data = _resolved(job, "data")
        kind = "8-frame overfit" if data.get("val_on_train") else "training curve"
        curves = _epoch_curves(job)
        train = curves.get("train/epe", [])
        val = curves.get("val/epe", [])
        inp = curves.get("train/epe_input", [])
        if not train:
            raise ReportError(f"{job.folder}: no train/epe (run with model.train_epe=true)")
        first, last = train[0][1], train[-1][1]
        best = min(v for _, v in train)
        ref = inp[-1][1] if inp else math.nan
        tests = [
            fmt_pct(job.metrics[k] / job.metrics[k + "_input"])
            for k in sorted(job.metrics)
            if k.startswith("test/seq") and k.endswith("/epe") and k.count("/") == 2
        ]
        ftable.append(
            [
                METHOD_LABELS[method],
                kind,
                str(len(train)),
                fmt(ref),
                fmt(first),
                fmt(last),
                fmt(best),
                fmt_pct(best / ref) if math.isfinite(ref) else "-",
                fmt(val[-1][1]) if val else "-",
                fmt(curves["val/epe_input"][-1][1]) if curves.get("val/epe_input") else "-",
                ", ".join(tests),
            ]
        )
        ax = ax_overfit if data.get("val_on_train") and ax_overfit is not None else ax_curve
        ax.plot(
            [x + 1 for x, _ in train], [v for _, v in train], label=f"{METHOD_LABELS[method]} train"
        )
        if val:
            ax.plot(
                [x + 1 for x, _ in val],
                [v for _, v in val],
                "--",
                label=f"{METHOD_LABELS[method]} val",
            )
        if math.isfinite(ref):
            ax.axhline(ref, color="k", lw=0.8, ls=":")
    header = [
        "Method",
        "Run",
        "epochs",
        "input EPE (train)",
        "train EPE, epoch 1",
        "train EPE, last",
        "train EPE, best",
        "best / input",
        "val EPE, last",
        "val input EPE",
        "test EPE / input per test sequence",
    ]
    return [
        *markdown_table(header, ftable).splitlines(),
        "",
        "Train EPE: the mean EPE of the training batches as they were trained on "
        "(`model.train_epe`, train-mode batch norm); in the overfit runs the validation frames "
        "are the same 8 training frames (`data.val_on_train`), scored in eval mode.",
    ]


def _train_frames(job: Any) -> int:
    """How many distinct frames a job trained on (the logged ``data/train_frames``, else its
    ``data.train_frames`` option)."""
    n = job.metrics.get("data/train_frames")
    if n is None:
        n = _resolved(job, "data").get("train_frames")
    if n is None:
        raise ReportError(
            f"{job.folder}: neither data/train_frames in metrics.json nor data.train_frames"
        )
    return int(n)


def _job_rows(jobs: Sequence[Any], setting: str, folder: Path) -> list[dict[str, Any]]:
    """Each None / SMARSC job's test sequences, and gyro integration on the same frames (once
    per seed and training-set size), in method, frames, sequence and seed order."""
    rows: list[dict[str, Any]] = []
    seen_gyro: set[tuple[int, int]] = set()
    for job in jobs:
        method = job_method(job.config)
        if method not in _IMAGE_ONLY:
            raise ReportError(f"{job.folder}: {method!r} is not an image-only method")
        seed, frames = _seed(job), _train_frames(job)
        overrides = shlex.join(job.overrides)
        seqs = sorted(
            int(k.split("/")[1][3:])
            for k in job.metrics
            if k.startswith("test/seq") and k.endswith("/epe") and k.count("/") == 2
        )
        for seq in seqs:
            p = f"test/seq{seq:02d}/"
            res = {k: float(job.metrics[p + k]) for k in ("epe", "epe_input", "ratio")}
            rows.append(
                {
                    **_row(method, seq, seed, res, overrides, setting),
                    "train_frames": frames,
                    "setting": setting,
                }
            )
            if (seed, frames) not in seen_gyro and f"{p}gyro_integration/epe" in job.metrics:
                gyro = {
                    "epe": float(job.metrics[p + "gyro_integration/epe"]),
                    "epe_input": res["epe_input"],
                    "ratio": float(job.metrics[p + "gyro_integration/ratio"]),
                }
                rows.append(
                    {
                        **_row("gyro_integration", seq, seed, gyro, overrides, setting),
                        "train_frames": frames,
                    }
                )
        seen_gyro.add((seed, frames))
    if not rows:
        raise ReportError(f"{folder}: no None or SMARSC job")
    for r in rows:
        r["setting"] = setting
    order = {m: i for i, m in enumerate(METHOD_LABELS)}
    rows.sort(key=lambda r: (order[r["method"]], r["train_frames"], r["seq"], r["seed"]))
    return rows


def _with_mean_motion(
    rows: list[dict[str, Any]], jobs: Sequence[Any], setting: str
) -> list[dict[str, Any]]:
    """``rows`` and the training-mean motion of the job that trained on the most frames."""
    job = max(jobs, key=_train_frames)
    frames = _train_frames(job)
    mean = _mean_motion_rows(job, setting)
    return rows + [{**r, "train_frames": frames, "setting": setting} for r in mean]


def _share(rows: Sequence[dict[str, Any]]) -> float:
    """Mean EPE over mean input EPE of ``rows``."""
    return float(np.mean([r["epe"] for r in rows]) / np.mean([r["epe_input"] for r in rows]))


def _per_method_table(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Per test sequence and method: input EPE, EPE, share of the input, ratio (mean +- spread
    over the seeds)."""
    table = []
    for seq in sorted({r["seq"] for r in rows}):
        mine = [r for r in rows if r["seq"] == seq]
        for m in [m for m in METHOD_LABELS if any(r["method"] == m for r in mine)]:
            rs = [r for r in mine if r["method"] == m]
            table.append(
                [
                    f"{seq:02d}",
                    METHOD_LABELS[m],
                    plus_minus([r["epe_input"] for r in rs]),
                    plus_minus([r["epe"] for r in rs]),
                    plus_minus([r["epe"] / r["epe_input"] for r in rs], pct=True),
                    plus_minus([r["ratio"] for r in rs], pct=True),
                ]
            )
    return markdown_table(
        ["Seq.", "Method", "Input", "EPE", "% of input", "Ratio"], table
    ).splitlines()


def _goal_lines(rows: Sequence[dict[str, Any]], goal: float, what: str) -> list[str]:
    """Each None / SMARSC row against ``goal`` (a share of the input EPE), and the verdict."""
    ok_all, lines = True, []
    for r in rows:
        if r["method"] not in _IMAGE_ONLY:
            continue
        share = r["epe"] / r["epe_input"]
        ok = share <= goal
        ok_all &= ok
        lines.append(
            f"- {METHOD_LABELS[r['method']]}, seq {r['seq']:02d}, seed {r['seed']}: "
            f"{r['epe']:.3f} / {r['epe_input']:.3f} px = {100 * share:.1f}% "
            f"{'<=' if ok else '>'} {100 * goal:.1f}%"
        )
    verdict = "**met**" if ok_all else "**missed**"
    return [f"Goal ({what}, every test sequence and seed): {verdict}", "", *lines]


def _curve_lines(rows: Sequence[dict[str, Any]], jobs: Sequence[Any], ax) -> list[str]:
    """The learning-curve table (per method and training-set size: test EPE per sequence and
    its share of the input, the best training-set EPE over the training input) and its plot."""
    table = []
    fit = {}
    for job in jobs:
        curves = _epoch_curves(job)
        train, inp = curves.get("train/epe", []), curves.get("train/epe_input", [])
        if train and inp:
            fit[(job_method(job.config), _train_frames(job), _seed(job))] = (
                min(v for _, v in train) / inp[-1][1]
            )
    seqs = sorted({r["seq"] for r in rows})
    for m in [m for m in METHOD_LABELS if any(r["method"] == m for r in rows)]:
        sizes = sorted({r["train_frames"] for r in rows if r["method"] == m})
        xs, ys = [], []
        for n in sizes:
            mine = [r for r in rows if r["method"] == m and r["train_frames"] == n]
            per_seq = [fmt(float(np.mean([r["epe"] for r in mine if r["seq"] == s]))) for s in seqs]
            best = [v for (mm, nn, _), v in fit.items() if mm == m and nn == n]
            table.append(
                [METHOD_LABELS[m], str(n), *per_seq, fmt_pct(_share(mine)),
                 fmt_pct(float(np.mean(best))) if best else "-"]
            )  # fmt: skip
            xs.append(n)
            ys.append(100 * _share(mine))
        if m in _IMAGE_ONLY:
            ax.plot(xs, ys, "o-", label=METHOD_LABELS[m])
        elif m == "gyro_integration":
            ax.plot(xs, ys, "k:", label=METHOD_LABELS[m])
    ax.axhline(100.0, color="k", lw=0.8)
    ax.axhline(100 * PAPER_NONE_SHARE, color="r", lw=0.8, ls="--", label="the paper's None")
    ax.set_xscale("log")
    ax.minorticks_off()
    sizes = sorted({r["train_frames"] for r in rows})
    ax.set_xticks(sizes, labels=[str(n) for n in sizes])
    ax.set_xlabel("training frames")
    ax.set_ylabel("test EPE, % of the input")
    header = ["Method", "training frames", *(f"EPE seq {s:02d}" for s in seqs), "% of input",
              "train EPE, best / input"]  # fmt: skip
    return markdown_table(header, table).splitlines()


def _conclusion(
    curve: Sequence[dict[str, Any]], prior: Sequence[dict[str, Any]] | None
) -> list[str]:
    """One paragraph from the measured numbers: what more data did, what a motion prior did."""

    def share(rows, method, frames=None):
        mine = [
            r
            for r in rows
            if r["method"] == method and (frames is None or r["train_frames"] == frames)
        ]
        return _share(mine) if mine else math.nan

    sizes = sorted({r["train_frames"] for r in curve if r["method"] == "none"})
    parts = []
    lo, hi = share(curve, "none", sizes[0]), share(curve, "none", sizes[-1])
    s_lo, s_hi = share(curve, "smarsc", sizes[0]), share(curve, "smarsc", sizes[-1])
    helped = min(hi, s_hi) <= 0.9 * min(lo, s_lo)
    parts.append(
        f"With {sizes[0]} to {sizes[-1]} training frames and the same optimiser steps, None's test "
        f"EPE goes from {fmt_pct(lo)} to {fmt_pct(hi)} of the input and SMARSC's from "
        f"{fmt_pct(s_lo)} to {fmt_pct(s_hi)}: "
        + (
            "more data helps."
            if helped
            else "more data alone does not make them learn (within this range)."
        )
    )
    if prior is not None:
        n, mm = share(prior, "none"), share(prior, "mean_motion")
        s = share(prior, "smarsc")
        parts.append(
            f"On motion with a consistent mean (walk_pan) None's test EPE is {fmt_pct(n)} of the "
            f"input and SMARSC's {fmt_pct(s)} (means over the test sequences and seeds; the "
            f"paper's None: {fmt_pct(min(PAPER_NONE_SHARES))} and "
            f"{fmt_pct(max(PAPER_NONE_SHARES))} on TUM-RS), and the training-mean motion alone, "
            f"with no image, gives {fmt_pct(mm)}."
        )
        if min(n, s) < 0.95 * mm:
            parts.append("The networks beat that prior, so they read motion from the image too.")
        else:
            parts.append(
                "The networks learn that prior and nothing beyond it: an image-only network's "
                "margin over the input can come from the dataset's mean motion alone."
            )
        if n <= PAPER_NONE_SHARE:
            parts.append(
                "A margin like the paper's is thus reached without reading the image, and the "
                "zero-mean motion of Table 2 has no such prior to learn: that is why None and "
                "SMARSC stay at the input EPE there."
            )
        else:
            parts.append("Even with a consistent mean the paper's margin is not reached here.")
    return [" ".join(parts)]


def _setting_section(
    title: str,
    intro: Sequence[str],
    sweep: tuple[Path, Sequence[Any]],
    rows: Sequence[dict[str, Any]],
    goal: float,
    what: str,
    ax,
) -> list[str]:
    """Markdown lines of one setting's section: its intro, the sweep's provenance, the
    per-method table, the goal, and the jobs' training curves (drawn on ``ax``)."""
    folder, jobs = Path(sweep[0]), sweep[1]
    return [
        "", f"## {title}", "", *intro, "", *_provenance(jobs, folder), "",
        *_per_method_table(rows), "", *_goal_lines(rows, goal, what), "",
        "Training on it (the same runs):", "", *_fit_table(jobs, ax, None),
    ]  # fmt: skip


def write_image_only(
    folder: str | Path,
    jobs: Sequence[Any],
    out_dir: str | Path,
    command: str,
    prior: tuple[Path, Sequence[Any]] | None = None,
    cue_rich: tuple[Path, Sequence[Any]] | None = None,
    fit: tuple[Path, Sequence[Any]] | None = None,
) -> dict[str, Path]:
    """Write ``image_only.md``, ``image_only.csv`` (columns :data:`IMAGE_ONLY_COLUMNS`) and
    ``image_only.png``.

    Args:
        folder, jobs: the learning curve (``sweep=image_only_curve``: None and SMARSC jobs at
            several ``data.train_frames``; their tests log gyro integration on the same frames).
        out_dir: where the files go.
        command: the report's command line.
        prior: ``(folder, jobs)`` of ``sweep=motion_prior``.
        cue_rich: ``(folder, jobs)`` of ``sweep=cue_rich``.
        fit: ``(folder, jobs)`` of ``sweep=image_only_fit`` (training-set curves, 8-frame
            overfits).
    """
    folder, out = Path(folder), Path(out_dir)
    curve_rows = _with_mean_motion(_job_rows(jobs, "curve", folder), jobs, "curve")
    sweeps = {k: v for k, v in (("motion_prior", prior), ("cue_rich", cue_rich)) if v is not None}
    setting_rows = {
        k: _with_mean_motion(_job_rows(v[1], k, Path(v[0])), v[1], k) for k, v in sweeps.items()
    }
    rows = [*curve_rows, *(r for rs in setting_rows.values() for r in rs)]
    out.mkdir(parents=True, exist_ok=True)
    save_text_atomic(
        out / "image_only.csv",
        csv_table(IMAGE_ONLY_COLUMNS, [[r[c] for c in IMAGE_ONLY_COLUMNS] for r in rows]),
    )
    md = _header(
        "Why image-only learns nothing here: data volume, a motion prior, single-image cues",
        command,
        [
            "None (RsPoseNet without IMU) and SMARSC (VelocityNet, constant velocity) learn the",
            "row motion from the RS image alone. On the simulated Table 2 data (`sim_table2.md`)",
            "they stay at the input EPE; the paper's None reaches "
            f"{fmt_pct(PAPER_NONE_SHARE)} of it or less",
            "on TUM-RS. EPE in pixels at 160 x 128 with the ground-truth depth, as Table 2.",
            "*Training-mean motion*: every test frame corrected with the mean ground-truth row",
            "poses of the training frames (the motion prior alone, no image): what a network that",
            "ignores its image would reach.",
        ],
    )
    md += ["", "## Conclusion", "", *_conclusion(curve_rows, setting_rows.get("motion_prior"))]
    md += ["", "![learning curve and training curves](image_only.png)"]
    written = {"image_only.md": out / "image_only.md", "image_only.csv": out / "image_only.csv"}
    fig = Figure(figsize=(4.4 * (1 + len(sweeps)), 3.6))
    axes = np.atleast_1d(fig.subplots(1, 1 + len(sweeps)))
    md += [
        "",
        "## (a) Data volume: a learning curve",
        "",
        "The Table 2 data with 64 sequences instead of 7 (`conf/data/image_only_curve.yaml`; the",
        "same test sequences 02 and 07), each job trained on `data.train_frames` of its ~4,000",
        "training frames, evenly spread, for the same 400 optimiser steps (10 epochs of 320 frames",
        "drawn afresh: `data.epoch_frames`), so the points differ only in how many distinct frames",
        "they see. Training-mean motion: of the largest set.",
        "",
        *_provenance(jobs, folder),
        "",
        *_curve_lines(curve_rows, jobs, axes[0]),
    ]
    axes[0].set_title("(a) learning curve (Table 2 data)")
    for i, (setting, sweep) in enumerate(sweeps.items(), start=1):
        title, intro, goal, what, panel = _SETTINGS[setting]
        md += _setting_section(title, intro, sweep, setting_rows[setting], goal, what, axes[i])
        axes[i].set_title(panel)
    if fit is not None:
        fig_fit = Figure(figsize=(9.0, 3.6))
        ax_fit = fig_fit.subplots(1, 2)
        md += [
            "",
            "## Can they fit their training frames? (Table 2 data)",
            "",
            *_provenance(fit[1], Path(fit[0])),
            "",
            *_fit_table(fit[1], ax_fit[0], ax_fit[1]),
            "",
            "![training curves and 8-frame overfits](image_only_fit.png)",
        ]
        for ax, title in zip(ax_fit, ("training curves", "8-frame overfit"), strict=True):
            ax.set_title(f"{title} (Table 2 data)")
            ax.set_xlabel("epoch")
            ax.set_ylabel("EPE (px)")
            ax.legend(fontsize=7)
        fig_fit.tight_layout()
        written["image_only_fit.png"] = _write_png(out / "image_only_fit.png", fig_fit)
    for ax in axes[1:]:
        ax.set_xlabel("epoch")
        ax.set_ylabel("EPE (px)")
    for ax in axes:
        if ax.lines:
            ax.legend(fontsize=7)
    fig.tight_layout()
    written["image_only.png"] = _write_png(out / "image_only.png", fig)
    md += ["", "## Wall time", "", *_wall_lines(jobs, folder, "Learning curve")]
    for title, extra in (
        ("Motion prior", prior),
        ("Cue-rich sweep", cue_rich),
        ("Fit diagnostics", fit),
    ):
        if extra is not None:
            md += ["", *_wall_lines(extra[1], Path(extra[0]), title)]
    md.append("")
    save_text_atomic(out / "image_only.md", "\n".join(md))
    return written
