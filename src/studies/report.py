"""Paper tables from finished runs, the library behind ``python -m src.report`` (``src/report.py``
parses the command line and calls :func:`write_report` / :func:`write_table2`).

- **Ablation table** (paper Table 2b, IMU ablation; SMARSC and the references as extra columns when
  present): every job folder below the multirun folder that holds ``metrics.json`` and
  ``.hydra/config.yaml`` is one column, named by its model (VelocityNet = SMARSC, RsPoseNet by
  ``model.sensors``: none / acc / gyr / full -> None / Acc. / Gyr. / Full). Rows: EPE and Ratio
  per test sequence (keys ``test/seqNN/epe``, ``test/seqNN/ratio``, ``test/seqNN/epe_input``),
  and the input EPE as its own column. Jobs of the same column (e.g. seeds) are averaged.
  Written as ``ablation.md``, ``ablation.csv`` and ``ablation.png`` (bar chart of the EPE), and
  ``dashboard.html``: the jobs side by side on one static page (:mod:`src.studies.dashboard`).
- **Data-verification table** (paper Table 1), with ``--verify <verify report JSON>`` (written by
  ``python -m src.prepare verify=true`` as ``verify_report.json`` in the processed folder): EPE
  of RS (input), GS1 (0 by definition), constant velocity and the prediction (``--eval <eval run
  folder>``: its ``metrics.json``), and the ATE of the downstream VO per input when
  ``--odometry <odometry.json>`` is given.

- **Simulated Table 2** (``--table2``; sweep: ``python -m src.train --multirun sweep=sim_table2``):
  per test sequence the mean and spread over seeds of EPE and Ratio of every method (SMARSC, None,
  Acc., Gyr., Full, the gyro-prior RsPoseNet), of gyro integration (logged by every pose job's
  test on the same frames) and of the oracle (ground-truth poses with the predicted depth, logged
  by the RsDepthNet job's test); the wall time, commit and machine of every job (its
  ``run_info.json``); the sweep's command. Written as ``sim_table2.md``, ``sim_table2.csv`` (one
  row per method, sequence and seed, with the job's exact overrides quoted for a shell:
  ``python -m src.train <overrides>`` reproduces the row) and ``sim_table2.png``.
  ``--curve <multirun>`` adds the EPE of jobs that differ in ``data.train_frames`` (a learning
  curve), ``--realistic <multirun>`` the gyro prior against gyro integration on a recording with
  IMU calibration errors.

Everything is read from files; nothing is recomputed.
"""

from __future__ import annotations

import datetime
import json
import math
import re
import shlex
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from src.evaluation.figures import bar_chart
from src.evaluation.metrics import table2_layout
from src.models.labels import COLUMN_ORDER, SENSOR_LABELS, ReportError, method_label, read_yaml
from src.studies.dashboard import write_dashboard
from src.utils.io import save_text_atomic
from src.utils.tables import csv_table, fmt, fmt_pct, markdown_table
from src.utils.utils import code_version

__all__ = [
    "Job",
    "ablation_table",
    "find_jobs",
    "mean_std",
    "plus_minus",
    "table2_rows",
    "verification_table",
    "write_estimated_timing",
    "write_report",
    "write_table2",
]

_SEQ_KEY = re.compile(r"^test/seq(\d+)/(epe|ratio|epe_input)$")


@dataclass(frozen=True)
class Job:
    """One finished job: its folder, label (table column), metrics and composed config."""

    folder: Path
    label: str
    metrics: dict[str, float | None]
    config: dict[str, Any]
    overrides: tuple[str, ...] = ()  # .hydra/overrides.yaml
    run_info: dict[str, Any] = field(default_factory=dict)  # run_info.json, {} when absent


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
        cfg = read_yaml(cfg_path) or {}
        ov_path = job / ".hydra" / "overrides.yaml"
        overrides = (read_yaml(ov_path) or []) if ov_path.is_file() else []
        try:
            label = method_label(cfg, overrides)
        except ReportError as err:
            raise ReportError(f"{cfg_path}: {err}") from err
        jobs.append(
            Job(
                folder=job,
                label=label,
                metrics=metrics,
                config=cfg,
                overrides=tuple(str(o) for o in overrides),
                run_info=_read_run_info(job / "run_info.json"),
            )
        )
    if not jobs:
        raise ReportError(
            f"{root}: no finished job (a folder with metrics.json and .hydra/config.yaml) below it"
        )
    return jobs


def _mean(values: Sequence[float | None]) -> float:
    return mean_std(values)[0]


def _std(values: Sequence[float | None]) -> float:
    """Sample standard deviation (n - 1); NaN below two values."""
    _, std, n = mean_std(values)
    return std if n > 1 else math.nan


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


def _ablation_markdown(t: dict[str, Any]) -> str:
    cols = list(t["columns"])
    header, rows, bold = table2_layout(cols, t["sequences"], t["input"], t["epe"], t["ratio"])
    for i, n in enumerate(t["sequences"]):  # mean ± sample std where a column has several jobs
        for j, c in enumerate(cols):
            if t["runs"][c] < 2:
                continue
            for row, name, pct in ((2 * i, "epe", False), (2 * i + 1, "ratio", True)):
                mean, std = t[name][c][n], t[f"{name}_std"][c][n]
                if math.isfinite(std):
                    text = fmt_pct(mean) if pct else fmt(mean)
                    rows[row][3 + j] = f"{text} ± {(fmt_pct(std) if pct else fmt(std)).rstrip('%')}"
    runs = ", ".join(f"{c}: {k}" for c, k in t["runs"].items())
    spread = (
        " A column of several jobs (e.g. seeds) shows mean ± sample standard deviation."
        if any(k > 1 for k in t["runs"].values())
        else ""
    )
    return markdown_table(header, rows, bold) + (
        "\nEPE in pixels; Ratio = share of test images whose EPE is below their input EPE;"
        f" jobs per column: {runs}.{spread}\n"
    )


def _ablation_csv(t: dict[str, Any]) -> str:
    rows = []
    for n in t["sequences"]:
        rows.append([f"{n:02d}", "epe", t["input"][n], *(t["epe"][c][n] for c in t["columns"])])
        rows.append([f"{n:02d}", "ratio", "", *(t["ratio"][c][n] for c in t["columns"])])
    return csv_table(["seq", "metric", "input", *t["columns"]], rows)


# -------------------------------------------------------------------------- simulated Table 2
TABLE2_METHODS = ("smarsc", "none", "acc", "gyr", "full", "gyro_prior")
TABLE2_REFERENCES = ("gyro_integration", "oracle")
TABLE2_LABELS = {
    "smarsc": "SMARSC",
    **SENSOR_LABELS,
    "gyro_prior": "Gyro prior",
    "gyro_integration": "Gyro integration",
    "oracle": "Oracle",
}
_TABLE2_KEYS = {label: key for key, label in TABLE2_LABELS.items()}
TABLE2_COLUMNS = ("method", "seq", "seed", "epe", "epe_input", "ratio", "overrides")
# the whole sim_table2 sweep must finish within this on a 2-core machine (issue 12)
TABLE2_BUDGET_MIN = 100


def _read_run_info(path: Path) -> dict[str, Any]:
    if not path.is_file():
        return {}
    try:
        return json.loads(path.read_text())
    except json.JSONDecodeError as err:
        raise ReportError(f"{path}: not valid JSON ({err})") from err


def table2_method(config: dict[str, Any]) -> str:
    """``smarsc``, ``none``, ``acc``, ``gyr``, ``full``, ``gyro_prior`` or ``depth`` (the RsDepthNet
    job of the oracle) of a training job's composed config."""
    model = config.get("model")
    if not isinstance(model, dict):
        raise ReportError("not a training job (its config has no model)")
    net = model.get("net") or {}
    if "RsDepthLitModule" in f"{model.get('_target_', '')} {net.get('_target_', '')}":
        return "depth"
    label = method_label(config)  # the labels of the other reports and of src.eval
    if label not in _TABLE2_KEYS:
        sensors = model.get("sensors", net.get("sensors"))
        raise ReportError(f"model.sensors={str(sensors)!r} is not one of {list(SENSOR_LABELS)}")
    return _TABLE2_KEYS[label]


def table2_rows(jobs: Sequence[Job]) -> list[dict[str, Any]]:
    """One row per (method, test sequence, seed): ``TABLE2_COLUMNS`` (epe, epe_input in px).

    Methods from the pose jobs' ``test/seqNN/{epe,epe_input,ratio}``; ``gyro_integration`` from
    ``test/seqNN/gyro_integration/*`` of one pose job per seed (the same frames in every pose job:
    the gyro-prior job's, else the first in method order); ``oracle`` from the RsDepthNet job's
    ``test/seqNN/oracle/*``.
    """
    rows: list[dict[str, Any]] = []
    gyro_source: dict[int, tuple[int, Job]] = {}
    for job in jobs:
        try:
            method = table2_method(job.config)
        except ReportError as err:
            raise ReportError(f"{job.folder}: {err}") from err
        seed = job.config.get("seed")
        if seed is None:
            raise ReportError(f"{job.folder}: the job has no seed (seed=null)")
        overrides = shlex.join(job.overrides)
        seqs = sorted(
            {int(m.group(1)) for k in job.metrics if (m := _SEQ_KEY.match(k))}
            | {int(m.group(1)) for k in job.metrics if (m := re.match(r"^test/seq(\d+)/", k))}
        )
        if not seqs:
            raise ReportError(f"{job.folder}: no per-sequence test metrics (test/seqNN/...)")

        def add(name: str, prefix: str, n: int, job=job, seed=seed, overrides=overrides) -> None:
            epe = job.metrics.get(f"test/seq{n:02d}/{prefix}epe")
            if epe is None:
                return
            rows.append(
                {
                    "method": name,
                    "seq": n,
                    "seed": int(seed),
                    "epe": float(epe),
                    "epe_input": _num_or_nan(job.metrics.get(f"test/seq{n:02d}/{prefix}epe_input")
                                            or job.metrics.get(f"test/seq{n:02d}/epe_input")),
                    "ratio": _num_or_nan(job.metrics.get(f"test/seq{n:02d}/{prefix}ratio")),
                    "overrides": overrides,
                }
            )  # fmt: skip

        if method == "depth":
            for n in seqs:
                add("oracle", "oracle/", n)
            continue
        for n in seqs:
            add(method, "", n)
        rank = 0 if method == "gyro_prior" else 1 + TABLE2_METHODS.index(method)
        if any(f"test/seq{n:02d}/gyro_integration/epe" in job.metrics for n in seqs) and (
            int(seed) not in gyro_source or rank < gyro_source[int(seed)][0]
        ):
            gyro_source[int(seed)] = (rank, job)
    for seed, (_, job) in sorted(gyro_source.items()):
        overrides = shlex.join(job.overrides)
        for n in sorted({r["seq"] for r in rows}):
            epe = job.metrics.get(f"test/seq{n:02d}/gyro_integration/epe")
            if epe is not None:
                rows.append(
                    {
                        "method": "gyro_integration", "seq": n, "seed": seed, "epe": float(epe),
                        "epe_input": _num_or_nan(job.metrics.get(f"test/seq{n:02d}/epe_input")),
                        "ratio": _num_or_nan(
                            job.metrics.get(f"test/seq{n:02d}/gyro_integration/ratio")
                        ),
                        "overrides": overrides,
                    }
                )  # fmt: skip
    order = {m: i for i, m in enumerate((*TABLE2_METHODS, *TABLE2_REFERENCES))}
    rows.sort(key=lambda r: (order[r["method"]], r["seq"], r["seed"]))
    return rows


def mean_std(values: Sequence[float | None]) -> tuple[float, float, int]:
    """Mean, sample standard deviation (0 for one value) and count of the finite values."""
    vals = [float(v) for v in values if v is not None and math.isfinite(float(v))]
    if not vals:
        return math.nan, math.nan, 0
    mean = sum(vals) / len(vals)
    std = math.sqrt(sum((v - mean) ** 2 for v in vals) / (len(vals) - 1)) if len(vals) > 1 else 0.0
    return mean, std, len(vals)


def plus_minus(values: Sequence[float], pct: bool = False) -> str:
    """``mean ± std`` of :func:`mean_std` (3 decimals, or a percentage), ``-`` when empty."""
    mean, std, n = mean_std(values)
    if n == 0:
        return "-"
    scale, fmt = (100.0, "{:.1f}%") if pct else (1.0, "{:.3f}")
    text = fmt.format(scale * mean)
    return text if n == 1 else f"{text} ± {fmt.format(scale * std).rstrip('%')}"


def _table2_grid(rows: Sequence[dict[str, Any]], methods: Sequence[str]) -> list[str]:
    """Markdown lines: one block per test sequence, rows EPE and Ratio (mean ± std over seeds)."""
    seqs = sorted({r["seq"] for r in rows})
    cols = [m for m in methods if any(r["method"] == m for r in rows)]
    table: list[list[str]] = []
    bold: set[tuple[int, int]] = set()
    for n in seqs:
        mine = [r for r in rows if r["seq"] == n]
        inputs = {r["seed"]: r["epe_input"] for r in mine if r["method"] in TABLE2_METHODS}
        if not inputs:
            inputs = {r["seed"]: r["epe_input"] for r in mine}
        epe = {m: [r["epe"] for r in mine if r["method"] == m] for m in cols}
        ratio = {m: [r["ratio"] for r in mine if r["method"] == m] for m in cols}
        learned = [m for m in cols if m in TABLE2_METHODS]
        best = min(learned, key=lambda m: mean_std(epe[m])[0], default=None)
        if best is not None:
            bold.add((len(table), 3 + cols.index(best)))
        epes = (plus_minus(epe[m]) for m in cols)
        table.append([f"{n:02d}", "EPE", plus_minus(list(inputs.values())), *epes])
        table.append(["", "Ratio", "-", *(plus_minus(ratio[m], True) for m in cols)])
    header = ["Seq.", "", "Input", *(TABLE2_LABELS[m] for m in cols)]
    return markdown_table(header, table, bold).splitlines()


def _goal_lines(
    rows: Sequence[dict[str, Any]], against: Sequence[str] = ("gyro_integration", "full")
) -> list[str]:
    """The gyro prior's goal, checked per sequence and seed: EPE <= each method of ``against``."""
    out = []
    ok_all = True
    for n in sorted({r["seq"] for r in rows}):
        for seed in sorted({r["seed"] for r in rows}):
            mine = {r["method"]: r["epe"] for r in rows if (r["seq"], r["seed"]) == (n, seed)}
            get = {m: mine.get(m) for m in ("gyro_prior", *against)}
            if get["gyro_prior"] is None:
                continue
            vs = []
            for ref in against:
                if get[ref] is None:
                    vs.append(f"{TABLE2_LABELS[ref]} not measured")
                    ok_all = False
                    continue
                ok = get["gyro_prior"] <= get[ref]
                ok_all &= ok
                vs.append(f"{'<=' if ok else '>'} {TABLE2_LABELS[ref]} {get[ref]:.3f}")
            out.append(
                f"- seq {n:02d}, seed {seed}: gyro prior {get['gyro_prior']:.3f} " + ", ".join(vs)
            )
    refs = " and ".join(f"<= {TABLE2_LABELS[m].lower().replace('full', 'Full')}" for m in against)
    goal = f"gyro prior EPE {refs}, both sequences, every seed"
    if not out:
        return [f"Goal ({goal}): not measured (no gyro-prior job)"]
    head = "**met**" if ok_all else "**missed**"
    return [
        f"Goal ({goal}): {head}",
        "",
        *out,
    ]


def _findings(rows: Sequence[dict[str, Any]]) -> list[str]:
    """Measured statements of the table: each method against the input EPE and gyro integration
    (means over seeds and test sequences, from the rows only)."""

    def mean(method: str, key: str = "epe") -> float:
        return mean_std([r[key] for r in rows if r["method"] == method])[0]

    def seqs_where(method: str, better_than: str) -> list[str]:
        out = []
        for n in sorted({r["seq"] for r in rows}):
            a = mean_std([r["epe"] for r in rows if (r["method"], r["seq"]) == (method, n)])[0]
            b = mean_std([r["epe"] for r in rows if (r["method"], r["seq"]) == (better_than, n)])[0]
            if math.isfinite(a) and math.isfinite(b) and a < b:
                out.append(f"{n:02d}")
        return out

    inp = mean_std([r["epe_input"] for r in rows if r["method"] in TABLE2_METHODS])[0]
    gyro = mean("gyro_integration")
    lines = [f"Means over the seeds and both test sequences; input EPE {inp:.3f} px."]
    for m in TABLE2_METHODS:
        e = mean(m)
        if not math.isfinite(e):
            continue
        text = (
            f"- {TABLE2_LABELS[m]}: EPE {e:.3f} px = {100 * e / inp:.1f}% of the input, "
            f"Ratio {100 * mean(m, 'ratio'):.1f}%"
        )
        if math.isfinite(gyro):
            better = seqs_where(m, "gyro_integration")
            text += (
                f"; {e / gyro:.2f}x the EPE of gyro integration ({gyro:.3f} px), better than it "
                f"on {'sequence(s) ' + ', '.join(better) if better else 'no test sequence'}"
            )
        lines.append(text + ".")
    oracle = mean("oracle")
    if math.isfinite(oracle):
        lines.append(
            f"- Oracle (ground-truth poses, predicted depth): {oracle:.3f} px: what RsDepthNet's "
            "depth errors alone cost the full pipeline with perfect poses."
        )
    return lines


def _sweep_command(folder: Path) -> str | None:
    path = folder / "multirun.yaml"
    if not path.is_file():
        return None
    doc = read_yaml(path) or {}
    task = ((doc.get("hydra") or {}).get("overrides") or {}).get("task") or []
    return "python -m src.train --multirun " + " ".join(str(t) for t in task)


def _shown(folder: Path) -> str:
    """A folder as the report shows it: relative to the working folder when inside it."""
    try:
        return str(folder.resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(folder)


def _provenance(jobs: Sequence[Job], folder: Path) -> list[str]:
    infos = [j.run_info for j in jobs]
    commits = sorted({i.get("git_commit") or "unknown" for i in infos})
    dirty = sorted({str(j.folder.relative_to(folder)) for j, i in zip(jobs, infos, strict=True)
                    if i.get("git_dirty")})  # fmt: skip
    machines = sorted(
        {
            f"{m.get('cpu')}, {m.get('cores')} cores, torch {m.get('torch')}"
            f" ({m.get('torch_threads')} thread(s)), {m.get('platform')}"
            for i in infos
            if (m := i.get("machine"))
        }
    )
    lines = [f"- Sweep folder: `{_shown(folder)}`"]
    cmd = _sweep_command(folder)
    lines.append(f"- Sweep command: `{cmd}`" if cmd else "- Sweep command: not recorded")
    lines.append(f"- Commit(s) of the jobs: {', '.join(f'`{c}`' for c in commits)}")
    if dirty:
        lines.append(f"- Job folders run with uncommitted changes: {', '.join(dirty)}")
    lines.append(f"- Machine: {'; '.join(machines) if machines else 'not recorded'}")
    return lines


def _wall_lines(jobs: Sequence[Job], folder: Path) -> list[str]:
    table = []
    total = 0.0

    def order(job: Job) -> tuple[int, str]:
        name = str(job.folder.relative_to(folder))
        return (int(name), name) if name.isdigit() else (1 << 30, name)

    for job in sorted(jobs, key=order):
        wall = job.run_info.get("wall_s")
        total += float(wall or 0.0)
        label = TABLE2_LABELS.get(table2_method(job.config), "RsDepthNet (oracle)")
        minutes = None if wall is None else wall / 60
        table.append([str(job.folder.relative_to(folder)), label, str(job.config.get("seed")),
                      fmt(minutes, 1)])  # fmt: skip
    header = ["job", "method", "seed", "wall time (min)"]
    lines = markdown_table(header, table).splitlines()
    starts = [j.run_info["started"] for j in jobs if j.run_info.get("started")]
    ends = [j.run_info["finished"] for j in jobs if j.run_info.get("finished")]
    lines += ["", f"Sum of the job wall times: {total / 60:.1f} min."]
    if starts and ends:
        first = datetime.datetime.fromisoformat(min(starts))
        last = datetime.datetime.fromisoformat(max(ends))
        elapsed = (last - first).total_seconds() / 60
        verdict = "met" if elapsed <= TABLE2_BUDGET_MIN else "**missed**"
        lines.append(
            f"The sweep ran from {min(starts)} to {max(ends)}: {elapsed:.1f} min of wall-clock "
            f"time (budget {TABLE2_BUDGET_MIN} min on this 2-core machine: {verdict})."
        )
    return lines


def _curve_lines(folder: Path, main_jobs: Sequence[Job]) -> list[str]:
    """The EPE per training-set size of the curve's method: its jobs plus the main sweep's jobs of
    the same method (the full set)."""
    jobs = find_jobs(folder)
    methods = {table2_method(j.config) for j in jobs}
    points: dict[int, dict[int, list[float]]] = {}
    for job in [*jobs, *(j for j in main_jobs if table2_method(j.config) in methods)]:
        frames = job.metrics.get("data/train_frames")
        if frames is None:
            raise ReportError(f"{job.folder}: metrics.json has no data/train_frames")
        for r in table2_rows([job]):
            if r["method"] in methods:
                points.setdefault(int(frames), {}).setdefault(r["seq"], []).append(r["epe"])
    seqs = sorted({n for p in points.values() for n in p})
    lines = [
        f"Learning curve of {', '.join(TABLE2_LABELS[m] for m in sorted(methods))} over the "
        f"number of training frames (`{_shown(folder)}`, command "
        f"`{_sweep_command(folder) or 'not recorded'}`; the largest set is the main sweep's):",
        "",
    ]
    header = ["training frames", *(f"EPE seq {n:02d}" for n in seqs)]
    table = [[str(f), *(plus_minus(points[f].get(n, [])) for n in seqs)] for f in sorted(points)]
    lines += markdown_table(header, table).splitlines()
    means = {f: mean_std([e for n in seqs for e in points[f].get(n, [])])[0] for f in points}
    inp = mean_std(
        [r["epe_input"] for j in main_jobs for r in table2_rows([j]) if r["method"] in methods]
    )[0]
    if means and math.isfinite(inp):
        lo, hi = min(means.values()), max(means.values())
        lines += [
            "",
            f"From {min(points)} to {max(points)} training frames the mean EPE stays between "
            f"{lo:.3f} and {hi:.3f} px, {100 * lo / inp:.1f}% to {100 * hi / inp:.1f}% of the "
            f"input EPE ({inp:.3f} px).",
        ]
    return lines


def _not_varied(jobs: Sequence[Job]) -> list[str]:
    """What every pose job of the sweep shares (so its effect on the table is not measured):
    the backbone and its initialisation, and the image size."""
    pose = [j for j in jobs if "backbone" in (j.config.get("model") or {})]
    backbones = {
        (j.config["model"]["backbone"], j.config["model"].get("backbone_weights")) for j in pose
    }
    sizes = {
        tuple(((j.config.get("data") or {}).get("prepare") or {}).get("resolution") or ())
        for j in pose
    }
    if len(backbones) != 1 or len(sizes) != 1 or not next(iter(sizes)):
        return []
    (name, weights), ((w, h),) = next(iter(backbones)), sizes
    init = "random weights" if weights in (None, "random") else f"weights {weights!r}"
    return [
        f"- Not varied in this sweep, so not measured: every pose network is a {name} from {init} "
        f"and sees {w} x {h} images; how much ImageNet weights or a larger resolution would help "
        "None and Acc. is open."
    ]


def write_table2(
    multirun: str | Path,
    out_dir: str | Path | None = None,
    curve: str | Path | None = None,
    realistic: str | Path | None = None,
    command: str | None = None,
) -> dict[str, Path]:
    """Write ``sim_table2.md``, ``sim_table2.csv`` and ``sim_table2.png`` from a sweep folder.

    ``command`` (the report's own command line, recorded in the Markdown) defaults to the
    equivalent ``python -m src.report ...`` of the arguments.

    Returns:
        name -> written path.
    """
    folder = Path(multirun)
    jobs = find_jobs(folder)
    rows = table2_rows(jobs)
    out = Path(out_dir or folder)
    if command is None:
        extra = [*(["--curve", str(curve)] if curve else []),
                 *(["--realistic", str(realistic)] if realistic else [])]  # fmt: skip
        command = shlex.join(
            ["python", "-m", "src.report", str(folder), "--table2", "--out", str(out), *extra]
        )
    out.mkdir(parents=True, exist_ok=True)
    table = [[r["method"], r["seq"], r["seed"], r["epe"], r["epe_input"], r["ratio"],
              r["overrides"]] for r in rows]  # fmt: skip
    _write(out / "sim_table2.csv", csv_table(TABLE2_COLUMNS, table))
    seeds = sorted({r["seed"] for r in rows})
    md = [
        "# Table 2 on simulated TUM-like data",
        "",
        "Written by `python -m src.report <sweep folder> --table2` from the sweep's files; EPE in",
        "pixels at the processed size, with the ground-truth depth (paper Eq. 5: it isolates the",
        "pose network), mean ± standard deviation over the seeds "
        f"({', '.join(map(str, seeds))}); Ratio = share of test images whose EPE is below their",
        "input EPE. Gyro integration: the row gyroscope integrated from row 0 (no learning).",
        "Oracle: the ground-truth row poses with RsDepthNet's predicted depth (what the depth",
        "errors alone cost). Bold: the best learned method.",
        "",
        f"- Report: `{command}` at commit `{code_version().get('git_commit') or 'unknown'}`",
        *_provenance(jobs, folder),
        "",
        *_table2_grid(rows, (*TABLE2_METHODS, *TABLE2_REFERENCES)),
        "",
        *_goal_lines(rows),
        "",
        "## Findings (measured)",
        "",
        *_findings(rows),
        *_not_varied(jobs),
        "",
    ]
    if curve is not None:
        md += ["## Data size", "", *_curve_lines(Path(curve), jobs), ""]
    if realistic is not None:
        rjobs = find_jobs(realistic)
        rrows = table2_rows(rjobs)
        md += [
            "## With IMU calibration errors",
            "",
            *_provenance(rjobs, Path(realistic)),
            "",
            *_table2_grid(rrows, (*TABLE2_METHODS, *TABLE2_REFERENCES)),
            "",
            *_goal_lines(rrows, against=("gyro_integration",)),
            "",
        ]
    md += ["## Wall time per job", "", *_wall_lines(jobs, folder), ""]
    _write(out / "sim_table2.md", "\n".join(md))
    methods = [
        m for m in (*TABLE2_METHODS, *TABLE2_REFERENCES) if any(r["method"] == m for r in rows)
    ]
    seqs = sorted({r["seq"] for r in rows})
    stats = {
        m: [mean_std([r["epe"] for r in rows if (r["method"], r["seq"]) == (m, n)]) for n in seqs]
        for m in methods
    }
    inputs = [mean_std([r["epe_input"] for r in rows if r["seq"] == n])[0] for n in seqs]
    png = bar_chart(
        out / "sim_table2.png",
        [f"seq {n:02d}" for n in seqs],
        {TABLE2_LABELS[m]: [s[0] for s in stats[m]] for m in methods},
        ylabel="EPE (px)",
        title=f"Simulated Table 2: EPE per test sequence (mean ± std over {len(seeds)} seeds)",
        reference=inputs,
        errors={TABLE2_LABELS[m]: [s[1] for s in stats[m]] for m in methods},
    )
    return {"sim_table2.md": out / "sim_table2.md", "sim_table2.csv": out / "sim_table2.csv",
            "sim_table2.png": png}  # fmt: skip


def write_estimated_timing(
    stated: str | Path, estimated: str | Path, out_dir: str | Path, command: str
) -> dict[str, Path]:
    """``estimated_timing.md`` / ``.csv``: the realistic-IMU Table 2 row (gyro integration and
    the gyro prior) with the timing the recordings state (``stated``: a
    ``sweep=sim_table2_realistic`` multirun) against the timing estimated from one of them
    (``estimated``: ``sweep=sim_table2_realistic_calibrated``, whose data config names the
    camchain ``python -m src.calibrate`` wrote: its offset and readout are reported beside the
    simulator's true ones)."""
    from src.data.tumrs import read_rs_timing

    runs = {"stated": find_jobs(stated), "estimated": find_jobs(estimated)}
    rows = {k: [r for r in table2_rows(v) if r["method"] in ("gyro_prior", "gyro_integration")]
            for k, v in runs.items()}  # fmt: skip
    timing_lines = []
    for name, jobs in runs.items():
        cfg = OmegaConf.create(jobs[0].config)  # the paths resolve outside Hydra too
        true_ms = float(OmegaConf.select(cfg, "data.sim.imu.time_offset_s", default=0.0)) * 1e3
        chain = OmegaConf.select(cfg, "data.prepare.timing_camchain", default=None)
        if chain:
            shift, delay = read_rs_timing(chain)
            delay_text = "the stated one" if delay is None else f"{delay * 1e6:.4f} us"
            timing_lines.append(
                f"- {name}: offset {shift * 1e3:+.3f} ms, row delay {delay_text} (from "
                f"`{chain}`); the simulator's true offset {true_ms:+.3f} ms"
            )
            made = Path(chain).parent / "calibration.json"  # src.calibrate's record beside it
            if made.is_file():
                cal = json.loads(made.read_text())
                timing_lines.append(
                    f"  - written by `python -m src.calibrate input={cal['input']} "
                    f"out_dir={Path(chain).parent}`: offset "
                    f"{cal['timeshift_cam_imu_s'] * 1e3:+.3f} +- "
                    f"{cal['uncertainty']['timeshift_cam_imu_s'] * 1e3:.3f} ms"
                )
        else:
            timing_lines.append(
                f"- {name}: the camchain's (offset 0); the simulator's true offset "
                f"{true_ms:+.3f} ms"
            )
    table, csv_rows = [], []
    for method in ("gyro_integration", "gyro_prior"):
        for n in sorted({r["seq"] for r in rows["stated"]}):
            vals = {k: mean_std([r["epe"] for r in v if (r["method"], r["seq"]) == (method, n)])
                    for k, v in rows.items()}  # fmt: skip
            (a, sa, na), (b, sb, nb) = vals["stated"], vals["estimated"]
            change = 100 * (b / a - 1) if na and nb else math.nan
            table.append([TABLE2_LABELS[method], f"{n:02d}", f"{a:.4f} ± {sa:.4f} ({na})",
                          f"{b:.4f} ± {sb:.4f} ({nb})", f"{change:+.1f} %"])  # fmt: skip
            csv_rows.append([method, n, a, b, change])
    grid = {k: mean_std([r["epe"] for r in v if r["method"] == "gyro_prior"])[0]
            for k, v in rows.items()}  # fmt: skip
    gyro = {k: mean_std([r["epe"] for r in v if r["method"] == "gyro_integration"])[0]
            for k, v in rows.items()}  # fmt: skip
    verdict = [
        f"- gyro prior vs gyro integration, mean over sequences and seeds: stated "
        f"{grid['stated']:.4f} vs {gyro['stated']:.4f} px "
        f"({'better' if grid['stated'] <= gyro['stated'] else 'worse'}); estimated "
        f"{grid['estimated']:.4f} vs {gyro['estimated']:.4f} px "
        f"({'better' if grid['estimated'] <= gyro['estimated'] else 'worse'})"
    ]
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    md = [
        "# The realistic-IMU Table 2 row with the timing estimated from the recording",
        "",
        "EPE (px, ground-truth depth, 160 x 128) of gyro integration and the gyro-prior "
        "RsPoseNet on the realistic-IMU data (3 ms camera-IMU offset unknown to the processing, "
        "0.5 % gyro scale, 0.2 deg misalignment), mean ± std (seeds) per test sequence, with the "
        "timing the recordings state and with the one `python -m src.calibrate` estimated from "
        "training sequence 1 alone (frames and gyroscope; the scale and misalignment errors stay).",
        "",
        f"- Report: `{command}` at commit `{code_version().get('git_commit') or 'unknown'}`",
        "",
        "Timing used:",
        "",
        *timing_lines,
        "",
        markdown_table(["method", "seq", "stated timing", "estimated timing", "change"], table),
        *verdict,
        "",
    ]
    for name, jobs in runs.items():
        md += [f"## {name} timing", "", *_provenance(jobs, Path(stated if name == "stated"
                                                                 else estimated)), ""]  # fmt: skip
    _write(out / "estimated_timing.md", "\n".join(md))
    header = ["method", "seq", "epe_stated", "epe_estimated", "change_pct"]
    _write(out / "estimated_timing.csv", csv_table(header, csv_rows))
    return {"estimated_timing.md": out / "estimated_timing.md",
            "estimated_timing.csv": out / "estimated_timing.csv"}  # fmt: skip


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
    table = [[row, *(vals[c] for c in cols)] for row, vals in t.items()]
    what = f"sequence {seq:02d}"
    return (
        markdown_table(["Images", *cols], table)
        + f"\nData verification ({what}); '-' = not measured.\n"
    )


def _write(path: Path, text: str) -> None:
    save_text_atomic(path, text)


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
    # read and check everything before making the output folder
    jobs = find_jobs(multirun) if multirun is not None else []
    table = ablation_table(jobs) if multirun is not None else None
    out = Path(out_dir or multirun or Path(verify).parent)
    out.mkdir(parents=True, exist_ok=True)
    written: dict[str, Path] = {}
    if table is not None:
        t = table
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
        written["dashboard.html"] = write_dashboard(
            Path(multirun), jobs, t, written["ablation.png"], out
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
        cols = list(vt["EPE (px)"])
        table = [[row, *(vals[c] for c in cols)] for row, vals in vt.items()]
        _write(out / "verification.csv", csv_table(["metric", *cols], table))
        written["verification.md"], written["verification.csv"] = (
            out / "verification.md",
            out / "verification.csv",
        )
    return written
