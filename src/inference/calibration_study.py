"""How well ``src.calibration`` recovers the simulator's true timing, and what it is worth to the
correction: ``python -m src.calibrate study=true`` writes ``docs/results/calibration.md`` and
``.csv``.

For every motion preset and seed: a simulated EuRoC recording with a random camera-IMU offset in
``+-offset_max_s`` (unknown: its camchain states 0), a random readout in ``readout_range_s``,
alternately top-to-bottom and bottom-to-top; the calibration of its frames and gyroscope
(``src.calibration.estimate``); the errors of the estimate against the truth; and the EPE of
``method=gyro`` (``src.inference.run``, ``score=true``) on the first ``score_frames`` frames with
the estimated timing, the true timing, and the stated one (what an uncalibrated rig states: offset
0 and a nominal ``stated_readout_s`` top-to-bottom). Each case is kept in ``work_dir`` as it
finishes, so a rerun resumes. The real clip (``real``), when the project's reader opens it, adds
the per-window offsets and the quality numbers with stated and estimated timing.
"""

from __future__ import annotations

import json
import logging
import math
import os
import shutil
import sys
import time
from pathlib import Path
from typing import Any

import numpy as np
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from src.calibration.estimate import CalibOptions, CalibrationError, calibrate_recording
from src.calibration.outputs import calibrated_camera
from src.data.recording import open_recording
from src.formats.sensor import readout_time_s
from src.sim import record_dataset
from src.sim.truth import SimTruth
from src.utils.errors import UserError
from src.utils.io import atomic_write, save_json_atomic
from src.utils.tables import csv_table, markdown_table
from src.utils.utils import code_version, machine_info

log = logging.getLogger(__name__)

__all__ = ["run_study"]

_COLUMNS = [
    "preset", "seed", "offset_true_ms", "offset_err_ms", "offset_sigma_ms", "readout_true_ms",
    "direction_true", "readout_err_pct", "readout_sigma_pct", "direction_ok", "bias_err_pct",
    "model", "epe_input", "epe_stated", "epe_true", "epe_estimate", "estimate_vs_true_pct",
    "calibrate_s", "refused",
]  # fmt: skip


_PARTS = ("timeshift_cam_imu_s", "line_delay_s", "readout_direction", "gyro_bias_rad_s",
          "R_cam_imu")  # fmt: skip


def _case(cfg: DictConfig, preset: str, seed: int, work: Path, opts: CalibOptions) -> dict:
    """One recording: record, calibrate, correct three times (module docstring)."""
    rng = np.random.default_rng([int(seed), sum(map(ord, preset))])
    offset = float(rng.uniform(-cfg.offset_max_s, cfg.offset_max_s))
    readout = float(rng.uniform(*cfg.readout_range_s))
    direction = "top_to_bottom" if seed % 2 == 0 else "bottom_to_top"
    root = work / f"{preset}_s{seed}"
    seq = record_dataset(
        root / "raw", seqs=(1,), frames=int(cfg.frames), seed=int(seed), preset=preset,
        raw_resolution=tuple(cfg.raw_resolution), fmt="euroc", progress=False,
        readout_s=readout, readout_direction=direction,
        imu={"time_offset_s": offset, "time_offset_known": False},
    )[0]  # fmt: skip
    truth = SimTruth.load(seq)
    rec = open_recording(seq)
    rows = rec.camera.resolution[1]
    span = (truth.bias_ns >= rec.frame_ns[0]) & (truth.bias_ns <= rec.frame_ns[-1])
    bias_true = truth.bias_gyro[span].mean(0)
    out: dict[str, Any] = {
        "preset": preset, "seed": int(seed), "offset_true_ms": offset * 1e3,
        "readout_true_ms": readout * 1e3, "direction_true": direction,
    }  # fmt: skip
    t0 = time.perf_counter()
    try:
        cal = calibrate_recording(rec, opts, progress=False)
    except CalibrationError as err:
        out.update(refused=str(err), calibrate_s=time.perf_counter() - t0)
        cal = None
    if cal is not None:
        out["calibrate_s"] = time.perf_counter() - t0
        u = cal.uncertainty
        out.update(
            offset_err_ms=(cal.timeshift_cam_imu_s - offset) * 1e3,
            offset_sigma_ms=u["timeshift_cam_imu_s"] * 1e3,
            model=cal.stats.get("model"),
            refused="; ".join(f"{k}: {v}" for k, v in cal.refused.items() if k != "drift_ppm"),
        )
        if cal.line_delay_s is not None:
            est = readout_time_s(cal.line_delay_s, rows)
            out.update(
                readout_err_pct=100 * (est / readout - 1),
                readout_sigma_pct=100 * readout_time_s(u["line_delay_s"], rows) / readout,
                direction_ok=cal.readout_direction == direction if cal.readout_direction else None,
            )
        if cal.gyro_bias_rad_s is not None:
            err = np.linalg.norm(np.asarray(cal.gyro_bias_rad_s) - bias_true)
            out["bias_err_pct"] = 100 * float(err / np.linalg.norm(bias_true))
    stated = float(cfg.stated_readout_s)
    runs = {
        "true": {"timeshift_cam_imu": offset, "readout_s": readout, "readout_direction": direction},
        "stated": {
            "timeshift_cam_imu": 0.0,
            "readout_s": stated,
            "readout_direction": "top_to_bottom",
        },
    }
    if cal is not None and cal.line_delay_s is not None:
        cam = calibrated_camera(rec, cal)
        runs["estimate"] = {
            "timeshift_cam_imu": cam.timeshift_cam_imu_s,
            "row_delay_s": cam.row_delay_s,
            "readout_direction": cam.readout_direction,
        }
    from src.inference.run import correct_config, run_correct

    for name, over in runs.items():
        folder = root / f"correct_{name}"
        shutil.rmtree(folder, ignore_errors=True)
        summary = run_correct(
            correct_config(
                {"input": str(seq), "out_dir": str(folder), "method": "gyro", "score": True,
                 "timing": "stated", "max_frames": int(cfg.score_frames), "progress": False,
                 **over}
            )
        )  # fmt: skip
        out[f"epe_{name}"] = summary["score"]["epe_corrected"]
        out["epe_input"] = summary["score"]["epe_input"]
        shutil.rmtree(folder / "frames", ignore_errors=True)
    if "epe_estimate" in out:
        out["estimate_vs_true_pct"] = 100 * (out["epe_estimate"] / out["epe_true"] - 1)
    shutil.rmtree(root / "raw" / "dataset-seq1" / "mav0" / "cam0" / "data", ignore_errors=True)
    return out


def _goals(rows: list[dict], rich: list[str]) -> list[tuple[str, str, str]]:
    """``(goal, measured, verdict)`` over the rotation-rich presets ``rich``."""

    def vals(key: str, pick=lambda r: True) -> np.ndarray:
        v = [r.get(key) for r in rows if r["preset"] in rich and pick(r)]
        return np.array([x for x in v if x is not None and math.isfinite(x)], dtype=float)

    n_rich = sum(r["preset"] in rich for r in rows)
    out = []

    def add(goal: str, v: np.ndarray, n: int, limit: float, unit: str, sign: bool = False):
        if len(v):
            f = "+.2f" if sign else ".3f"
            got = f"max {v.max():{f}} {unit}, median {np.median(v):{f}} {unit} over {len(v)}/{n}"
        else:
            got = "no estimate"
        out.append((goal, got, _verdict(len(v) == n and n > 0 and v.max() <= limit)))

    add("offset error <= 0.3 ms (true offsets in +-50 ms)", np.abs(vals("offset_err_ms")),
        n_rich, 0.3, "ms")  # fmt: skip
    for d in ("top_to_bottom", "bottom_to_top"):
        ro = np.abs(vals("readout_err_pct", lambda r, d=d: r["direction_true"] == d))
        n_d = sum(r["preset"] in rich and r["direction_true"] == d for r in rows)
        add(f"line-delay error <= 2 % (readout 10-35 ms, {d})", ro, n_d, 2.0, "%")
    dirs = [r.get("direction_ok") for r in rows if r["preset"] in rich]
    out.append(("readout direction right", f"{sum(d is True for d in dirs)}/{len(dirs)}",
                _verdict(bool(dirs) and all(d is True for d in dirs))))  # fmt: skip
    add("bias error <= 20 % of the true bias", vals("bias_err_pct"), n_rich, 20.0, "%")
    add("method=gyro EPE with the estimate within 5 % of the true calibration's",
        vals("estimate_vs_true_pct"), n_rich, 5.0, "%", sign=True)  # fmt: skip
    return out


def _cell(value: Any) -> Any:
    """A table cell: booleans as yes / no (the number formatter would print them as -)."""
    if isinstance(value, bool):
        return "yes" if value else "no"
    return value


def _short(refused: str | None) -> str:
    """The refused parts of a case (``all`` for a refusal of the whole recording)."""
    if not refused:
        return ""
    keys = [k for k in _PARTS if refused.startswith(f"{k}: ") or f"; {k}: " in refused]
    return ", ".join(keys) if keys else "all"


def _verdict(ok: bool) -> str:
    return "met" if ok else "MISSED"


def _real_clip(cfg: DictConfig, work: Path, opts: CalibOptions) -> list[str]:
    """The real clip's section (module docstring); says why when it cannot be read."""
    real = cfg.get("real")
    if not real or not real.get("input"):
        return ["Not run: no `real.input` given."]
    opened = real.get("open")
    args = OmegaConf.to_container(opened, resolve=True) if OmegaConf.is_config(opened) else {}
    shown = Path(str(real.input)).resolve()
    try:
        rec = open_recording(real.input, require_row_delay=False, **args)
    except (UserError, TypeError) as err:
        return [f"Not measured: the project's reader cannot open `{shown}` on this branch "
                f"(`{type(err).__name__}: {err}`); it needs the real-files readers (MP4 + "
                "telemetry). Rerun this command once they are merged."]  # fmt: skip
    lines = [f"`{shown}`: {len(rec)} frames."]
    try:
        cal = calibrate_recording(rec, opts, progress=False)
    except CalibrationError as err:
        return [*lines, f"Refused: {err}"]
    rows = rec.camera.resolution[1]
    stated = ""
    if rec.camera.row_delay_s is not None:  # e.g. a lens profile of another mode: not truth
        stated = (f" (stated: {readout_time_s(rec.camera.row_delay_s, rows) * 1e3:.2f} ms, "
                  f"{rec.camera.row_delay_source}; not truth)")  # fmt: skip
    lines.append(
        f"- offset {cal.timeshift_cam_imu_s * 1e3:+.2f} +- "
        f"{cal.uncertainty['timeshift_cam_imu_s'] * 1e3:.2f} ms ({cal.stats.get('model')} cost)"
    )
    for w in cal.windows:
        if "timeshift_cam_imu_s" in w:
            lines.append(
                f"  - window {w['start_s']:.1f}-{w['end_s']:.1f} s: "
                f"{w['timeshift_cam_imu_s'] * 1e3:+.2f} +- {w['timeshift_sigma_s'] * 1e3:.2f} ms"
                + (f" (refused: {w['refused']})" if "refused" in w else "")
            )
    if cal.line_delay_s is not None:
        lines.append(
            f"- readout {readout_time_s(cal.line_delay_s, rows) * 1e3:.2f} +- "
            f"{readout_time_s(cal.uncertainty['line_delay_s'], rows) * 1e3:.2f} ms" + stated
        )
    for k, v in cal.refused.items():
        lines.append(f"- refused {k}: {v}")
    rec.close()
    return [*lines, "", *_real_quality(real, args, work, cal)]


def _real_quality(real: DictConfig, args: dict[str, Any], work: Path, cal) -> list[str]:
    """``python -m src.correct method=gyro quality=true`` on the real clip with the timing it
    states and with the estimate (its offset; its line delay where one was estimated), each
    summary kept in ``work`` (a rerun reads it back); the paired difference of the gyro
    residual per frame pair says whether the estimate explains the tracks better. ``args``: the
    reader's options (``real.open``), passed on to src.correct."""
    from src.calibration.quality import paired_summary
    from src.inference.run import correct_config, run_correct

    runs: dict[str, dict[str, Any]] = {"stated": {}}
    runs["estimate"] = {"timeshift_cam_imu": cal.timeshift_cam_imu_s}
    if cal.line_delay_s is not None:
        runs["estimate"].update(row_delay_s=cal.line_delay_s,
                                readout_direction=cal.readout_direction)  # fmt: skip
    summaries: dict[str, dict[str, Any]] = {}
    for name, over in runs.items():
        kept = work / f"real_quality_{name}.json"
        key = {"input": str(real.input), "open": args, "over": over}
        if kept.is_file() and (old := json.loads(kept.read_text())).get("key") == key:
            summaries[name] = old["summary"]
            continue
        folder = work / f"real_correct_{name}"
        shutil.rmtree(folder, ignore_errors=True)
        summary = run_correct(
            correct_config(
                {"input": str(real.input), **args, "out_dir": str(folder), "method": "gyro",
                 "quality": True, "timing": "stated", "progress": False, **over}
            )
        )  # fmt: skip
        shutil.rmtree(folder, ignore_errors=True)
        keep = {k: summary[k] for k in ("quality", "timing", "frames_written", "fps")}
        save_json_atomic(kept, {"key": key, "summary": keep}, indent=1)
        summaries[name] = keep
    lines = [
        "Quality without truth (`python -m src.correct method=gyro quality=true`, "
        "docs/calibration.md), with the timing the clip states and with the estimate:",
        "",
    ]
    for name, sm in summaries.items():
        q, t = sm["quality"], sm["timing"]
        g, h = q["gyro_residual_gain"], q["homography_residual_gain"]
        lines.append(
            f"- {name} (offset {t['timeshift_cam_imu_s'] * 1e3:+.2f} ms, readout "
            f"{t['readout_s'] * 1e3:.2f} ms, {sm['frames_written']} frames, {q['pairs']} pairs): "
            f"gyro residual {q['gyro_residual_px']:.4f} px (readout 0: "
            f"{q['gyro_residual_readout0_px']:.4f}; gain {_gain(g)}); homography residual "
            f"{q['homography_residual_input_px']:.4f} -> "
            f"{q['homography_residual_corrected_px']:.4f} px (gain {_gain(h)})"
        )
    a, b = (
        np.array([e["gyro_residual_px"] for e in summaries[n]["quality"]["per_pair"]])
        for n in ("stated", "estimate")
    )
    if len(a) == len(b):
        lines.append(f"- stated minus estimate, gyro residual per pair: "
                     f"{_gain(paired_summary(a - b))}")  # fmt: skip
    return lines


def _gain(g: dict[str, Any]) -> str:
    if g.get("median") is None:
        return f"{g['verdict']} ({g.get('note')})"
    return (f"median {g['median']:+.4f} px, IQR {g['iqr'][0]:+.4f}..{g['iqr'][1]:+.4f}, "
            f"95% CI {g['ci95'][0]:+.4f}..{g['ci95'][1]:+.4f}: {g['verdict']}")  # fmt: skip


def run_study(cfg: DictConfig, command: str) -> dict[str, Any]:
    """Run the study ``cfg`` (``conf/calibrate.yaml``'s ``study`` block) describes; writes the
    results files and returns the rows."""
    import torch

    from src.calibration.run import calib_options

    torch.set_num_threads(int(cfg.get("threads") or 1))
    version = code_version()  # before anything is written (the results files are tracked)
    started = time.time()
    load0 = os.getloadavg()
    work = Path(cfg.work_dir)
    work.mkdir(parents=True, exist_ok=True)
    opts = calib_options(cfg.get("calibration") or {})
    cases = [(p, int(s)) for p in cfg.presets for s in cfg.seeds]
    rows = []
    for preset, seed in tqdm(cases, desc="calibration study", unit="case"):
        done = work / f"{preset}_s{seed}.json"
        if done.is_file():
            rows.append(json.loads(done.read_text()))
            continue
        row = {**_case(cfg, preset, seed, work, opts), "commit": version["git_commit"]}
        save_json_atomic(done, row, indent=1)
        rows.append(row)
    real = _real_clip(cfg, work, opts)
    rich = [p for p in cfg.presets if p in cfg.rotation_rich]
    goals = _goals(rows, rich)
    table = [[r.get(c) for c in _COLUMNS] for r in rows]
    short = [[_short(v) if c == "refused" else _cell(v) for c, v in zip(_COLUMNS, row, strict=True)]
             for row in table]  # fmt: skip
    reasons = [
        f"- {r['preset']} seed {r['seed']}: {r['refused']}" for r in rows if r.get("refused")
    ]
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out.with_suffix(".csv"), csv_table(_COLUMNS, table))
    commits = sorted({str(r.get("commit")) for r in rows})
    md = [
        "# Calibration from the recording itself, against the simulator's truth",
        "",
        f"Written by `{command}` at commit `{version['git_commit']}`"
        f"{' (uncommitted changes)' if version['git_dirty'] else ''}; machine: "
        f"{machine_info()['cpu']}, {machine_info()['cores']} cores, load average "
        f"{load0[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; "
        f"{(time.time() - started) / 60:.1f} min (cases already done are read back); the cases "
        f"were computed at commit(s) {', '.join(f'`{c}`' for c in commits)}.",
        "",
        f"Per case: a simulated EuRoC recording ({cfg.frames} frames at "
        f"{cfg.raw_resolution[0]} x {cfg.raw_resolution[1]}, 20 fps) with an unknown camera-IMU "
        f"offset drawn in +-{cfg.offset_max_s * 1e3:g} ms (the camchain states 0), a readout "
        f"drawn in {cfg.readout_range_s[0] * 1e3:g}-{cfg.readout_range_s[1] * 1e3:g} ms, even "
        "seeds top-to-bottom, odd seeds bottom-to-top, the simulator's BMI160 gyro noise and "
        "bias; calibrated by `src.calibration` from its frames and gyroscope alone. EPE (px): "
        f"`method=gyro` on the first {cfg.score_frames} frames against the truth, with the true "
        f"timing, the stated one (offset 0, readout {cfg.stated_readout_s * 1e3:g} ms "
        "top-to-bottom: what an uncalibrated rig states) and the estimate (the gyro bias is "
        "not applied in any of them). Errors: estimate minus truth; bias error: |estimate - "
        "true mean bias| / |true mean bias|.",
        "",
        markdown_table(_COLUMNS, short),
        "Refused (the `refused` column), with the reasons `src.calibration` gave:",
        "",
        *reasons,
        "",
        f"## Goals (rotation-rich presets: {', '.join(rich)})",
        "",
        markdown_table(["goal", "measured", "verdict"], goals),
        "## Translation",
        "",
        "Rows of the presets outside the rotation-rich set are in the table above; what they "
        "show is said there (a refusal names its reason). The epipolar cost is chosen where the "
        "tracks show translation (`model` column); see docs/calibration.md for its limits.",
        "",
        "## The real clip",
        "",
        *real,
        "",
    ]
    atomic_write(out.with_suffix(".md"), "\n".join(md))
    log.info(f"wrote {out.with_suffix('.md')} and .csv ({len(rows)} cases)")
    return {"rows": rows, "goals": goals}


def command_line() -> str:
    """The command that ran this process (for the results file)."""
    return "python -m src.calibrate " + " ".join(sys.argv[1:])
