"""Results ``target=replay``: real motion replayed with exact truth (``docs/results/replay.md`` +
``.csv``).

For each motion source of ``sources`` (a recorded gyroscope: any recording the input layer opens,
a video's telemetry or a ``.gcsv``): ``python -m src.simulate motion.gyro_log=<log>`` records a
simulated EuRoC recording whose rotation is that log (``sim`` settings: readout, an unknown
camera-IMU offset, the preset's translation, a room textured with ``photos``), then

- ``python -m src.calibrate`` estimates the timing from the recording alone: the errors of its
  offset and readout against the truth, with its stated uncertainties;
- ``python -m src.correct method=gyro score=true`` corrects it with the true timing, with the
  stated one (what the written calibration says: the true readout, offset 0) and with the
  estimated one (``calib=`` the camchain ``src.calibrate`` wrote): input -> corrected EPE (px at
  the output size) and PSNR against the true global-shutter frames.

The goal rows (``goals``) are checked on the source named ``goal_source``.
"""

from __future__ import annotations

import math
import shutil
from pathlib import Path
from typing import Any

from omegaconf import DictConfig, OmegaConf

from src.benchmarks.commands import provenance_lines, run_command, summary_of
from src.utils.errors import UserError
from src.utils.io import save_text_atomic
from src.utils.tables import csv_table, markdown_table

__all__ = ["run"]

_TIMINGS = ("true", "stated", "estimated")


def _source(name: str, src: Any, cfg: DictConfig, work: Path) -> dict[str, Any]:
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    base = work / name
    shutil.rmtree(base, ignore_errors=True)
    offset = float(sim["imu"]["time_offset_s"])
    readout = float(sim["readout_s"])
    args = [f"out_dir={base / 'sim'}", "seqs=[1]", f"frames={sim['frames']}",
            f"fps={sim['fps']}", f"raw_resolution=[{','.join(map(str, sim['raw_resolution']))}]",
            f"readout_s={readout}", "format=euroc", f"seed={sim['seed']}",
            f"preset={sim['preset']}", f"imu.time_offset_s={offset}",
            "imu.time_offset_known=false", f"motion.gyro_log={src.gyro_log}",
            f"photos={cfg.photos}", "progress=false", f"hydra.run.dir={base / 'h_sim'}",
            *[f"+motion.{k}={v}" for k, v in (sim.get("motion") or {}).items()],
            *src.get("simulate_args", [])]  # fmt: skip
    cmds = {"simulate": run_command("src.simulate", args, base / "simulate.log", name)}
    seq = base / "sim" / "dataset-seq1"
    cal_dir = base / "calibrate"
    cal_args = [f"input={seq}", f"out_dir={cal_dir}", "progress=false",
                f"hydra.run.dir={base / 'h_cal'}", *cfg.calibrate_args]  # fmt: skip
    cal, cal_error = {}, None
    try:
        cmds["calibrate"] = run_command("src.calibrate", cal_args, base / "calibrate.log", name)
        cal = summary_of(cal_dir, "calibration.json")
    except UserError as err:  # the calibration refused this motion: a result, not a failure
        cmds["calibrate"] = "python -m src.calibrate " + " ".join(cal_args)
        cal_error = str(err).rsplit("error: ", 1)[-1]
    unc = cal.get("uncertainty") or {}
    timing_args = {
        "true": [f"timeshift_cam_imu={offset}", f"readout_s={readout}"],
        "stated": [],
        "estimated": [f"calib={cal_dir / 'camchain-imucam.yaml'}"],
    }
    scores: dict[str, Any] = {}
    for t in _TIMINGS:
        if t == "estimated" and cal_error is not None:
            continue
        out = base / f"correct_{t}"
        cmds[f"correct_{t}"] = run_command(
            "src.correct",
            # check=off: the stated timing is wrong on purpose (the plausibility check names
            # the offset and refuses it; here its EPE against the truth is the measurement)
            [f"input={seq}", f"out_dir={out}", "method=gyro", "score=true", "timing=stated",
             "check=off", "progress=false", f"hydra.run.dir={base / ('h_' + t)}",
             *timing_args[t]],
            base / f"correct_{t}.log", name,
        )  # fmt: skip
        scores[t] = summary_of(out)["score"]
    h = sim["raw_resolution"][1]
    ld = cal.get("row_delay_s")
    est_readout = None if ld is None else abs(float(ld)) * (h - 1)
    ld_sigma = unc.get("row_delay_s")
    return {
        "name": name,
        "gyro_log": str(src.gyro_log),
        "note": str(src.get("note", "")),
        "frames": len(summary_of(seq / "sim", "meta.json")["frame_ns"]),
        "offset_true_ms": offset * 1e3,
        "offset_est_ms": None if cal.get("timeshift_cam_imu_s") is None
        else cal["timeshift_cam_imu_s"] * 1e3,
        "offset_sigma_ms": None if unc.get("timeshift_cam_imu_s") is None
        else unc["timeshift_cam_imu_s"] * 1e3,
        "readout_true_ms": readout * 1e3,
        "readout_est_ms": None if est_readout is None else est_readout * 1e3,
        "readout_sigma_ms": None if ld_sigma is None else ld_sigma * (h - 1) * 1e3,
        "direction": cal.get("readout_direction"),
        "refused": cal.get("refused") or {},
        "calibration_error": cal_error,
        "scores": scores,
        "commands": cmds,
    }  # fmt: skip


def _err(est: float | None, true: float) -> float | None:
    return None if est is None else est - true


def _write(results: list[dict[str, Any]], cfg: DictConfig) -> None:
    header = ["source", "frames", "timing", "EPE input", "EPE corrected", "EPE ratio",
              "PSNR input", "PSNR corrected"]  # fmt: skip
    rows = []
    for r in results:
        for t in _TIMINGS:
            s = r["scores"].get(t)
            if s is None:
                rows.append([r["name"], r["frames"], t, "-", "-", "-", "-", "-"])
                continue
            ratio = s["epe_corrected"] / s["epe_input"] if s["epe_input"] else None
            rows.append([r["name"], r["frames"], t, s["epe_input"], s["epe_corrected"], ratio,
                         s["psnr_input"], s["psnr_corrected"]])  # fmt: skip
    cal_header = [
        "source", "offset true (ms)", "offset est (ms)", "+-", "offset error (ms)",
        "readout true (ms)", "readout est (ms)", "+-", "readout error", "direction",
    ]  # fmt: skip
    cal_rows = []
    for r in results:
        err_ro = _err(r["readout_est_ms"], r["readout_true_ms"])
        cal_rows.append([
            r["name"], r["offset_true_ms"], r["offset_est_ms"], r["offset_sigma_ms"],
            _err(r["offset_est_ms"], r["offset_true_ms"]), r["readout_true_ms"],
            r["readout_est_ms"], r["readout_sigma_ms"],
            "-" if err_ro is None else f"{100 * err_ro / r['readout_true_ms']:+.2f}%",
            r["direction"] or "-",
        ])  # fmt: skip
    g = cfg.goals
    goal = next((r for r in results if r["name"] == cfg.goal_source), None)
    lines = ["# Real motion replayed with exact truth", "", *provenance_lines()]
    sim = OmegaConf.to_container(cfg.sim, resolve=True)
    lines += [
        "Each source's recorded gyroscope is replayed as the camera's rotation by "
        '`python -m src.simulate motion.gyro_log=<log>` (docs/simulator.md, "Replayed motion"): '
        f"{sim['raw_resolution'][0]} x {sim['raw_resolution'][1]} EuRoC recording, "
        f"{sim['fps']} frames/s (at most {sim['frames']}), readout {sim['readout_s'] * 1e3:g} ms, "
        f"an unknown camera-IMU offset of {sim['imu']['time_offset_s'] * 1e3:g} ms (the written "
        f"calibration says 0), the `{sim['preset']}` preset's translation, the room textured with "
        f"the photographs of `{cfg.photos}`. `src.calibrate` estimates the timing from the "
        "recording alone; `src.correct method=gyro score=true` corrects it with the true, the "
        "stated and the estimated timing and scores it against the true global-shutter frames "
        "(EPE in px at the output size, PSNR in dB).",
        "",
        "## Sources",
        "",
    ]
    for r in results:
        lines.append(f"- **{r['name']}**: `{r['gyro_log']}`. {r['note']}")
    lines += ["", "## Correction", "", markdown_table(header, rows), "## Calibration", "",
              markdown_table(cal_header, cal_rows)]  # fmt: skip
    for r in results:
        if r["calibration_error"]:
            lines.append(f"- {r['name']}: `src.calibrate` refused the recording: "
                         f"{r['calibration_error']}")  # fmt: skip
        for key, why in r["refused"].items():
            lines.append(f"- {r['name']}: refused `{key}`: {why}")
    lines += ["", "## Goals", ""]
    if goal is None:
        lines.append(f"- goal source `{cfg.goal_source}` not among the sources: not checked.")
    else:
        off = _err(goal["offset_est_ms"], goal["offset_true_ms"])
        ro = _err(goal["readout_est_ms"], goal["readout_true_ms"])
        s = goal["scores"].get("estimated")
        ratio = s["epe_corrected"] / s["epe_input"] if s else math.nan
        checks = [
            ("offset error", off is not None and abs(off) <= g.offset_ms,
             "-" if off is None else f"{off:+.3f} ms", f"|error| <= {g.offset_ms} ms"),
            ("readout error", ro is not None and abs(ro) <= g.readout_rel * goal["readout_true_ms"],
             "-" if ro is None else f"{100 * ro / goal['readout_true_ms']:+.2f} %",
             f"|error| <= {100 * g.readout_rel:g} %"),
            ("EPE, estimated timing", math.isfinite(ratio) and ratio <= g.epe_ratio,
             f"{ratio:.3f}x the input's", f"<= {g.epe_ratio}x"),
        ]  # fmt: skip
        for what, ok, value, want in checks:
            lines.append(f"- {goal['name']}: {what} {value} (goal {want}): "
                         f"**{'met' if ok else 'missed'}**")  # fmt: skip
    lines += ["", "## Commands", ""]
    for r in results:
        for step, cmd in r["commands"].items():
            lines.append(f"- {r['name']} {step}: `{cmd}`")
    out = Path(cfg.out_md)
    out.parent.mkdir(parents=True, exist_ok=True)
    save_text_atomic(out, "\n".join(lines) + "\n")
    csv_header = [*header, "offset error (ms)", "offset sigma (ms)", "readout error (ms)",
                  "readout sigma (ms)"]  # fmt: skip
    csv_rows = []
    for i, row in enumerate(rows):
        r = results[i // len(_TIMINGS)]
        csv_rows.append([
            *row, _err(r["offset_est_ms"], r["offset_true_ms"]), r["offset_sigma_ms"],
            _err(r["readout_est_ms"], r["readout_true_ms"]), r["readout_sigma_ms"],
        ])  # fmt: skip
    save_text_atomic(out.with_suffix(".csv"), csv_table(csv_header, csv_rows))


def run(cfg: DictConfig) -> dict[str, Any]:
    """Replay every source, write ``out_md`` and its ``.csv``; returns the numbers."""
    if not cfg.sources:
        raise UserError("target.sources: give at least one motion source (name: {gyro_log: ...})")
    work = Path(cfg.work_dir)
    results = [_source(str(name), src, cfg, work) for name, src in cfg.sources.items()]
    _write(results, cfg)
    return {r["name"]: {t: s["epe_corrected"] for t, s in r["scores"].items()} for r in results}
