"""Paper tables from finished runs: ``python -m src.report <multirun folder> [options]``.

- **Ablation table** (paper Table 2b, IMU ablation; SMARSC and the references as extra columns when
  present): every job folder below the multirun folder that holds ``metrics.json`` and
  ``.hydra/config.yaml`` is one column, named by its model (VelocityNet = SMARSC, RsPoseNet by
  ``model.sensors``: none / acc / gyr / full -> None / Acc. / Gyr. / Full). Rows: EPE and Ratio
  per test sequence (keys ``test/seqNN/epe``, ``test/seqNN/ratio``, ``test/seqNN/epe_input``),
  and the input EPE as its own column. Jobs of the same column (e.g. seeds) are averaged.
  Written as ``ablation.md``, ``ablation.csv`` and ``ablation.png`` (bar chart of the EPE).
- **Data-verification table** (paper Table 1), with ``--verify <verify report JSON>`` (written by
  ``python -m src.prepare verify=true`` as ``verify_report.json`` in the processed folder): EPE
  of RS (input), GS1 (0 by definition), constant velocity and the prediction (``--eval <eval run
  folder>``: its ``metrics.json``), and the ATE of the downstream VO per input when
  ``--odometry <odometry.json>`` is given.

Everything is read from files; nothing is recomputed.
"""

from __future__ import annotations

import argparse
import csv
import io
import json
import math
import os
import re
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from src.evaluation.figures import bar_chart

__all__ = [
    "Job",
    "ablation_table",
    "find_jobs",
    "main",
    "method_label",
    "verification_table",
    "write_report",
]

SENSOR_LABELS = {"none": "None", "acc": "Acc.", "gyr": "Gyr.", "full": "Full"}
COLUMN_ORDER = ["SMARSC", "None", "Acc.", "Gyr.", "Full"]
_SEQ_KEY = re.compile(r"^test/seq(\d+)/(epe|ratio|epe_input)$")


class ReportError(ValueError):
    """A run folder cannot be reported; the message names the folder or file."""


@dataclass(frozen=True)
class Job:
    """One finished job: its folder, label (table column), metrics and composed config."""

    folder: Path
    label: str
    metrics: dict[str, float | None]
    config: dict[str, Any]


def _read_yaml(path: Path) -> Any:
    try:
        return yaml.safe_load(path.read_text())
    except yaml.YAMLError as err:
        raise ReportError(f"{path}: not valid YAML ({err})") from err


def method_label(config: dict[str, Any], overrides: Sequence[str] = ()) -> str:
    """Column name of a job from its composed config (``.hydra/config.yaml``) and overrides.

    VelocityNet -> ``SMARSC``; a pose model -> ``SENSOR_LABELS[model.sensors]`` (the override
    ``model.sensors=...`` wins over the config, as Hydra composed it anyway); a model without
    either -> its ``experiment`` override or the network class name. An eval job
    (``python -m src.eval``: ``pose_ckpt`` instead of ``model``) is named by the training run
    config of its pose checkpoint.
    """
    if "model" not in config and (config.get("pose_ckpt") or config.get("ckpt_path")):
        ckpt = Path(str(config.get("pose_ckpt") or config.get("ckpt_path")))
        for parent in ckpt.parents:
            run_cfg = parent / ".hydra" / "config.yaml"
            if run_cfg.is_file():
                return method_label(_read_yaml(run_cfg) or {})
        raise ReportError(f"pose_ckpt={ckpt}: no training run config (.hydra/config.yaml) above it")
    model = config.get("model") or {}
    net = model.get("net") or {}
    target = str(net.get("_target_", model.get("_target_", "")))
    if "VelocityNet" in target:
        return "SMARSC"
    sensors = model.get("sensors", net.get("sensors"))
    for ov in overrides:
        key, _, value = ov.lstrip("+~").partition("=")
        if key in ("model.sensors", "model.net.sensors"):
            sensors = value
    if sensors is not None:
        if str(sensors) not in SENSOR_LABELS:
            raise ReportError(f"model.sensors={sensors!r} is not one of {list(SENSOR_LABELS)}")
        return SENSOR_LABELS[str(sensors)]
    for ov in overrides:
        if ov.startswith("experiment="):
            return ov.split("=", 1)[1]
    return target.rsplit(".", 1)[-1] or "model"


def find_jobs(folder: str | Path) -> list[Job]:
    """Every job below ``folder`` with ``metrics.json`` and ``.hydra/config.yaml``, sorted.

    Raises:
        ReportError: the folder does not exist, or holds no finished job.
    """
    root = Path(folder)
    if not root.is_dir():
        raise ReportError(f"{root}: multirun folder does not exist")
    jobs = []
    for metrics_path in sorted(root.rglob("metrics.json")):
        job = metrics_path.parent
        cfg_path = job / ".hydra" / "config.yaml"
        if not cfg_path.is_file():
            continue
        try:
            metrics = json.loads(metrics_path.read_text())
        except json.JSONDecodeError as err:
            raise ReportError(f"{metrics_path}: not valid JSON ({err})") from err
        cfg = _read_yaml(cfg_path) or {}
        ov_path = job / ".hydra" / "overrides.yaml"
        overrides = (_read_yaml(ov_path) or []) if ov_path.is_file() else []
        try:
            label = method_label(cfg, overrides)
        except ReportError as err:
            raise ReportError(f"{cfg_path}: {err}") from err
        jobs.append(Job(folder=job, label=label, metrics=metrics, config=cfg))
    if not jobs:
        raise ReportError(
            f"{root}: no finished job (a folder with metrics.json and .hydra/config.yaml) below it"
        )
    return jobs


def _finite(values: Sequence[float | None]) -> list[float]:
    return [float(v) for v in values if v is not None and math.isfinite(float(v))]


def _mean(values: Sequence[float | None]) -> float:
    vals = _finite(values)
    return sum(vals) / len(vals) if vals else math.nan


def _std(values: Sequence[float | None]) -> float:
    """Sample standard deviation (n - 1); NaN below two values."""
    vals = _finite(values)
    if len(vals) < 2:
        return math.nan
    m = sum(vals) / len(vals)
    return math.sqrt(sum((v - m) ** 2 for v in vals) / (len(vals) - 1))


def ablation_table(jobs: Sequence[Job]) -> dict[str, Any]:
    """Collect the per-sequence EPE / Ratio of every column.

    Returns:
        ``{"columns": [labels], "runs": {label: n jobs}, "sequences": [N...],
        "input": {N: epe}, "epe": {label: {N: epe}}, "ratio": {label: {N: ratio}}}``: the means
        over a column's jobs, and ``"epe_std"`` / ``"ratio_std"`` (same layout) their sample
        standard deviations (NaN for a column of one job).
    """
    by_label: dict[str, list[Job]] = {}
    for job in jobs:
        by_label.setdefault(job.label, []).append(job)
    columns = [c for c in COLUMN_ORDER if c in by_label] + sorted(set(by_label) - set(COLUMN_ORDER))
    seqs: set[int] = set()
    for job in jobs:
        seqs |= {int(m.group(1)) for k in job.metrics if (m := _SEQ_KEY.match(k))}
    if not seqs:
        raise ReportError(
            "no job has per-sequence test metrics (test/seqNN/epe); jobs: "
            + ", ".join(str(j.folder) for j in jobs)
        )
    sequences = sorted(seqs)

    def val(job: Job, n: int, name: str) -> float | None:
        return job.metrics.get(f"test/seq{n:02d}/{name}")

    table = {
        "columns": columns,
        "runs": {c: len(by_label[c]) for c in columns},
        "sequences": sequences,
        "input": {n: _mean([val(j, n, "epe_input") for j in jobs]) for n in sequences},
        "epe": {
            c: {n: _mean([val(j, n, "epe") for j in by_label[c]]) for n in sequences}
            for c in columns
        },
        "ratio": {
            c: {n: _mean([val(j, n, "ratio") for j in by_label[c]]) for n in sequences}
            for c in columns
        },
    }
    # spread over the jobs of a column (seeds): NaN where a column has one job
    for name in ("epe", "ratio"):
        table[f"{name}_std"] = {
            c: {n: _std([val(j, n, name) for j in by_label[c]]) for n in sequences} for c in columns
        }
    return table


def _f(x: float, pct: bool = False) -> str:
    if x is None or not math.isfinite(x):
        return "-"
    return f"{100 * x:.1f}%" if pct else f"{x:.3f}"


def _ablation_markdown(t: dict[str, Any]) -> str:
    cols = t["columns"]
    lines = [
        "| Seq. | | Input | " + " | ".join(cols) + " |",
        "|" + "---|" * (3 + len(cols)),
    ]

    def cell(name: str, c: str, n: int, best: float, pct: bool = False) -> str:
        mean, std = t[name][c][n], t[f"{name}_std"][c][n]
        text = f"**{_f(mean, pct)}**" if mean == best else _f(mean, pct)
        return text + (f" ± {_f(std, pct)}" if math.isfinite(std) else "")

    for n in t["sequences"]:
        epe = [t["epe"][c][n] for c in cols]
        rat = [t["ratio"][c][n] for c in cols]
        best = min((e for e in epe if math.isfinite(e)), default=math.nan)
        best_r = max((r for r in rat if math.isfinite(r)), default=math.nan)
        lines.append(
            f"| {n:02d} | EPE | {_f(t['input'][n])} | "
            + " | ".join(cell("epe", c, n, best) for c in cols)
            + " |"
        )
        lines.append(
            "| | Ratio | - | " + " | ".join(cell("ratio", c, n, best_r, True) for c in cols) + " |"
        )
    runs = ", ".join(f"{c}: {k}" for c, k in t["runs"].items())
    spread = (
        " A column of several jobs (e.g. seeds) shows mean ± sample standard deviation."
        if any(k > 1 for k in t["runs"].values())
        else ""
    )
    return (
        "\n".join(lines)
        + "\n\nEPE in pixels; Ratio = share of test images whose EPE is below their input EPE;"
        + f" jobs per column: {runs}.{spread}\n"
    )


def _ablation_csv(t: dict[str, Any]) -> str:
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow(["seq", "metric", "input", *t["columns"]])
    for n in t["sequences"]:
        w.writerow(
            [f"{n:02d}", "epe", _num(t["input"][n])] + [_num(t["epe"][c][n]) for c in t["columns"]]
        )
        w.writerow([f"{n:02d}", "ratio", ""] + [_num(t["ratio"][c][n]) for c in t["columns"]])
    return buf.getvalue()


def _num(x: float) -> str:
    return "" if x is None or not math.isfinite(x) else f"{x:.6g}"


# ------------------------------------------------------------------------ data verification
def _get(d: dict[str, Any], *paths: str) -> float:
    """First numeric value found at one of the ``a/b/c`` key paths of a nested dict, else NaN."""
    for p in paths:
        node: Any = d
        for part in p.split("/"):
            node = node.get(part) if isinstance(node, dict) else None
            if node is None:
                break
        if isinstance(node, int | float) and not isinstance(node, bool):
            return float(node)
    return math.nan


def _num_or_nan(x: Any) -> float:
    return float(x) if isinstance(x, int | float) and not isinstance(x, bool) else math.nan


def verification_table(
    verify: dict[str, Any],
    eval_metrics: dict[str, Any] | None = None,
    odometry: dict[str, Any] | None = None,
    seq: int | None = None,
) -> dict[str, dict[str, float]]:
    """Table 1 of the paper: EPE (px) and ATE (m) of RS, GS1, constant-velocity GS1 and prediction.

    Args:
        verify: the processing verify report (``verify_report.json`` of ``python -m src.prepare
            verify=true``: ``{"seqNN": {...}}``, keys ``VERIFY_KEYS``).
        eval_metrics: ``metrics.json`` of ``python -m src.eval`` (prediction column).
        odometry: ``odometry.json`` of ``python -m src.eval`` (ATE row: rs / gs1 / corrected).
        seq: the sequence of the table (the paper: 2); None = the report's only sequence.

    Returns:
        ``{"EPE (px)": {column: value}, "ATE (m)": {column: value}}`` with the columns
        ``RS``, ``GS1``, ``GS1 const. vel.``, ``GS1 pred``.
    """
    seqs = sorted(k for k in verify if re.fullmatch(r"seq\d+", k))
    if seq is None:
        if len(seqs) != 1:
            raise ReportError(f"the verify report holds {seqs}: choose one with --seq N")
        seq = int(seqs[0][3:])
    node = verify.get(f"seq{seq:02d}")
    if node is None:
        raise ReportError(f"the verify report has no sequence {seq} (it holds {seqs})")
    epe = {
        "RS": _get(node, *VERIFY_KEYS["input"]),
        "GS1": 0.0,
        "GS1 const. vel.": _get(node, *VERIFY_KEYS["constant_velocity"]),
        "GS1 pred": math.nan,
    }
    if eval_metrics is not None:
        epe["GS1 pred"] = _num_or_nan(eval_metrics.get(f"test/seq{seq:02d}/epe"))
    ate = dict.fromkeys(epe, math.nan)
    if odometry is not None:
        cols = (
            ("RS", "rs"),
            ("GS1", "gs1"),
            ("GS1 const. vel.", "gs1_cv"),
            ("GS1 pred", "corrected"),
        )
        for col, name in cols:
            ate[col] = _get(odometry, f"{name}/ate_rmse")
    return {"EPE (px)": epe, "ATE (m)": ate}


# the keys of the verify report, in the order tried (a/b = nested)
VERIFY_KEYS = {
    "input": ("table1_input_epe_px",),
    "constant_velocity": ("table1_cv_epe_px",),
}


def _verification_markdown(t: dict[str, dict[str, float]], seq: int) -> str:
    cols = list(t["EPE (px)"])
    lines = ["| Images | " + " | ".join(cols) + " |", "|" + "---|" * (1 + len(cols))]
    for row, vals in t.items():
        lines.append(f"| {row} | " + " | ".join(_f(vals[c]) for c in cols) + " |")
    what = f"sequence {seq:02d}"
    return "\n".join(lines) + f"\n\nData verification ({what}); '-' = not measured.\n"


def _write(path: Path, text: str) -> None:
    tmp = path.with_name(f".{path.name}.tmp{os.getpid()}")
    tmp.write_text(text)
    os.replace(tmp, path)


def write_report(
    multirun: str | Path | None,
    out_dir: str | Path | None = None,
    verify: str | Path | None = None,
    eval_run: str | Path | None = None,
    odometry: str | Path | None = None,
    seq: int | None = None,
) -> dict[str, Path]:
    """Write the ablation table (from ``multirun``) and the verification table (from ``verify``).

    Returns:
        name -> written path.
    """
    if multirun is None and verify is None:
        raise ReportError("give a multirun folder and/or --verify <verify report JSON>")
    out = Path(out_dir or multirun or Path(verify).parent)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    if multirun is not None:
        t = ablation_table(find_jobs(multirun))
        _write(out / "ablation.md", _ablation_markdown(t))
        _write(out / "ablation.csv", _ablation_csv(t))
        written["ablation.md"], written["ablation.csv"] = out / "ablation.md", out / "ablation.csv"
        written["ablation.png"] = bar_chart(
            out / "ablation.png",
            [f"seq {n:02d}" for n in t["sequences"]],
            {c: [t["epe"][c][n] for n in t["sequences"]] for c in t["columns"]},
            ylabel="EPE (px)",
            title="IMU ablation: EPE per test sequence",
            reference=[t["input"][n] for n in t["sequences"]],
        )
    if verify is not None:
        vpath = Path(verify)
        if not vpath.is_file():
            raise ReportError(f"{vpath}: verify report does not exist")
        v = json.loads(vpath.read_text())
        ev = None
        if eval_run is not None:
            mp = Path(eval_run) / "metrics.json" if Path(eval_run).is_dir() else Path(eval_run)
            if not mp.is_file():
                raise ReportError(f"{mp}: eval metrics.json does not exist")
            ev = json.loads(mp.read_text())
        od = None
        if odometry is not None:
            op = Path(odometry)
            if not op.is_file():
                raise ReportError(f"{op}: odometry results do not exist")
            od = json.loads(op.read_text())
        vt = verification_table(v, ev, od, seq)
        if seq is None:
            seq = int(next(k for k in v if re.fullmatch(r"seq\d+", k))[3:])
        _write(out / "verification.md", _verification_markdown(vt, seq))
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        cols = list(vt["EPE (px)"])
        w.writerow(["metric", *cols])
        for row, vals in vt.items():
            w.writerow([row] + [_num(vals[c]) for c in cols])
        _write(out / "verification.csv", buf.getvalue())
        written["verification.md"], written["verification.csv"] = (
            out / "verification.md",
            out / "verification.csv",
        )
    return written


def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    """CLI of ``python -m src.report``."""
    p = argparse.ArgumentParser(prog="python -m src.report", description=__doc__.split("\n\n")[0])
    p.add_argument("multirun", nargs="?", help="multirun folder (e.g. logs/train/multiruns/<time>)")
    p.add_argument("--out", help="output folder (default: the multirun folder)")
    p.add_argument("--verify", help="verify report JSON of python -m src.prepare")
    p.add_argument("--eval", dest="eval_run", help="eval run folder (or its metrics.json)")
    p.add_argument("--odometry", help="odometry.json of an eval run")
    p.add_argument("--seq", type=int, default=None, help="sequence of the verification table")
    args = p.parse_args(argv)
    try:
        written = write_report(
            args.multirun, args.out, args.verify, args.eval_run, args.odometry, args.seq
        )
    except ReportError as err:
        p.exit(2, f"error: {err}\n")
    for name, path in written.items():
        print(f"{name}: {path}")
    for name in ("ablation.md", "verification.md"):
        if name in written:
            print(written[name].read_text())
    return written


if __name__ == "__main__":
    main()
