"""Tables of the work beyond gyro integration (``python -m src.report ... --beyond-gyro`` /
``--error-budget``; results in ``docs/results/``; the image-only study is
:mod:`src.studies.image_only`, which shares this module's job helpers).

- **Beyond gyro** (``beyond_gyro.md/.csv``): the models that learn what gyro integration misses
  (``ImuWindowPoseNet``, ``src.models.components.imu_window_posenet``), the gyro-prior RsPoseNet and
  its parts, against gyro integration on the same frames. The true-depth EPE of each job and the
  gyro integration beside it are the job's own test metrics (``metrics.json``); the EPE with
  RsDepthNet's depth, the sequences recorded afresh with another scene seed and the gyro prior's
  parts are measured here by evaluating each job's ``checkpoints/best.ckpt``
  (:func:`evaluate_pose_job`), which first reproduces the job's logged test EPE (a mismatch is an
  error: the evaluation would not be the job's).
- **Error budget** (``error_budget.md/.csv``): :mod:`src.studies.error_budget` on the test
  sequences of a sweep's RsDepthNet job, with its depth as the second column.

The jobs are the report's (``src.report.find_jobs``: objects with ``folder``, ``metrics``,
``config`` = the composed ``.hydra/config.yaml``, ``overrides``, ``run_info``).
"""

from __future__ import annotations

import csv
import datetime
import math
import shlex
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import hydra
import torch
from matplotlib.figure import Figure
from omegaconf import OmegaConf

from src.data.tumrs import find_sequences
from src.formats.processed import POSE_SCALE
from src.geometry import rs_to_gs_flow
from src.geometry.imu import gyro_row_rotations
from src.models.checkpoints import load_checkpoint_model
from src.models.labels import ReportError
from src.models.metrics import RsCorrectionMetrics
from src.studies.error_budget import BUDGET_ROWS, score_budget, sim_signals
from src.studies.report import mean_std, plus_minus
from src.utils.io import atomic_path, save_text_atomic
from src.utils.tables import csv_table, fmt, markdown_table
from src.utils.utils import code_version

__all__ = [
    "BEYOND_COLUMNS",
    "GOAL_FACTOR",
    "METHOD_LABELS",
    "beyond_gyro_rows",
    "data_config",
    "evaluate_pose_job",
    "job_method",
    "write_beyond_gyro",
    "write_error_budget",
]

# the sim_table2 CSV's columns, then the RsDepthNet column and which data the row is on
BEYOND_COLUMNS = (
    "method",
    "seq",
    "seed",
    "epe",
    "epe_input",
    "ratio",
    "overrides",
    "epe_rsdepthnet",
    "data",
)
# issue 19: a model "clearly beats" gyro integration at <= 0.75x its EPE
GOAL_FACTOR = 0.75
METHOD_LABELS = {
    "imu_window": "IMU window ±0.5 s (ours)",
    "imu_window_causal": "IMU window, past 0.5 s (ours, causal)",
    "gyro_prior": "Gyro prior",
    "gyro_prior_rotation": "Gyro prior, its rotation alone",
    "gyro_prior_translation": "Gyro integration + gyro prior's translation",
    "gyro_integration": "Gyro integration",
    "none": "None",
    "smarsc": "SMARSC",
    "mean_motion": "Training-mean motion",
}
MODELS = ("imu_window", "imu_window_causal")
_DATA_LABELS = {
    "table2": "Table 2 test sequences",
    "fresh": "fresh sequences",
    "realistic": "realistic IMU",
}
# a re-evaluated checkpoint must give the job's own logged test EPE within this (px)
_REPRODUCE_TOL = 2e-4


# ----------------------------------------------------------------------------------- the jobs
def job_method(config: Mapping[str, Any]) -> str:
    """The method key of a training job's composed config: ``imu_window`` /
    ``imu_window_causal`` (ImuWindowPoseNet with ``future_s`` > 0 / = 0), ``gyro_prior``,
    ``none``, ``acc``, ``gyr``, ``full`` (RsPoseNet), ``smarsc`` (VelocityNet) or ``depth``
    (RsDepthNet)."""
    model = config.get("model")
    if not isinstance(model, Mapping):
        raise ReportError("not a training job (its config has no model)")
    net = model.get("net") or {}
    target = f"{model.get('_target_', '')} {net.get('_target_', '')}"
    if "RsDepthLitModule" in target:
        return "depth"
    if "ImuWindowPoseNet" in target:
        return "imu_window_causal" if float(net.get("future_s", 0.5)) == 0.0 else "imu_window"
    if "VelocityNet" in target:
        return "smarsc"
    if str(net.get("gyro_prior", False)).lower() == "true":
        return "gyro_prior"
    sensors = model.get("sensors", net.get("sensors"))
    if sensors in ("none", "acc", "gyr", "full"):
        return str(sensors)
    raise ReportError(f"cannot tell the method of a model {target.strip()!r}")


def _seed(job: Any) -> int:
    seed = job.config.get("seed")
    if seed is None:
        raise ReportError(f"{job.folder}: the job has no seed (seed=null)")
    return int(seed)


def _resolved(job: Any, key: str) -> dict[str, Any]:
    cfg = OmegaConf.create(dict(job.config))
    try:
        node = OmegaConf.select(cfg, key)
        return OmegaConf.to_container(node, resolve=True) if node is not None else {}
    except Exception as err:  # an interpolation that cannot be resolved outside the run
        raise ReportError(f"{job.folder}: cannot resolve its {key} config ({err})") from err


def _ckpt(job: Any) -> Path:
    path = Path(job.folder) / "checkpoints" / "best.ckpt"
    if not path.is_file():
        raise ReportError(f"{path}: the job's best checkpoint is missing")
    return path


def _data_module(data_cfg: Mapping[str, Any]):
    dm = hydra.utils.instantiate(dict(data_cfg))
    dm.prepare_data()
    dm.setup("test")
    return dm


def _fresh_data(job: Any, fresh: Mapping[str, Any]) -> dict[str, Any]:
    """The job's data config on the fresh recording: the recording's keys replaced, the rest
    (IMU window, sensors, batch size) kept."""
    data = _resolved(job, "data")
    for key in (
        "_target_",
        "raw_dir",
        "root",
        "sim",
        "prepare",
        "sim_dir",
        "test_seqs",
        "train_seqs",
        "train_frames",
    ):
        if key in fresh:
            data[key] = fresh[key]
    return data


def _metric_rows(res: dict) -> dict[int, dict[str, float]]:
    return {
        int(s): {k: float(r[k]) for k in ("epe", "epe_input", "ratio")}
        for s, r in res["groups"].items()
    }


def evaluate_pose_job(
    pose_ckpt: str | Path,
    data_cfg: Mapping[str, Any],
    depth_ckpt: str | Path | None = None,
    parts: bool = False,
) -> dict[str, dict[str, dict[int, dict[str, float]]]]:
    """Evaluate a pose checkpoint on the test split of ``data_cfg``.

    Args:
        pose_ckpt: the job's ``best.ckpt``.
        data_cfg: a resolved data config (``hydra.utils.instantiate`` builds the DataModule).
        depth_ckpt: an RsDepthNet checkpoint for the second column (None: true depth only).
        parts: also the gyro prior's parts: its rotation alone (translation zeroed) and gyro
            integration with its learned translation.

    Returns:
        ``{"true_depth" | "rsdepthnet": {variant: {seq: {"epe", "epe_input", "ratio"}}}}`` with
        the variants ``model``, ``gyro_integration`` (and ``rotation``, ``translation``).
    """
    pose = load_checkpoint_model(pose_ckpt, "pose", "pose_ckpt")
    depth = load_checkpoint_model(depth_ckpt, "depth", "depth_ckpt") if depth_ckpt else None
    dm = _data_module(data_cfg)
    variants = ["model", "gyro_integration", *(["rotation", "translation"] if parts else [])]
    cols = ["true_depth", *(["rsdepthnet"] if depth is not None else [])]
    metrics = {c: {v: RsCorrectionMetrics() for v in variants} for c in cols}
    with torch.inference_mode():
        for batch in dm.test_dataloader():
            pred = pose.module.predict_batch(batch)  # scaled row poses, the module's dtype
            gyro = gyro_row_rotations(batch["gyro"].double(), batch["row_delay_s"].double())
            zero = torch.zeros_like(gyro)
            p64 = pred.double() / POSE_SCALE
            poses = {"gyro_integration": torch.cat([zero, gyro], -1)}
            if parts:
                poses["rotation"] = torch.cat([zero, p64[..., 3:]], -1)
                poses["translation"] = torch.cat([p64[..., :3], gyro], -1)
            k, lut, flow = batch["intrinsics"], batch["lut"], batch["flow"]
            mask_gt = batch["flow_mask"] & batch["depth_mask"]
            d_gt = torch.where(batch["depth_mask"], batch["depth"], 1.0)
            # the model as its training test scored it (src.models.losses.predicted_flow)
            model_flow = rs_to_gs_flow(
                d_gt.to(pred.dtype), pred / POSE_SCALE, k.to(pred.dtype), lut
            )
            metrics["true_depth"]["model"].update(model_flow, flow, mask_gt, batch["seq_id"])
            for name, p in poses.items():
                f = rs_to_gs_flow(d_gt.double(), p, k.double(), lut)
                metrics["true_depth"][name].update(f, flow, mask_gt, batch["seq_id"])
            if depth is not None:
                d_pred = depth.module(batch["image"], batch["intrinsics"]).double()
                for name, p in {"model": p64, **poses}.items():
                    f = rs_to_gs_flow(d_pred, p, k.double(), lut)
                    # pixels without a finite prediction (a zero depth) are left out, as src.eval
                    ok = batch["flow_mask"] & torch.isfinite(f).all(-1)
                    metrics["rsdepthnet"][name].update(f, flow, ok, batch["seq_id"])
    return {c: {v: _metric_rows(m.compute()) for v, m in metrics[c].items()} for c in cols}


def _check_reproduced(job: Any, res: Mapping[int, Mapping[str, float]]) -> None:
    for seq, r in res.items():
        logged = job.metrics.get(f"test/seq{seq:02d}/epe")
        if logged is None or not abs(float(logged) - r["epe"]) <= _REPRODUCE_TOL:
            raise ReportError(
                f"{job.folder}: re-evaluating checkpoints/best.ckpt gives EPE {r['epe']:.5f} px on "
                f"sequence {seq:02d}, the job logged {logged}: the checkpoint, data or code "
                "changed since the job ran"
            )


# ------------------------------------------------------------------------------- provenance
def _shown(folder: Path) -> str:
    try:
        return str(Path(folder).resolve().relative_to(Path.cwd().resolve()))
    except ValueError:
        return str(folder)


def _sweep_command(folder: Path) -> str | None:
    from src.models.labels import read_yaml

    path = Path(folder) / "multirun.yaml"
    if not path.is_file():
        return None
    doc = read_yaml(path) or {}
    task = ((doc.get("hydra") or {}).get("overrides") or {}).get("task") or []
    return "python -m src.train --multirun " + " ".join(str(t) for t in task)


def _provenance(jobs: Sequence[Any], folder: Path) -> list[str]:
    infos = [j.run_info for j in jobs]
    commits = sorted({i.get("git_commit") or "unknown" for i in infos})
    dirty = sorted(
        str(Path(j.folder).relative_to(folder))
        for j, i in zip(jobs, infos, strict=True)
        if i.get("git_dirty")
    )
    machines = sorted(
        {
            f"{m.get('cpu')}, {m.get('cores')} cores, torch {m.get('torch')}"
            f" ({m.get('torch_threads')} thread(s)), {m.get('platform')}"
            for i in infos
            if (m := i.get("machine"))
        }
    )
    cmd = _sweep_command(folder)
    lines = [
        f"- Sweep folder: `{_shown(folder)}`",
        f"- Sweep command: `{cmd}`" if cmd else "- Sweep command: not recorded",
        f"- Commit(s) of the jobs: {', '.join(f'`{c}`' for c in commits)}",
    ]
    if dirty:
        lines.append(f"- Job folders run with uncommitted changes: {', '.join(dirty)}")
    lines.append(f"- Machine: {'; '.join(machines) if machines else 'not recorded'}")
    return lines


def _wall_lines(jobs: Sequence[Any], folder: Path, title: str) -> list[str]:
    def order(job: Any) -> tuple[int, str]:
        name = str(Path(job.folder).relative_to(folder))
        return (int(name), name) if name.isdigit() else (1 << 30, name)

    table, total = [], 0.0
    for job in sorted(jobs, key=order):
        info = job.run_info
        wall = info.get("wall_s")
        total += float(wall or 0.0)
        load = info.get("load_average")
        table.append(
            [
                str(Path(job.folder).relative_to(folder)),
                METHOD_LABELS.get(m := job_method(job.config), "RsDepthNet" if m == "depth" else m),
                str(job.config.get("seed")),
                fmt(None if wall is None else wall / 60, 1),
                " / ".join(f"{x:.1f}" for x in load) if load else "-",
            ]
        )
    header = ["job", "method", "seed", "wall time (min)", "load average at its end (1/5/15 min)"]
    lines = [f"{title}:", "", *markdown_table(header, table).splitlines(), ""]
    lines.append(f"Sum of the job wall times: {total / 60:.1f} min.")
    starts = [j.run_info["started"] for j in jobs if j.run_info.get("started")]
    ends = [j.run_info["finished"] for j in jobs if j.run_info.get("finished")]
    if starts and ends:
        first = datetime.datetime.fromisoformat(min(starts))
        last = datetime.datetime.fromisoformat(max(ends))
        lines.append(
            f"The sweep ran from {min(starts)} to {max(ends)}: "
            f"{(last - first).total_seconds() / 60:.1f} min of wall-clock time."
        )
    return lines


def _header(title: str, command: str, intro: Sequence[str]) -> list[str]:
    return [
        f"# {title}",
        "",
        *intro,
        "",
        f"- Report: `{command}` at commit `{code_version().get('git_commit') or 'unknown'}`",
    ]


def _write_png(path: Path, fig: Figure) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=120, format="png")
    return path


# ------------------------------------------------------------------------------- beyond gyro
def _row(method, seq, seed, res, overrides, data, rsd=None) -> dict[str, Any]:
    return {
        "method": method,
        "seq": int(seq),
        "seed": int(seed),
        "epe": res["epe"],
        "epe_input": res["epe_input"],
        "ratio": res["ratio"],
        "overrides": overrides,
        "epe_rsdepthnet": math.nan if rsd is None else rsd["epe"],
        "data": data,
    }


def _depth_jobs(jobs: Iterable[Any]) -> dict[int, Any]:
    out: dict[int, Any] = {}
    for job in jobs:
        if job_method(job.config) == "depth":
            out.setdefault(_seed(job), job)
    return out


def beyond_gyro_rows(
    jobs: Sequence[Any],
    data: str,
    depth_jobs: Mapping[int, Any],
    fresh: Mapping[str, Any] | None = None,
) -> list[dict[str, Any]]:
    """The rows of the pose jobs of one sweep (``data``: ``table2`` or ``realistic``), plus the
    same checkpoints on the fresh recording (``fresh``: its resolved data config; rows with
    ``data="fresh"``). RsDepthNet's depth is the depth job of the same seed in ``depth_jobs``."""
    rows: list[dict[str, Any]] = []
    gyro_done: set[tuple[str, int]] = set()
    for job in jobs:
        method = job_method(job.config)
        if method == "depth":
            continue
        if method not in (*MODELS, "gyro_prior"):
            raise ReportError(f"{job.folder}: {method!r} is not a model of this table")
        seed = _seed(job)
        overrides = shlex.join(job.overrides)
        # the RsDepthNet of the same seed, else of the lowest seed there is
        depth = depth_jobs.get(seed) or next(iter(sorted(depth_jobs.items())), (None, None))[1]
        depth_ckpt = _ckpt(depth) if depth is not None else None
        parts = method == "gyro_prior"
        sets = [(data, _resolved(job, "data"))]
        if fresh is not None:
            sets.append(("fresh", _fresh_data(job, fresh)))
        for name, data_cfg in sets:
            res = evaluate_pose_job(_ckpt(job), data_cfg, depth_ckpt, parts=parts)
            true, rsd = res["true_depth"], res.get("rsdepthnet")
            if name != "fresh":
                _check_reproduced(job, true["model"])
            for seq, r in true["model"].items():
                if name != "fresh":  # the job's own logged test metrics
                    r = {
                        k: float(job.metrics[f"test/seq{seq:02d}/{k}"])
                        for k in ("epe", "epe_input", "ratio")
                    }
                rows.append(
                    _row(method, seq, seed, r, overrides, name, rsd["model"][seq] if rsd else None)
                )
            if parts:
                for part, key in (
                    ("rotation", "gyro_prior_rotation"),
                    ("translation", "gyro_prior_translation"),
                ):
                    for seq, r in true[part].items():
                        rows.append(
                            _row(
                                key, seq, seed, r, overrides, name, rsd[part][seq] if rsd else None
                            )
                        )
            if (name, seed) in gyro_done:
                continue
            gyro_done.add((name, seed))
            for seq, r in true["gyro_integration"].items():
                if name != "fresh":  # logged by the job's test on the same frames
                    logged = job.metrics.get(f"test/seq{seq:02d}/gyro_integration/epe")
                    if logged is None:
                        raise ReportError(f"{job.folder}: no test/seq{seq:02d}/gyro_integration")
                    r = {
                        "epe": float(logged),
                        "epe_input": r["epe_input"],
                        "ratio": float(job.metrics[f"test/seq{seq:02d}/gyro_integration/ratio"]),
                    }
                rows.append(
                    _row(
                        "gyro_integration",
                        seq,
                        seed,
                        r,
                        overrides,
                        name,
                        rsd["gyro_integration"][seq] if rsd else None,
                    )
                )
    order = {m: i for i, m in enumerate(METHOD_LABELS)}
    data_order = {d: i for i, d in enumerate(_DATA_LABELS)}
    rows.sort(key=lambda r: (data_order[r["data"]], order[r["method"]], r["seq"], r["seed"]))
    return rows


def _grid(rows: Sequence[Mapping[str, Any]], methods: Sequence[str]) -> list[str]:
    """Markdown: per sequence one line per method: EPE (true depth), EPE (RsDepthNet), Ratio and
    the EPE as a multiple of gyro integration's (mean ± std over seeds)."""
    table = []
    for seq in sorted({r["seq"] for r in rows}):
        mine = [r for r in rows if r["seq"] == seq]
        gyro = {r["seed"]: r for r in mine if r["method"] == "gyro_integration"}
        inputs = [r["epe_input"] for r in gyro.values()] or [r["epe_input"] for r in mine]
        for m in methods:
            rs = [r for r in mine if r["method"] == m]
            if not rs:
                continue
            x = [r["epe"] / gyro[r["seed"]]["epe"] for r in rs if r["seed"] in gyro]
            xd = [
                r["epe_rsdepthnet"] / gyro[r["seed"]]["epe_rsdepthnet"]
                for r in rs
                if r["seed"] in gyro
            ]
            table.append(
                [
                    f"{seq:02d}",
                    METHOD_LABELS[m],
                    plus_minus(inputs),
                    plus_minus([r["epe"] for r in rs]),
                    (plus_minus(x) + "x") if x else "-",
                    plus_minus([r["epe_rsdepthnet"] for r in rs]),
                    (plus_minus(xd) + "x") if xd else "-",
                    plus_minus([r["ratio"] for r in rs], pct=True),
                ]
            )
    header = [
        "Seq.",
        "Method",
        "Input",
        "EPE (true depth)",
        "x gyro integration",
        "EPE (RsDepthNet depth)",
        "x gyro integration",
        "Ratio",
    ]
    return markdown_table(header, table).splitlines()


def _goal_lines(
    rows: Sequence[Mapping[str, Any]], model: str, factor: float, what: str
) -> tuple[list[str], bool]:
    """Per sequence and seed: ``model``'s true-depth EPE <= ``factor`` x gyro integration's."""
    out, ok_all = [], True
    for seq in sorted({r["seq"] for r in rows}):
        for seed in sorted({r["seed"] for r in rows}):
            mine = {r["method"]: r for r in rows if (r["seq"], r["seed"]) == (seq, seed)}
            if model not in mine:
                continue
            g = mine.get("gyro_integration")
            if g is None:
                out.append(f"- seq {seq:02d}, seed {seed}: gyro integration not measured")
                ok_all = False
                continue
            e, ge = mine[model]["epe"], g["epe"]
            ok = e <= factor * ge
            ok_all &= ok
            d, gd = mine[model]["epe_rsdepthnet"], g["epe_rsdepthnet"]
            extra = (
                f"; with RsDepthNet's depth {d:.3f} vs {gd:.3f} ({d / gd:.2f}x)"
                if (math.isfinite(d) and math.isfinite(gd))
                else ""
            )
            out.append(
                f"- seq {seq:02d}, seed {seed}: {e:.3f} {'<=' if ok else '>'} {factor:g} x "
                f"{ge:.3f} = {factor * ge:.3f} ({e / ge:.2f}x){extra}"
            )
    if not out:
        return [f"Goal ({what}): not measured (no {METHOD_LABELS[model]} job)"], False
    return [f"Goal ({what}): {'**met**' if ok_all else '**missed**'}", "", *out], ok_all


def _goal_section(
    rows: Sequence[Mapping[str, Any]], methods: Sequence[str], factor: float, goal: str
) -> list[str]:
    """Markdown: the :func:`_grid` of ``rows``, then for each model of :data:`MODELS` its goal
    (``<label>: <goal>``, EPE <= ``factor`` x gyro integration's) and each sequence and seed
    against it (:func:`_goal_lines`)."""
    md = _grid(rows, methods)
    for m in MODELS:
        md += ["", *_goal_lines(rows, m, factor, f"{METHOD_LABELS[m]}: {goal}")[0]]
    return md


def _findings(rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """Per data set: each method's EPE over gyro integration's, the mean over sequences and seeds
    (each row against the gyro integration of its own sequence and seed)."""
    lines = []
    for data, label in _DATA_LABELS.items():
        mine = [r for r in rows if r["data"] == data]
        gyro = {(r["seq"], r["seed"]): r["epe"] for r in mine if r["method"] == "gyro_integration"}
        parts = []
        for m in METHOD_LABELS:
            x = [
                r["epe"] / gyro[r["seq"], r["seed"]]
                for r in mine
                if r["method"] == m and (r["seq"], r["seed"]) in gyro
            ]
            if x and m != "gyro_integration":
                parts.append(f"{METHOD_LABELS[m]} {sum(x) / len(x):.2f}x")
        if parts:
            lines.append(
                f"- {label}, EPE over gyro integration's (mean): " + "; ".join(parts) + "."
            )
    return lines


def _committed_gyro(path: Path, rows: Sequence[Mapping[str, Any]]) -> list[str]:
    """How the gyro integration measured here compares with a committed sim_table2.csv's."""
    if not path.is_file():
        return [f"- No committed `{_shown(path)}` to compare with."]
    with path.open(newline="") as f:
        old = [r for r in csv.DictReader(f) if r["method"] == "gyro_integration"]
    lines = []
    for seq in sorted({r["seq"] for r in rows if r["data"] == "table2"}):
        new = mean_std(
            [
                r["epe"]
                for r in rows
                if (r["data"], r["method"], r["seq"]) == ("table2", "gyro_integration", seq)
            ]
        )[0]
        was = mean_std([float(r["epe"]) for r in old if int(r["seq"]) == seq])[0]
        if math.isfinite(new) and math.isfinite(was):
            lines.append(
                f"- seq {seq:02d}: gyro integration {new:.4f} px on the data recorded afresh here "
                f"(row delay = readout / (H - 1)) against {was:.4f} px in `{_shown(path)}` (data "
                f"recorded with readout / H): {100 * (new / was - 1):+.1f}%."
            )
    return lines or [f"- `{_shown(path)}` has no gyro-integration row of these sequences."]


def _beyond_intro(seeds: Sequence[int], depth_jobs: Mapping[int, Any]) -> list[str]:
    """The opening paragraphs of ``beyond_gyro.md``: the columns and the methods."""
    return [
        "EPE in pixels at the processed size (160 x 128), mean ± standard deviation over the",
        f"seeds ({', '.join(map(str, seeds))}). *True depth*: the ground-truth depth, as the",
        "simulated Table 2 (`sim_table2.md`) scores its pose networks. *RsDepthNet depth*:",
        "the full pipeline, each row's poses projected with the depth of the RsDepthNet job",
        f"(seed {', '.join(map(str, sorted(depth_jobs))) or '-'}; the same seed's where there",
        "is one; every pixel with a known flow). *x gyro integration*: the EPE over gyro",
        "integration's on the same frames and seed. Gyro integration's true-depth EPE and",
        "each model's are the jobs' own test metrics; the RsDepthNet column, the fresh",
        "sequences and the gyro prior's parts are measured by this report from the jobs'",
        "`checkpoints/best.ckpt` (each re-evaluation first reproduces its job's logged EPE).",
        "",
        "Methods: **IMU window** (`ImuWindowPoseNet`, not in the paper): each row's rotation",
        "is gyro integration's, its translation the camera velocity at the first row times",
        "the row's time, the velocity learned from the dead-reckoned accelerometer of the IMU",
        "around the frame (±0.5 s: an offline correction that also uses the IMU after the",
        "frame; *causal*: the 0.5 s before it only) and a learned lever arm; no image input.",
        "**Gyro prior**: the gyro-prior RsPoseNet of Table 2, retrained on this data; its",
        "parts: its rotation with the translation zeroed, and gyro integration with its",
        "learned translation added. Why translation: `error_budget.md`.",
    ]


def write_beyond_gyro(
    folder: str | Path,
    jobs: Sequence[Any],
    out_dir: str | Path,
    command: str,
    refs: Sequence[Any] = (),
    fresh: Mapping[str, Any] | None = None,
    realistic: tuple[Path, Sequence[Any]] | None = None,
    committed_table2: str | Path | None = None,
) -> dict[str, Path]:
    """Write ``beyond_gyro.md`` and ``beyond_gyro.csv`` (columns :data:`BEYOND_COLUMNS`).

    Args:
        folder, jobs: the main sweep (``sweep=beyond_gyro``) and its finished jobs.
        refs: the jobs of ``sweep=beyond_gyro_refs`` (the gyro prior and RsDepthNet).
        out_dir: where the files go.
        command: the report's command line (recorded in the Markdown).
        fresh: the resolved data config of the fresh recording (None: not evaluated).
        realistic: ``(folder, jobs)`` of the realistic-IMU sweep (None: not reported).
        committed_table2: a committed ``sim_table2.csv`` to compare gyro integration with.
    """
    folder, out = Path(folder), Path(out_dir)
    depth_jobs = _depth_jobs([*jobs, *refs])
    rows = beyond_gyro_rows([*jobs, *refs], "table2", depth_jobs, fresh)
    if realistic is not None:
        rows += beyond_gyro_rows(realistic[1], "realistic", depth_jobs)
    out.mkdir(parents=True, exist_ok=True)
    save_text_atomic(
        out / "beyond_gyro.csv",
        csv_table(BEYOND_COLUMNS, [[r[c] for c in BEYOND_COLUMNS] for r in rows]),
    )
    methods = [m for m in METHOD_LABELS if any(r["method"] == m for r in rows)]
    md = _header(
        "Beyond gyro integration: a model that learns the translation",
        command,
        _beyond_intro(sorted({r["seed"] for r in rows}), depth_jobs),
    )
    md += _provenance(jobs, folder)
    md += ["", "## Table 2 test sequences", ""]
    t2 = [r for r in rows if r["data"] == "table2"]
    md += _goal_section(
        t2,
        methods,
        GOAL_FACTOR,
        f"EPE <= {GOAL_FACTOR:g} x gyro integration, both test sequences, every seed, true depth",
    )
    fr = [r for r in rows if r["data"] == "fresh"]
    if fresh is not None:
        md += [
            "",
            "## Fresh sequences of another scene seed",
            "",
            f"Recorded and processed afresh (`{fresh.get('raw_dir')}`, scene seed "
            f"{(fresh.get('sim') or {}).get('seed')}, sequences "
            f"{', '.join(str(s) for s in fresh.get('test_seqs') or [])}, the Table 2 "
            "settings otherwise); every frame is a test frame. The checkpoints are the Table 2 "
            "jobs' above.",
            "",
        ]
        md += _goal_section(
            fr,
            methods,
            GOAL_FACTOR,
            f"EPE <= {GOAL_FACTOR:g} x gyro "
            "integration on the fresh sequences, every seed, true depth",
        )
    if realistic is not None:
        rr = [r for r in rows if r["data"] == "realistic"]
        md += [
            "",
            "## With IMU calibration errors",
            "",
            "The Table 2 scenes recorded by an IMU with a real rig's calibration errors, "
            "unknown to the processing (`conf/data/sim_table2_realistic.yaml`: 3 ms camera-IMU "
            "offset, 0.5% gyro scale, 0.2 deg axis misalignment); gyro integration and the "
            "models get the same (wrong) calibration. RsDepthNet: the main sweep's.",
            "",
            *_provenance(realistic[1], Path(realistic[0])),
            "",
        ]
        md += _goal_section(
            rr,
            methods,
            1.0,
            "EPE <= gyro integration with the same "
            "calibration, every sequence and seed, true depth",
        )
    md += ["", "## Findings (computed from the rows above, true depth)", ""]
    md += _findings(rows)
    md += ["", "## Gyro integration against the committed Table 2", ""]
    if committed_table2 is not None:
        md += _committed_gyro(Path(committed_table2), rows)
    md += ["", "## Wall time", "", *_wall_lines(jobs, folder, "Main sweep")]
    if refs:
        ref_folder = Path(refs[0].folder).parent
        md += ["", *_provenance(refs, ref_folder), "", *_wall_lines(refs, ref_folder, "References")]
    if realistic is not None:
        md += ["", *_wall_lines(realistic[1], Path(realistic[0]), "Realistic-IMU sweep")]
    md.append("")
    save_text_atomic(out / "beyond_gyro.md", "\n".join(md))
    return {"beyond_gyro.md": out / "beyond_gyro.md", "beyond_gyro.csv": out / "beyond_gyro.csv"}


def data_config(name: str) -> dict[str, Any]:
    """The resolved ``data`` block of ``python -m src.train data=<name>`` (conf/data/<name>.yaml),
    composed with Hydra the way the training app composes it."""
    from hydra import compose, initialize_config_dir
    from hydra.errors import HydraException

    conf = Path(__file__).resolve().parents[2] / "conf"
    try:
        with initialize_config_dir(config_dir=str(conf), version_base="1.3"):
            cfg = compose("train", overrides=[f"data={name}"])
    except HydraException as err:
        raise ReportError(f"--fresh {name}: not a data config of {conf / 'data'} ({err})") from err
    return OmegaConf.to_container(cfg.data, resolve=True)


# ------------------------------------------------------------------------------ error budget
def write_error_budget(
    folder: str | Path, jobs: Sequence[Any], out_dir: str | Path, command: str
) -> dict[str, Path]:
    """Write ``error_budget.md`` and ``error_budget.csv`` from a sweep's RsDepthNet job (its test
    sequences, its data's raw recording with the simulator's truth, its depth)."""
    folder, out = Path(folder), Path(out_dir)
    depth_jobs = _depth_jobs(jobs)
    if not depth_jobs:
        raise ReportError(f"{folder}: no RsDepthNet job (the budget's second column needs one)")
    seed, job = min(depth_jobs.items())
    data_cfg = _resolved(job, "data")
    dm = _data_module(data_cfg)
    raw_dir = data_cfg.get("raw_dir")
    if not raw_dir:
        raise ReportError(f"{job.folder}: its data has no raw_dir (a simulated recording)")
    raw = find_sequences(raw_dir)
    seqs = dm.test_seq_ids
    missing = [s for s in seqs if s not in raw]
    if missing:
        raise ReportError(f"{raw_dir}: no raw recording of test sequence(s) {missing}")
    signals = {s: sim_signals(dm.sequences[s], raw[s]) for s in seqs}
    depth = load_checkpoint_model(_ckpt(job), "depth", "depth_ckpt")
    res = score_budget(dm.test_dataloader(), signals, depth.module)
    names = [("input", "input (no correction)"), *BUDGET_ROWS]
    csv_rows = []
    for key, _ in names:
        for seq in seqs:
            t = res["true_depth"][key]["groups"][seq]
            d = res["rsdepthnet"][key]["groups"][seq]
            csv_rows.append([key, seq, t["epe"], d["epe"], t["epe_input"], t["images"]])
    out.mkdir(parents=True, exist_ok=True)
    save_text_atomic(
        out / "error_budget.csv",
        csv_table(["row", "seq", "epe", "epe_rsdepthnet", "epe_input", "frames"], csv_rows),
    )

    def e(key: str, seq: int, col: str = "true_depth") -> float:
        return float(res[col][key]["groups"][seq]["epe"])

    header = [
        "Row",
        *(f"seq {s:02d} true depth" for s in seqs),
        *(f"seq {s:02d} RsDepthNet" for s in seqs),
    ]
    table = [
        [label, *(fmt(e(k, s), 4) for s in seqs), *(fmt(e(k, s, "rsdepthnet"), 4) for s in seqs)]
        for k, label in names
    ]
    md = _header(
        "Error budget of gyro integration",
        command,
        [
            "Where gyro integration's EPE on the simulated Table 2 test sequences comes from",
            "(`src/studies/error_budget.py`): each row replaces one source of error by the",
            "simulator's truth. EPE in pixels at 160 x 128, scored like Table 2 (the mean over a",
            "sequence's frames of each frame's mean end-point error against the processed",
            "ground-truth flow). *True depth*: the processed ground-truth depth (the pixels with",
            "a known depth and flow); *RsDepthNet*: the depth of the sweep's RsDepthNet job",
            f"(seed {seed}; every pixel with a known flow and a finite projection). A rotation",
            "alone does not depend on the depth, so its two columns differ only where their pixel",
            "sets do. *True* rotation / translation: the processed ground truth (the mocap",
            "spline Table 2 scores against); *simulator's exact*: the simulated motion itself.",
        ],
    )
    md += _provenance([job], folder)
    md += [
        f"- Data: `{data_cfg.get('root')}` (raw `{raw_dir}`), test sequences "
        f"{', '.join(f'{s:02d}' for s in seqs)}",
        "",
    ]
    md += markdown_table(header, table).splitlines()
    md += ["", "## What it says (computed from the table, true depth)", ""]
    for s in seqs:
        g = e("gyro_recorded", s)
        tt = e("gyro_true_translation", s)
        nf, db = e("gyro_noise_free", s), e("gyro_debiased", s)
        md.append(
            f"- seq {s:02d}: gyro integration {g:.4f} px. Adding the true translation to its "
            f"rotation leaves {tt:.4f} px ({100 * (1 - tt / g):.0f}% of its error is the "
            f"translation it ignores); the true rotation without translation scores "
            f"{e('true_rotation', s):.4f} px. A noise-free gyro gives {nf:.4f} px and the "
            f"recorded one without its bias {db:.4f} px (gyro noise and bias: "
            f"{g - nf:+.4f} px). The simulator's exact motion scores {e('sim_poses', s):.4f} px "
            f"against the processed ground truth (what the ground truth's own mocap-spline "
            f"error costs), the recorded gyro with the true translation {tt:.4f} px. With "
            f"RsDepthNet's depth the oracle poses score "
            f"{e('true_poses', s, 'rsdepthnet'):.4f} px."
        )
    md += [
        "",
        "So a learned model can win at most the translation share: a model that predicts the",
        "translation during the readout (the camera's velocity) is what the budget asks for;",
        "learning the gyro's noise or bias away cannot win more than their few thousandths of a",
        "pixel.",
        "",
    ]
    save_text_atomic(out / "error_budget.md", "\n".join(md))
    return {
        "error_budget.md": out / "error_budget.md",
        "error_budget.csv": out / "error_budget.csv",
    }
