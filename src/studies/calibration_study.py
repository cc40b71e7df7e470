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
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import torch
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from src.calibration.estimate import (
    CalibOptions,
    Calibration,
    CalibrationError,
    calibrate_recording,
    estimate_from_tracks,
)
from src.calibration.outputs import calibrated_camera
from src.calibration.timing import check_frames, check_options, disagreements
from src.calibration.tracks import Tracks, track_frames
from src.data.recording import open_recording
from src.formats.sensor import readout_time_s, row_delay_from_readout
from src.sim import record_dataset
from src.utils.errors import UserError
from src.utils.io import atomic_path, atomic_write, save_json_atomic
from src.utils.tables import csv_table, markdown_table
from src.utils.utils import code_version, machine_info

log = logging.getLogger(__name__)

__all__ = ["run_study"]

_COLUMNS = [
    "preset", "seed", "noise", "offset_true_ms", "offset_err_ms", "offset_sigma_ms",
    "readout_true_ms", "direction_true", "readout_err_pct", "readout_sigma_pct", "direction_ok",
    "rotation_err_mrad", "rotation_sigma_mrad", "bias_err_mrad_s", "bias_sigma_mrad_s", "model",
    "check_alarm_true",
    "check_alarm_wrong", "epe_input", "epe_true", "epe_estimate", "estimate_vs_true_pct",
    "calibrate_s", "refused",
]  # fmt: skip


_PARTS = ("timeshift_cam_imu_s", "row_delay_s", "readout_direction", "gyro_bias_rad_s",
          "R_cam_imu", "R_cam_imu_refinement")  # fmt: skip
# the wrong stated timings the check must catch: half and twice the row delay, the offset 3
# sigma (the full calibration's) off
_WRONG = ("half_row_delay", "double_row_delay", "offset_3_sigma")


def _case_setup(cfg: DictConfig, preset: str, seed: int) -> dict[str, Any]:
    """The truth of one case: offset, readout, direction, IMU noise scale, whether the IMU
    rotation is estimated (module docstring)."""
    rng = np.random.default_rng([int(seed), sum(map(ord, preset))])
    scales = list(cfg.noise_scales)
    return {
        "offset": float(rng.uniform(-cfg.offset_max_s, cfg.offset_max_s)),
        "readout": float(rng.uniform(*cfg.readout_range_s)),
        "direction": "top_to_bottom" if seed % 2 == 0 else "bottom_to_top",
        "noise": float(scales[(seed // 2) % len(scales)]),
        "rotation": seed % int(cfg.rotation_every) == int(cfg.rotation_every) - 1,
    }


def _record(cfg: DictConfig, preset: str, seed: int, root: Path, truth: dict) -> Path:
    """The case's simulated EuRoC recording (kept: a rerun re-estimates from its tracks)."""
    from src.sim.config import ImuConfig

    base, k = ImuConfig(), truth["noise"]
    imu = {"time_offset_s": truth["offset"], "time_offset_known": False,
           "gyro_noise_density": k * base.gyro_noise_density,
           "gyro_bias_rw": k * base.gyro_bias_rw,
           "gyro_bias_init_std": k * base.gyro_bias_init_std}  # fmt: skip
    return record_dataset(
        root / "raw", seqs=(1,), frames=int(cfg.frames), seed=int(seed), preset=preset,
        raw_resolution=tuple(cfg.raw_resolution), fmt="euroc", progress=False,
        readout_s=truth["readout"], readout_direction=truth["direction"], imu=imu,
    )[0]  # fmt: skip


def _tracks(rec, root: Path, opts: CalibOptions) -> Tracks:
    """The case's tracks (``src.calibration.tracks``), kept in ``root/tracks.npz``."""
    kept = root / "tracks.npz"
    if kept.is_file():
        z = np.load(kept)
        return Tracks(z["pair"], z["xy_a"], z["xy_b"], z["pairs"])
    tr = track_frames(((i, rec.read_frame(i)) for i in range(len(rec))), opts.tracker)
    with atomic_path(kept) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, pair=tr.pair, xy_a=tr.xy_a, xy_b=tr.xy_b, pairs=tr.pairs)
    return tr


def _epe(cfg: DictConfig, seq: Path, folder: Path, over: dict[str, Any]) -> tuple[float, float]:
    """``(input, corrected)`` EPE of ``method=gyro`` on the first ``score_frames`` frames."""
    from src.inference.run import correct_config, run_correct

    shutil.rmtree(folder, ignore_errors=True)
    summary = run_correct(
        correct_config(
            {"input": str(seq), "out_dir": str(folder), "method": "gyro", "score": True,
             "timing": "stated", "max_frames": int(cfg.score_frames), "progress": False, **over}
        )
    )  # fmt: skip
    shutil.rmtree(folder, ignore_errors=True)
    return summary["score"]["epe_input"], summary["score"]["epe_corrected"]


def _rotation_error(cal: Calibration, M_true: np.ndarray) -> tuple[float | None, float | None]:
    """The estimated IMU rotation's error (mrad, the angle of ``R_est M_true^T``) and its
    one-sigma (the largest axis' refinement sigma; None where the refinement was refused)."""
    from src.geometry import matrix_to_axis_angle

    d = torch.as_tensor(np.asarray(cal.R_cam_imu) @ np.asarray(M_true).T)
    err = float(matrix_to_axis_angle(d).norm()) * 1e3
    sig = cal.uncertainty.get("R_cam_imu_rad")
    return err, (None if sig is None else float(np.linalg.norm(sig)) * 1e3)


def _bias_error(cal: Calibration, seq: Path, rec) -> tuple[float | None, float | None]:
    """The gyro bias estimate's error against the simulator's true bias (its mean over the
    frames; mrad/s, the norm of the difference) and the norm of its per-axis sigmas; where the
    epipolar cost was chosen (the bias refused) its own estimate
    (``stats["gyro_bias_epipolar"]``), which says whether the bias is determined there."""
    from src.sim.truth import SimTruth

    est = cal.stats.get("gyro_bias_epipolar") or {
        "rad_s": cal.gyro_bias_rad_s, "sigma_rad_s": cal.uncertainty.get("gyro_bias_rad_s")
    }  # fmt: skip
    if est.get("rad_s") is None or est.get("sigma_rad_s") is None:
        return None, None
    true, _ = SimTruth.load(seq).bias(rec.frame_ns)
    err = np.asarray(est["rad_s"]) - true.mean(0)
    return float(np.linalg.norm(err)) * 1e3, float(np.linalg.norm(est["sigma_rad_s"])) * 1e3


def _check_alarms(rec, cal_check: Calibration | None, cal: Calibration | None, truth: dict,
                  sigmas: float, floors: tuple[float, float]) -> dict[str, Any]:  # fmt: skip
    """Whether ``timing=check`` (its estimate ``cal_check``) warns with the true timing stated
    and with each wrong one of ``_WRONG``."""
    if cal_check is None or cal is None:
        return {}
    rows = rec.camera.resolution[1]
    ld = row_delay_from_readout(truth["readout"], rows)
    true_cam = replace(rec.camera, timeshift_cam_imu_s=truth["offset"], row_delay_s=ld,
                       readout_direction=truth["direction"])  # fmt: skip
    sig = cal.uncertainty["timeshift_cam_imu_s"]
    wrong = {
        "half_row_delay": replace(true_cam, row_delay_s=0.5 * ld),
        "double_row_delay": replace(true_cam, row_delay_s=2.0 * ld),
        "offset_3_sigma": replace(true_cam, timeshift_cam_imu_s=truth["offset"] + 3 * sig),
    }
    out = {"check_alarm_true": bool(disagreements(true_cam, cal_check, sigmas, *floors))}
    for name, cam in wrong.items():
        out[f"check_alarm_{name}"] = bool(disagreements(cam, cal_check, sigmas, *floors))
    out["check_alarm_wrong"] = sum(out[f"check_alarm_{n}"] for n in _WRONG)
    return out


def _case(cfg: DictConfig, preset: str, seed: int, work: Path, opts: CalibOptions) -> dict:
    """One case: record (kept), track (kept), calibrate, check, correct (module docstring);
    the true timing's EPE is kept too, the rest is recomputed on every run."""
    truth = _case_setup(cfg, preset, seed)
    root = work / f"{preset}_s{seed}"
    seq = _record(cfg, preset, seed, root, truth)
    rec = open_recording(seq)
    rows = rec.camera.resolution[1]
    M_true = np.asarray(rec.camera.T_cam_imu)[:3, :3]
    out: dict[str, Any] = {
        "preset": preset, "seed": int(seed), "noise": truth["noise"],
        "offset_true_ms": truth["offset"] * 1e3, "readout_true_ms": truth["readout"] * 1e3,
        "direction_true": truth["direction"], "rotation_estimated": truth["rotation"],
    }  # fmt: skip
    case_opts = replace(opts, estimate_rotation="true") if truth["rotation"] else opts
    tracks = _tracks(rec, root, case_opts)
    t0 = time.perf_counter()
    try:
        cal = estimate_from_tracks(rec, tracks, case_opts)
    except CalibrationError as err:
        out.update(refused=str(err), calibrate_s=time.perf_counter() - t0)
        cal = None
    cal_check = None
    if cal is not None:
        out["calibrate_s"] = time.perf_counter() - t0
        u = cal.uncertainty
        out.update(
            offset_err_ms=(cal.timeshift_cam_imu_s - truth["offset"]) * 1e3,
            offset_sigma_ms=u["timeshift_cam_imu_s"] * 1e3,
            model=cal.stats.get("model"),
            refused="; ".join(f"{k}: {v}" for k, v in cal.refused.items() if k != "drift_ppm"),
        )
        if cal.row_delay_s is not None:
            est = readout_time_s(cal.row_delay_s, rows)
            out.update(
                readout_err_pct=100 * (est / truth["readout"] - 1),
                readout_sigma_pct=100 * readout_time_s(u["row_delay_s"], rows)
                / truth["readout"],
                direction_ok=cal.readout_direction == truth["direction"]
                if cal.readout_direction else None,
            )  # fmt: skip
        if cal.rotation_estimated:
            out["rotation_err_mrad"], out["rotation_sigma_mrad"] = _rotation_error(cal, M_true)
        out["bias_err_mrad_s"], out["bias_sigma_mrad_s"] = _bias_error(cal, seq, rec)
        check = check_options(case_opts, int(cfg.check_frames))
        blocks = check_frames(len(rec), int(cfg.check_windows), int(cfg.check_frames))
        keep = np.nonzero(np.isin(tracks.pairs[:, 1], blocks)
                          & np.isin(tracks.pairs[:, 0], blocks))[0]  # fmt: skip
        try:
            cal_check = estimate_from_tracks(rec, tracks.subset(keep), check)
        except CalibrationError as err:
            out["check_refused"] = str(err)
    floors = (float(cfg.check_floor_offset_s), float(cfg.check_floor_readout))
    out.update(_check_alarms(rec, cal_check, cal, truth, float(cfg.check_sigmas), floors))
    kept = root / "epe_true.json"
    key = {"frames": int(cfg.score_frames), **truth}
    if kept.is_file() and (old := json.loads(kept.read_text())).get("key") == key:
        out["epe_input"], out["epe_true"] = old["epe"]
    else:
        true = {"timeshift_cam_imu": truth["offset"], "readout_s": truth["readout"],
                "readout_direction": truth["direction"]}  # fmt: skip
        out["epe_input"], out["epe_true"] = _epe(cfg, seq, root / "correct_true", true)
        save_json_atomic(kept, {"key": key, "epe": [out["epe_input"], out["epe_true"]]})
    if cal is not None and cal.row_delay_s is not None:
        cam = calibrated_camera(rec, cal)
        over = {"timeshift_cam_imu": cam.timeshift_cam_imu_s, "row_delay_s": cam.row_delay_s,
                "readout_direction": cam.readout_direction}  # fmt: skip
        _, out["epe_estimate"] = _epe(cfg, seq, root / "correct_estimate", over)
        out["estimate_vs_true_pct"] = 100 * (out["epe_estimate"] / out["epe_true"] - 1)
    rec.close()
    return out


def _coverage(rows: list[dict], rich: list[str]) -> list[list[Any]]:
    """Per estimated quantity over the rotation-rich cases: the share of cases with |error| <=
    2 and <= 3 sigma and the median |error| / sigma."""
    table = []
    for name, err, sig in (
        ("offset", "offset_err_ms", "offset_sigma_ms"),
        ("row delay", "readout_err_pct", "readout_sigma_pct"),
        ("rotation", "rotation_err_mrad", "rotation_sigma_mrad"),
        ("gyro bias (epipolar cost; refused)", "bias_err_mrad_s", "bias_sigma_mrad_s"),
    ):
        z = np.array([abs(r[err]) / r[sig] for r in rows if r["preset"] in rich
                      and r.get(err) is not None and r.get(sig)])  # fmt: skip
        if len(z):
            table.append([name, len(z), 100 * float((z <= 2).mean()),
                          100 * float((z <= 3).mean()), float(np.median(z))])  # fmt: skip
        else:
            table.append([name, 0, None, None, None])
    return table


def _goals(rows: list[dict], rich: list[str], coverage: list[list[Any]]) -> list[tuple]:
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
    add("row-delay error <= 2 %", np.abs(vals("readout_err_pct")), n_rich, 2.0, "%")
    dirs = [r.get("direction_ok") for r in rows if r["preset"] in rich]
    out.append(("readout direction right", f"{sum(d is True for d in dirs)}/{len(dirs)}",
                _verdict(bool(dirs) and all(d is True for d in dirs))))  # fmt: skip
    for name, n, two, _, _ in coverage:
        if n and not name.startswith("gyro bias"):  # refused: a diagnostic, no goal
            out.append((f"{name}: share within 2 sigma in 90-99 %", f"{two:.1f} % of {n}",
                        _verdict(90 <= two <= 99)))  # fmt: skip
    alarms = [r["check_alarm_true"] for r in rows if "check_alarm_true" in r]
    if alarms:
        rate = 100 * float(np.mean(alarms))
        out.append(("timing=check false alarms (true timing stated) <= 5 %",
                    f"{rate:.1f} % of {len(alarms)}", _verdict(rate <= 5)))  # fmt: skip
    for name in _WRONG:
        hits = [r[f"check_alarm_{name}"] for r in rows if f"check_alarm_{name}" in r]
        if hits:
            rate = 100 * float(np.mean(hits))
            out.append((f"timing=check warns with {name.replace('_', ' ')} stated: 100 %",
                        f"{rate:.1f} % of {len(hits)}", _verdict(rate == 100)))  # fmt: skip
    v = vals("estimate_vs_true_pct")
    share5 = 100 * float((v <= 5).mean()) if len(v) else 0.0
    out.append(("EPE with the estimate within 5 % of the true timing's on >= 90 % of cases",
                f"{share5:.0f} % of {len(v)}/{n_rich}",
                _verdict(len(v) == n_rich and share5 >= 90)))  # fmt: skip
    add("EPE with the estimate within 10 % of the true timing's on all cases", v, n_rich, 10.0,
        "%", sign=True)  # fmt: skip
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
    t0 = time.perf_counter()
    try:
        cal = calibrate_recording(rec, opts, progress=False)
    except CalibrationError as err:
        return [*lines, f"Refused: {err}"]
    seconds = time.perf_counter() - t0
    stages = ", ".join(f"{k} {v:.1f}" for k, v in cal.stats["seconds"].items())
    goal = float(real.get("goal_s") or 60.0)
    lines.append(
        f"- calibrated in {seconds:.1f} s ({stages} s; load average {os.getloadavg()[0]:.1f} "
        f"after): goal <= {goal:g} s {_verdict(seconds <= goal)}"
    )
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
    if cal.row_delay_s is not None:
        lines.append(
            f"- readout {readout_time_s(cal.row_delay_s, rows) * 1e3:.2f} +- "
            f"{readout_time_s(cal.uncertainty['row_delay_s'], rows) * 1e3:.2f} ms" + stated
        )
    for k, v in cal.refused.items():
        lines.append(f"- refused {k}: {v}")
    rec.close()
    if not real.get("quality", True):
        return [*lines, "", "Quality without truth: not run (`study_cfg.real.quality=false`)."]
    return [*lines, "", *_real_quality(real, args, work, cal)]


def _real_quality(real: DictConfig, args: dict[str, Any], work: Path, cal) -> list[str]:
    """``python -m src.correct method=gyro quality=true`` on the real clip with the timing it
    states and with the estimate (its offset; its row delay where one was estimated), each
    summary kept in ``work`` (a rerun reads it back); the paired difference of the gyro
    residual per frame pair says whether the estimate explains the tracks better. ``args``: the
    reader's options (``real.open``), passed on to src.correct."""
    from src.calibration.quality import paired_summary
    from src.inference.run import correct_config, run_correct

    runs: dict[str, dict[str, Any]] = {"stated": {}}
    runs["estimate"] = {"timeshift_cam_imu": cal.timeshift_cam_imu_s}
    if cal.row_delay_s is not None:
        runs["estimate"].update(row_delay_s=cal.row_delay_s,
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
    cases = [(p, int(s)) for p, seeds in cfg.cases.items() for s in seeds]
    rows = []
    for preset, seed in tqdm(cases, desc="calibration study", unit="case"):
        row = {**_case(cfg, preset, seed, work, opts), "commit": version["git_commit"]}
        save_json_atomic(work / f"{preset}_s{seed}.json", row, indent=1)
        rows.append(row)
    real = _real_clip(cfg, work, opts)
    rich = [p for p in cfg.cases if p in cfg.rotation_rich]
    coverage = _coverage(rows, rich)
    goals = _goals(rows, rich, coverage)
    table = [[r.get(c) for c in _COLUMNS] for r in rows]
    short = [[_short(v) if c == "refused" else _cell(v) for c, v in zip(_COLUMNS, row, strict=True)]
             for row in table]  # fmt: skip
    reasons = [
        f"- {r['preset']} seed {r['seed']}: {r['refused']}" for r in rows if r.get("refused")
    ]
    out = Path(cfg.out)
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write(out.with_suffix(".csv"), csv_table(_COLUMNS, table))
    lo, hi = (x * 1e3 for x in cfg.readout_range_s)
    md = [
        "# Calibration from the recording itself, against the simulator's truth",
        "",
        f"Written by `{command}` at commit `{version['git_commit']}`"
        f"{' (uncommitted changes)' if version['git_dirty'] else ''}; machine: "
        f"{machine_info()['cpu']}, {machine_info()['cores']} cores, load average "
        f"{load0[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end; "
        f"{(time.time() - started) / 60:.1f} min (recordings, tracks and the true timing's EPE "
        "of an earlier run are read back; every estimate is computed in this run).",
        "",
        f"Per case: a simulated EuRoC recording ({cfg.frames} frames at "
        f"{cfg.raw_resolution[0]} x {cfg.raw_resolution[1]}, 20 fps) with an unknown camera-IMU "
        f"offset drawn in +-{cfg.offset_max_s * 1e3:g} ms (the camchain states 0), a readout "
        f"drawn in {lo:g}-{hi:g} ms, even seeds top-to-bottom, odd seeds bottom-to-top, the "
        "simulator's BMI160 gyro noise and bias times the `noise` column "
        f"({', '.join(f'{x:g}' for x in cfg.noise_scales)} alternating in pairs of seeds), the "
        f"IMU rotation estimated (the 48 axis permutations, then refined) in every "
        f"{cfg.rotation_every}th seed; calibrated by `src.calibration` from its frames and "
        "gyroscope alone. Errors: estimate minus truth; sigma: the stated one-sigma "
        "uncertainty (readout: in % of the true readout; rotation: the angle of R_est R_true^T "
        "and the norm of the refinement's per-axis sigmas; gyro bias: the norm of the error "
        "against the simulator's bias and of the per-axis sigmas, from the epipolar cost where "
        "it was chosen, although the bias is refused there). EPE (px): `method=gyro` on the "
        f"first {cfg.score_frames} frames against the truth, with the true timing and the "
        "estimate (the gyro bias is not applied in either). `check_alarm_true`: whether "
        f"`timing=check` (its estimate on {cfg.check_windows} blocks of {cfg.check_frames} "
        f"frames, warning beyond check_sigmas={cfg.check_sigmas:g} with the floors "
        f"{cfg.check_floor_offset_s * 1e3:g} ms and {100 * cfg.check_floor_readout:g} % of the "
        "readout in quadrature) warns when the true timing "
        f"is stated; `check_alarm_wrong`: of how many of the {len(_WRONG)} wrong stated timings "
        f"({', '.join(n.replace('_', ' ') for n in _WRONG)}; the offset's sigma is the full "
        "calibration's) it warns about.",
        "",
        markdown_table(_COLUMNS, short),
        "Refused (the `refused` column), with the reasons `src.calibration` gave:",
        "",
        *reasons,
        "",
        f"## Coverage of the stated uncertainties (rotation-rich presets: {', '.join(rich)})",
        "",
        markdown_table(
            [
                "quantity",
                "cases",
                "|error| <= 2 sigma (%)",
                "|error| <= 3 sigma (%)",
                "median |error| / sigma",
            ],
            coverage,
        ),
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
    return {"rows": rows, "goals": goals, "coverage": coverage}


def command_line() -> str:
    """The command that ran this process (for the results file)."""
    return "python -m src.calibrate " + " ".join(sys.argv[1:])
