"""The task behind ``python -m src.calibrate``: open the recording (any layout
``src.data.recording`` reads; its row delay may be unknown), estimate
(``src.calibration.estimate``), log what was found and refused, write the outputs
(``src.calibration.outputs``) only when the estimation succeeded.
"""

from __future__ import annotations

import logging
import shlex
import time
from dataclasses import fields
from pathlib import Path
from typing import Any

import torch
from omegaconf import DictConfig, OmegaConf

from src.calibration.estimate import (
    CalibOptions,
    Calibration,
    CalibrationError,
    calibrate_recording,
)
from src.calibration.outputs import override_args, write_outputs
from src.calibration.timing import check_possible
from src.calibration.tracks import TrackOptions
from src.data.recording import open_input as open_recording_of
from src.formats.recording import Recording
from src.formats.sensor import readout_time_s

log = logging.getLogger(__name__)

__all__ = ["apply_command", "calib_options", "describe", "open_input", "run_calibrate"]


def _plain(value: Any) -> Any:
    return OmegaConf.to_container(value, resolve=True) if OmegaConf.is_config(value) else value


def calib_options(cfg: DictConfig | dict[str, Any]) -> CalibOptions:
    """:class:`CalibOptions` from the keys of ``conf/calibrate.yaml`` (missing keys: defaults)."""
    names = {f.name for f in fields(CalibOptions)} - {"tracker"}
    cfg = {k: _plain(cfg.get(k)) for k in (*names, "tracker") if k in cfg}
    kw = {k: cfg[k] for k in names if k in cfg and cfg[k] is not None}
    if isinstance(kw.get("estimate_rotation"), bool):
        kw["estimate_rotation"] = "true" if kw["estimate_rotation"] else "false"
    for key in ("stamp_row", "exposure_ms", "frames", "max_points_per_pair"):
        if key in cfg:
            kw[key] = cfg[key]
    tracker = cfg.get("tracker") or {}
    known = {f.name for f in fields(TrackOptions)}
    bad = sorted(set(tracker) - known)
    if bad:
        raise CalibrationError(f"unknown tracker setting(s) {bad}; known: {sorted(known)}")
    opts = CalibOptions(**kw, tracker=TrackOptions(**tracker))
    opts.validate()
    return opts


def open_input(cfg: DictConfig) -> Recording:
    """The recording of ``cfg.input`` with the input keys of ``cfg`` (row delay may be unknown)."""
    return open_recording_of(cfg, require_row_delay=False)


def describe(cal: Calibration) -> list[str]:
    """One line per estimate (value +- one sigma) or refusal, for the log."""
    u = cal.uncertainty
    rows = cal.stats["rows"]
    lines = [
        f"timeshift_cam_imu {cal.timeshift_cam_imu_s * 1e3:+.3f} +- "
        f"{u['timeshift_cam_imu_s'] * 1e3:.3f} ms (stated "
        f"{cal.stated['timeshift_cam_imu_s'] * 1e3:+.3f} ms)"
    ]
    if cal.row_delay_s is not None:
        lines.append(
            f"row delay {cal.row_delay_s * 1e6:.4f} +- {u['row_delay_s'] * 1e6:.4f} us/row "
            f"(readout {readout_time_s(cal.row_delay_s, rows) * 1e3:.3f} +- "
            f"{readout_time_s(u['row_delay_s'], rows) * 1e3:.3f} ms), "
            f"{cal.readout_direction or 'direction refused'}"
        )
    if cal.gyro_bias_rad_s is not None:
        b = ", ".join(f"{x * 1e3:+.2f}" for x in cal.gyro_bias_rad_s)
        s = ", ".join(f"{x * 1e3:.2f}" for x in u["gyro_bias_rad_s"])
        lines.append(f"gyro bias [{b}] +- [{s}] mrad/s")
    if cal.drift_ppm is not None:
        lines.append(f"clock drift {cal.drift_ppm:+.1f} +- {u['drift_ppm']:.1f} ppm")
    if cal.rotation_estimated:
        lines.append(
            f"R_cam_imu estimated: {cal.R_cam_imu.round(4).tolist()} (axes: "
            f"imu_orientation={cal.stats.get('imu_orientation')} for src.correct)"
        )
    for key, why in cal.refused.items():
        lines.append(f"refused {key}: {why}")
    return lines


def run_calibrate(cfg: DictConfig) -> dict[str, Any]:
    """Run ``cfg`` (``conf/calibrate.yaml``); returns the content of ``calibration.json``."""
    if not cfg.get("input"):
        raise CalibrationError("give input=<recording folder>")
    if not cfg.get("out_dir"):
        raise CalibrationError("give out_dir=<folder for camchain-imucam.yaml, calibration.json>")
    opts = calib_options(cfg)
    if cfg.get("threads"):
        torch.set_num_threads(int(cfg.threads))
    rec = open_input(cfg)
    log.info(
        f"{rec.root}: {rec.format} recording, {len(rec)} frames, "
        f"{'no IMU' if rec.imu is None else f'{len(rec.imu.ns)} IMU samples'}"
    )
    check_possible(rec)  # the stated timing (the search's centre, cost_at_stated)
    t0 = time.perf_counter()
    cal = calibrate_recording(rec, opts, progress=bool(cfg.get("progress", True)))
    seconds = time.perf_counter() - t0
    for line in describe(cal):
        log.info(line)
    # the command that applies the estimate goes into calibration.json too (its "apply")
    command = apply_command(cfg, rec, cal, str(Path(str(cfg.out_dir)) / "camchain-imucam.yaml"))
    extra = {"input": str(rec.root), "format": rec.format, "seconds": seconds, "apply": command}
    paths = write_outputs(rec, cal, cfg.out_dir, extra)
    log.info(f"wrote {', '.join(paths.values())}; apply it: {command}")
    return {**extra, **cal.to_json(), "outputs": paths}


# the reader options of conf/calibrate.yaml that src.correct needs to open the same recording
_READER_KEYS = ("format", "camera", "whu_layout", "lens", "gyro_log", "imu_orientation",
                "allow_stabilized", "image_topic", "imu_topic", "camera_info_topic", "stamp_row",
                "exposure_ms")  # fmt: skip
_READER_DEFAULTS = {"format": "auto", "camera": "cam0", "allow_stabilized": False}


def apply_command(cfg: DictConfig, rec: Recording, cal: Calibration, camchain: str) -> str:
    """The whole ``python -m src.correct`` command that corrects the recording with the
    estimate: the same input and reader options, ``calib=`` the camchain written (EuRoC) or the
    timing overrides (other layouts), into ``<out_dir>/corrected``."""
    args = [f"input={cfg.input}"]
    for key in _READER_KEYS:
        value = _plain(cfg.get(key))
        if value is not None and value != _READER_DEFAULTS.get(key):
            args.append(f"{key}={value}")
    if rec.format == "euroc":
        args.append(f"calib={camchain}")
    else:
        if cfg.get("calib"):
            args.append(f"calib={cfg.calib}")
        args += override_args(cal)
    args += ["method=gyro", f"out_dir={Path(str(cfg.out_dir)) / 'corrected'}"]
    return "python -m src.correct " + " ".join(shlex.quote(a) for a in args)
