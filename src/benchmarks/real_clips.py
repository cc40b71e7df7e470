"""Results ``target=real_clips``: what the project shows on real recordings
(``docs/results/real_clips.md`` + ``.csv`` + a figure).

For each recording of ``recordings`` (``input`` and the options it needs, e.g. a lens profile):

- ``python -m src.calibrate`` (``window_s`` windows): offset, readout, direction and rotation,
  each with its stated uncertainty or its refusal, per window where there are several;
- ``python -m src.correct method=gyro quality=true`` at readout 0, at the stated timing (the
  recording's own; a recording that states none is reported so) and at the estimated timing (the
  calibration's ``correct_overrides``): the three no-truth quality metrics of
  ``src.calibration.quality`` (gyro, homography and epipolar residual) with their 95 % intervals
  and verdicts;
- one sentence per recording on what it cannot show (``cannot_show``).

A recording that cannot be opened or calibrated fails the command with the recording named and
the command's own error line. The figure (``figure.recording``, frame ``figure.frame``) shows the
frame at readout 0 (the input in the output camera) and at the estimated timing, their difference
and its mean per row: the rolling shutter's row-dependent shift.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

import cv2
import numpy as np
from matplotlib.figure import Figure
from omegaconf import DictConfig

from src.benchmarks.commands import provenance_lines, run_command, summary_of
from src.calibration.model import axis_candidates
from src.utils.errors import UserError
from src.utils.io import save_text_atomic
from src.utils.tables import csv_table, markdown_table

__all__ = ["run"]

_TIMINGS = ("readout 0", "stated", "estimated")
_METRICS = (
    ("gyro", "gyro_residual_readout0_px", "gyro_residual_px"),
    ("homography", "homography_residual_input_px", "homography_residual_corrected_px"),
    ("epipolar", "epipolar_residual_input_px", "epipolar_residual_corrected_px"),
)


def permutation_distance_deg(R: np.ndarray) -> float:
    """Angle (degrees) from ``R`` to the nearest proper signed axis permutation."""
    cands = axis_candidates()[:24]
    cos = (np.einsum("nij,ij->n", cands, np.asarray(R, dtype=np.float64)) - 1.0) / 2.0
    return float(np.degrees(np.arccos(np.clip(cos.max(), -1.0, 1.0))))


def _recording(name: str, rec: Any, cfg: DictConfig, work: Path) -> dict[str, Any]:
    base = work / name
    args = [f"input={rec.input}", *rec.get("args", [])]
    cal_dir = base / "calibrate"
    cmds = {"calibrate": run_command(
        "src.calibrate",
        [*args, f"out_dir={cal_dir}", f"window_s={cfg.window_s}", "progress=false",
         f"hydra.run.dir={base / 'h_cal'}", *cfg.calibrate_args],
        base / "calibrate.log", f"recording {name} ({rec.input})",
    )}  # fmt: skip
    cal = summary_of(cal_dir, "calibration.json")
    rotation_cal = None
    if rec.get("rotation_args"):  # the IMU rotation estimated too (a clip that states it)
        rot_dir = base / "calibrate_rotation"
        cmds["calibrate, rotation estimated"] = run_command(
            "src.calibrate",
            [*args, *rec.rotation_args, f"out_dir={rot_dir}", "progress=false",
             f"hydra.run.dir={base / 'h_cal_rot'}", *cfg.calibrate_args],
            base / "calibrate_rotation.log", f"recording {name} ({rec.input})",
        )  # fmt: skip
        rotation_cal = summary_of(rot_dir, "calibration.json")
    timing_args = {
        "readout 0": ["readout_s=1e-9"],
        "stated": [],
        "estimated": list(cal.get("correct_overrides") or []),
    }
    quality: dict[str, Any] = {}
    for t in _TIMINGS:
        out = base / ("correct_" + t.replace(" ", "_"))
        try:
            cmds[f"correct {t}"] = run_command(
                "src.correct",
                [*args, f"out_dir={out}", "method=gyro", "quality=true", "timing=stated",
                 "progress=false", f"hydra.run.dir={base / ('h_' + t.replace(' ', '_'))}",
                 *timing_args[t]],
                base / f"correct_{t.replace(' ', '_')}.log", f"recording {name}",
            )  # fmt: skip
            quality[t] = {"quality": summary_of(out)["quality"], "out": out}
        except UserError as err:
            if t != "stated":
                raise
            quality[t] = {"unavailable": str(err).split("failed", 1)[-1].strip(" :")}
    return {"name": name, "input": str(rec.input), "cal": cal, "rotation_cal": rotation_cal,
            "rotation_args": list(rec.get("rotation_args") or []), "quality": quality,
            "cannot_show": str(rec.get("cannot_show", "")), "commands": cmds}  # fmt: skip


def _pm(value: float | None, sigma: float | None, scale: float, refused: str | None) -> str:
    if value is None:
        return f"refused: {refused}" if refused else "-"
    s = f"{value * scale:+.3f}"
    if sigma is not None:
        s += f" +- {sigma * scale:.3f}"
    return s + (f" (refused: {refused})" if refused else "")


def _rows_per_readout(cal: dict[str, Any]) -> float | None:
    """Raw rows per readout (``H - 1``): the calibration's readout over its row delay."""
    ld, ro = cal.get("row_delay_s"), cal.get("readout_s")
    return None if not ld or ro is None else float(ro) / abs(float(ld))


def _is_rotation(key: str) -> bool:
    """A calibration.json key of the IMU rotation (``R_cam_imu``, ``R_cam_imu_refinement``)."""
    return "rot" in key.lower() or key.startswith("R_cam_imu")


def _rotation(cal: dict[str, Any]) -> str:
    """The calibration's IMU rotation: stated or estimated, its distance from the nearest signed
    axis permutation, its sigma, a refused refinement."""
    unc, refused = cal.get("uncertainty") or {}, cal.get("refused") or {}
    R = cal.get("R_cam_imu")
    dist = None if R is None else permutation_distance_deg(np.asarray(R))
    rot_sigma = next((v for k, v in unc.items() if _is_rotation(k) and v is not None), None)
    rot_refused = next((v for k, v in refused.items() if _is_rotation(k)), None)
    rotation = ("estimated" if cal.get("rotation_estimated") else "stated") + (
        "" if dist is None else f", {dist:.2f} deg from a signed axis permutation"
    )
    if rot_sigma is not None:
        rotation += f" (+- {math.degrees(float(np.max(rot_sigma))):.2f} deg)"
    if rot_refused:
        rotation += f" (refinement refused: {rot_refused})"
    return rotation


def _calibration_rows(r: dict[str, Any]) -> list[list[Any]]:
    cal = r["cal"]
    n = _rows_per_readout(cal) or math.nan
    unc, refused = cal.get("uncertainty") or {}, cal.get("refused") or {}
    rotation = _rotation(cal)
    ld_s = unc.get("row_delay_s")
    rows = [[
        r["name"], "whole clip",
        _pm(cal.get("timeshift_cam_imu_s"), unc.get("timeshift_cam_imu_s"), 1e3,
            refused.get("timeshift_cam_imu_s")),
        _pm(cal.get("readout_s"), None if ld_s is None else ld_s * n, 1e3,
            refused.get("row_delay_s")),
        cal.get("readout_direction") or "-", rotation,
    ]]  # fmt: skip
    windows = cal.get("windows") or []
    for w in windows if len(windows) > 1 else []:
        ld_w, ld_ws = w.get("signed_row_delay_s"), w.get("row_delay_sigma_s")
        if not math.isfinite(n):  # the whole clip's readout refused: no rows per readout
            ld_w = ld_ws = None
        rows.append([
            r["name"], f"{w['start_s']:.1f}-{w['end_s']:.1f} s",
            _pm(w.get("timeshift_cam_imu_s"), w.get("timeshift_sigma_s"), 1e3, w.get("refused")),
            _pm(None if ld_w is None else abs(ld_w) * n,
                None if ld_ws is None else ld_ws * n, 1e3, None),
            "-", "-",
        ])  # fmt: skip
    rc = r.get("rotation_cal")
    if rc is not None:
        rows.append([
            r["name"], f"whole clip, {' '.join(r['rotation_args'])}",
            _pm(rc.get("timeshift_cam_imu_s"), (rc.get("uncertainty") or {}).get(
                "timeshift_cam_imu_s"), 1e3, None),
            _pm(rc.get("readout_s"), None, 1e3, (rc.get("refused") or {}).get("row_delay_s")),
            rc.get("readout_direction") or "-", _rotation(rc),
        ])  # fmt: skip
    return rows


def _quality_rows(r: dict[str, Any]) -> list[list[Any]]:
    rows = []
    for t in _TIMINGS:
        q = r["quality"][t]
        if "quality" not in q:
            rows.append(
                [r["name"], t, "-", "-", "-", "-", "-", f"no such timing: {q['unavailable']}"]
            )
            continue
        for metric, before, after in _METRICS:
            s = q["quality"]
            g = s[f"{metric}_residual_gain"]
            ci = g.get("ci95")
            ci_text = "-" if ci is None else f"[{ci[0]:+.4f}, {ci[1]:+.4f}]"
            rows.append([r["name"], t, metric, s.get(before), s.get(after), g.get("median"),
                         ci_text, g["verdict"]])  # fmt: skip
    return rows


def _figure(r: dict[str, Any], frame: int, path: Path) -> None:
    before_dir = r["quality"]["readout 0"]["out"] / "frames"
    after_dir = r["quality"]["estimated"]["out"] / "frames"
    names = sorted(p.name for p in after_dir.glob("*.png"))
    if not names:
        raise UserError(f"recording {r['name']}: no corrected frames in {after_dir}")
    name = names[min(frame, len(names) - 1)]
    a = cv2.imread(str(before_dir / name), cv2.IMREAD_GRAYSCALE).astype(np.float64)
    b = cv2.imread(str(after_dir / name), cv2.IMREAD_GRAYSCALE).astype(np.float64)
    diff = b - a
    fig = Figure(figsize=(13, 3.6), layout="constrained")
    axes = fig.subplots(1, 4, gridspec_kw={"width_ratios": [1, 1, 1, 0.45]})
    for ax, img, title in ((axes[0], a, "readout 0 (input)"), (axes[1], b, "estimated timing")):
        ax.imshow(img, cmap="gray", vmin=0, vmax=255)
        ax.set_title(f"{r['name']} frame {name[:-4]}: {title}", fontsize=8)
        ax.axis("off")
    lim = max(1.0, float(np.percentile(np.abs(diff), 99)))
    axes[2].imshow(diff, cmap="coolwarm", vmin=-lim, vmax=lim)
    axes[2].set_title("difference (corrected - input)", fontsize=8)
    axes[2].axis("off")
    rows = np.arange(diff.shape[0])
    axes[3].plot(np.abs(diff).mean(axis=1), rows)
    axes[3].invert_yaxis()
    axes[3].set_xlabel("mean |difference| per row", fontsize=8)
    axes[3].set_ylabel("row", fontsize=8)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=90)


def _goals(results: list[dict[str, Any]], cfg: DictConfig) -> list[str]:
    lines = []
    r = next((x for x in results if x["name"] == cfg.goal_recording), None)
    if r is None:
        return [f"- goal recording `{cfg.goal_recording}` not among the recordings: not checked."]
    q = r["quality"]["estimated"]["quality"]["epipolar_residual_gain"]
    ci = q.get("ci95")
    ok = q["verdict"] == "measurable" and ci is not None and ci[0] > 0
    lines.append(
        f"- {r['name']}: epipolar-residual gain of the estimated timing over readout 0: median "
        f"{q.get('median')}, 95 % CI {ci}: **{'met' if ok else 'missed'}** (goal: CI above 0)"
    )
    cal = r["cal"]
    windows = cal.get("windows") or []
    ld = cal.get("row_delay_s")
    if len(windows) > 1 and ld is not None:
        dev = [abs(abs(w["signed_row_delay_s"]) / abs(ld) - 1) for w in windows
               if w.get("signed_row_delay_s") is not None]  # fmt: skip
        worst = max(dev) if dev else math.nan
        lines.append(
            f"- {r['name']}: readout per {cfg.window_s:g} s window within {100 * worst:.1f} % of "
            f"the whole clip's ({len(dev)} of {len(windows)} windows determined): "
            f"**{'met' if dev and worst <= 0.05 else 'missed'}** (goal +-5 %)"
        )
    else:
        lines.append(f"- {r['name']}: {len(windows)} window(s): the per-window readout goal is "
                     "not checked (**missed**)")  # fmt: skip
    rot = r.get("rotation_cal") or cal
    R = rot.get("R_cam_imu")
    if R is None or not rot.get("rotation_estimated"):
        lines.append(f"- {r['name']}: the rotation is stated, not estimated (give the recording "
                     "rotation_args: [T_cam_imu=estimate]): the rotation goal is not checked "
                     "(**missed**)")  # fmt: skip
    else:
        d = permutation_distance_deg(np.asarray(R))
        refused = any(_is_rotation(k) for k in (rot.get("refused") or {}))
        how = " ".join(r.get("rotation_args") or []) or "the calibration above"
        lines.append(
            f"- {r['name']}: rotation estimated ({how}) {d:.2f} deg from a signed axis "
            f"permutation{' (refinement refused)' if refused else ''}: "
            f"**{'met' if d <= 2.0 or refused else 'missed'}** (goal <= 2 deg or refused)"
        )
    return lines


def run(cfg: DictConfig) -> dict[str, Any]:
    """Calibrate and correct every recording, write ``out_md``, its ``.csv`` and the figure."""
    if not cfg.recordings:
        raise UserError("target.recordings: give at least one recording (name: {input: ...})")
    work = Path(cfg.work_dir)
    results = [_recording(str(n), rec, cfg, work) for n, rec in cfg.recordings.items()]
    cal_header = ["recording", "span", "offset (ms)", "readout (ms)", "direction", "rotation"]
    cal_rows = [row for r in results for row in _calibration_rows(r)]
    q_header = ["recording", "timing", "metric", "input / readout 0 (px)", "corrected / used (px)",
                "gain median (px)", "gain 95 % CI", "verdict"]  # fmt: skip
    q_rows = [row for r in results for row in _quality_rows(r)]
    out = Path(cfg.out_md)
    lines = ["# Real recordings: calibration and no-truth quality", "", *provenance_lines()]
    lines += [
        "Per recording: `python -m src.calibrate` (windows of "
        f"{cfg.window_s:g} s), then `python -m src.correct method=gyro quality=true` at readout 0, "
        "at the recording's stated timing and at the estimated one. The quality metrics "
        "(docs/quality.md): the gyro residual compares the timing used with readout 0, the "
        "homography and epipolar residuals compare the corrected frames with the input; a "
        "positive gain is an improvement, `measurable` when its 95 % interval excludes 0.",
        "", "## Recordings", "",
    ]  # fmt: skip
    for r in results:
        lines.append(f"- **{r['name']}**: `{r['input']}`. What it cannot show: {r['cannot_show']}")
    lines += ["", "## Calibration", "", markdown_table(cal_header, cal_rows)]
    for r in results:
        for key, why in (r["cal"].get("refused") or {}).items():
            lines.append(f"- {r['name']}: refused `{key}`: {why}")
    lines += ["", "## Quality", "", markdown_table(q_header, q_rows, digits=4)]
    fig_rec = next((r for r in results if r["name"] == cfg.figure.recording), None)
    if fig_rec is not None:
        fig_path = out.with_name(out.stem + "_frame.png")
        _figure(fig_rec, int(cfg.figure.frame), fig_path)
        lines += ["## Figure", "", f"![{fig_rec['name']} before / after]({fig_path.name})", "",
                  f"{fig_rec['name']}, one frame at readout 0 (the input in the output camera) "
                  "and corrected with the estimated timing, their difference and its mean "
                  "absolute value per row.", ""]  # fmt: skip
    lines += ["## Goals", "", *_goals(results, cfg), "", "## Commands", ""]
    for r in results:
        for step, cmd in r["commands"].items():
            lines.append(f"- {r['name']} {step}: `{cmd}`")
    save_text_atomic(out, "\n".join(lines) + "\n")
    save_text_atomic(out.with_suffix(".csv"), csv_table(q_header, q_rows))
    save_text_atomic(out.with_name(out.stem + "_calibration.csv"), csv_table(cal_header, cal_rows))
    return {r["name"]: r["quality"]["estimated"]["quality"]["epipolar_residual_gain"]
            for r in results}  # fmt: skip
