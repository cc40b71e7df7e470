"""``timing=`` of ``python -m src.correct``: which camera timing the correction uses.

- ``stated``: the recording's calibration (and overrides) as given.
- ``estimate``: the calibration of ``python -m src.calibrate`` on the recording first; its offset,
  row delay, direction (and, without ``T_cam_imu``, rotation) replace the stated ones; the
  estimate and its source go to ``summary.json``.
- ``check``: a cheap estimate on ``check_windows`` blocks of ``check_frames`` frames spread over
  the recording; a stated offset or row delay further than ``check_sigmas`` of the estimate's
  uncertainty (with the model's systematic error ``check_floor_offset_s`` / ``check_floor_readout``
  in quadrature) from it is a warning naming both values and the command that fixes it. The stated
  timing is used either way.
- ``auto`` (the default): ``check`` when its predicted cost is at most ``check_budget`` (10%) of
  the correction's, shrunk to fewer frames (down to 2 blocks of 6) when that makes it fit; else
  ``stated`` (said once in the log, which also says what the check covered). The prediction is
  the cost model of :func:`predicted_seconds`, whose per-frame costs were measured with
  ``python -m src.bench target=calibrate`` (its ``check``, ``correct_gyro`` and
  ``correct_network`` numbers): with those, a check of 30 frames of 640 x 512 pays off from
  about 1,300 frames of ``method=gyro`` or about 90 frames of ``method=network``.
"""

from __future__ import annotations

import logging
import math
from dataclasses import replace
from typing import Any

import numpy as np

from src.calibration.estimate import (
    CalibOptions,
    Calibration,
    CalibrationError,
    calibrate_recording,
)
from src.calibration.outputs import calibrated_camera
from src.formats.recording import Recording, RsCamera
from src.formats.sensor import readout_time_s
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = [
    "TIMINGS",
    "TimingError",
    "apply_timing",
    "check_frames",
    "check_options",
    "check_possible",
    "disagreements",
    "predicted_seconds",
]

TIMINGS = ("auto", "stated", "estimate", "check")
# measured together by `python -m src.bench target=calibrate` on the project's 2-core machine
# (load average 9.8, shared): reading + tracking one 640 x 512 frame of the check, the check's
# fixed cost (its 30 frames took 17.0 s), method=gyro per 640 x 512 output frame, and
# method=network per frame (ResNet-34 RsPoseNet + RsDepthNet at 320 x 256, 1 thread); only their
# ratios matter here
_TRACK_S_PER_FRAME = 0.137
_ESTIMATE_S = 12.9
_GYRO_S_PER_FRAME = 0.131
_NETWORK_S_PER_FRAME = 1.95
_REF_PIXELS = 640 * 512
# the smaller checks timing=auto falls back to, largest first: (blocks, frames per block)
_SMALLER_CHECKS = ((3, 8), (2, 8), (2, 6))


class TimingError(UserError):
    """``timing=`` cannot be done as asked; the message says why and what to do."""


def check_possible(rec: Recording, camera: RsCamera | None = None, what: str = "stated") -> None:
    """Refuse a timing no camera can have (:class:`TimingError` naming the value and where it
    came from): a row delay that is not > 0, a readout longer than the frame interval (a
    rolling-shutter sensor reads every row once per frame), an offset that puts every frame
    outside the IMU's samples. A readout above 90 % of the frame interval is warned about.
    ``camera``: the timing to check (default ``rec.camera``); ``what``: whose timing it is
    (``stated``, ``estimated``) for the messages."""
    cam = camera or rec.camera
    rows = cam.resolution[1]
    if cam.row_delay_s is not None:
        ld = float(cam.row_delay_s)
        origin = f"{what}, from {cam.row_delay_source} ({cam.source})"
        if not (math.isfinite(ld) and ld > 0):
            raise TimingError(
                f"row delay {ld * 1e6:g} us per row ({origin}): it must be a number > 0 "
                "(a rolling-shutter camera reads its rows one after the other)"
            )
        gaps = np.diff(rec.frame_ns)
        if len(gaps) and float(np.median(gaps)) > 0:
            dt = float(np.median(gaps)) * 1e-9
            readout = readout_time_s(ld, rows)
            if readout > dt:
                raise TimingError(
                    f"readout {readout * 1e3:.2f} ms (row delay {ld * 1e6:.4f} us x "
                    f"{rows - 1} rows; {origin}) is longer than the frame interval "
                    f"{dt * 1e3:.2f} ms ({1 / dt:.1f} frames/s of {rec.frames_source}): a "
                    "rolling-shutter sensor reads every row once per frame; give the sensor's "
                    "readout (readout_s=) or estimate it (python -m src.calibrate)"
                )
            if readout > 0.9 * dt:
                log.warning(
                    f"readout {readout * 1e3:.2f} ms ({origin}) is {100 * readout / dt:.0f}% of "
                    f"the frame interval {dt * 1e3:.2f} ms: possible, but rare; check it"
                )
    if rec.imu is None or len(rec.imu.ns) < 2 or len(rec) == 0:
        return
    shift = float(cam.timeshift_cam_imu_s)
    readout = readout_time_s(cam.row_delay_s or 0.0, rows)
    first = rec.frame_ns[0] * 1e-9 + shift
    last = rec.frame_ns[-1] * 1e-9 + shift + readout
    lo, hi = rec.imu.ns[0] * 1e-9, rec.imu.ns[-1] * 1e-9
    if last < lo or first > hi:
        raise TimingError(
            f"timeshift_cam_imu {shift * 1e3:+.3f} ms ({what}: {cam.source} or the "
            f"timeshift_cam_imu= override): the frames would be captured at {first - lo:+.3f} "
            f"to {last - lo:+.3f} s of the IMU's clock (its first sample at 0), but the IMU "
            f"({rec.imu.source}) covers 0 to {hi - lo:.3f} s: no frame has IMU samples. The "
            "IMU times are in another unit or on another clock than the frames' (a .gcsv needs "
            "its tscale), the log is another recording's, or the offset is wrong"
        )


def check_frames(n: int, windows: int, frames: int) -> list[int]:
    """Indices of ``windows`` blocks of ``frames`` consecutive frames spread evenly over ``n``
    frames (all of them when that is not fewer)."""
    if windows * frames >= n:
        return list(range(n))
    starts = np.linspace(0, n - frames, windows).round().astype(int)
    return sorted({int(s) + j for s in starts for j in range(frames)})


def predicted_seconds(rec: Recording, method: str, check_n: int, out_pixels: int) -> dict:
    """Predicted seconds of the check and of the correction (module docstring)."""
    w, h = rec.camera.resolution
    check = _ESTIMATE_S + check_n * _TRACK_S_PER_FRAME * (w * h) / _REF_PIXELS
    if method == "gyro":
        per_frame = _GYRO_S_PER_FRAME * max(out_pixels / _REF_PIXELS, 0.05)
    else:  # the networks run at their own (training) size
        per_frame = _NETWORK_S_PER_FRAME
    return {"check_s": check, "correct_s": len(rec) * per_frame}


def _options(cfg: Any) -> CalibOptions:
    from src.calibration.run import calib_options

    return calib_options(cfg or {})


def _estimate_info(cal: Calibration, how: str, frames: int) -> dict[str, Any]:
    return {
        "source": how,
        "frames_used": frames,
        "timeshift_cam_imu_s": cal.timeshift_cam_imu_s,
        "row_delay_s": cal.row_delay_s,
        "readout_direction": cal.readout_direction,
        "gyro_bias_rad_s": cal.gyro_bias_rad_s,
        "R_cam_imu": np.asarray(cal.R_cam_imu).tolist() if cal.rotation_estimated else None,
        "uncertainty": cal.uncertainty,
        "refused": cal.refused,
        "cost_at_estimate": cal.cost_at_estimate,
        "cost_at_stated": cal.cost_at_stated,
        "model": cal.stats.get("model"),
    }


def check_options(opts: CalibOptions, block: int) -> CalibOptions:
    """The settings of the check's estimate on blocks of ``block`` frames: ``opts`` with the
    windows no longer than a block."""
    return replace(opts, min_window_pairs=max(block - 2, 2))


def disagreements(
    cam: RsCamera, cal: Calibration, sigmas: float, floor_offset_s: float = 0.0,
    floor_readout: float = 0.0,
) -> list[str]:  # fmt: skip
    """Where the timing ``cam`` states is further than ``sigmas`` times the uncertainty of the
    difference from the estimate ``cal`` (one line per disagreeing value; none: it agrees). The
    uncertainty is the estimate's, with in quadrature the model's systematic error that the
    statistical one misses: ``floor_offset_s`` (s) and ``floor_readout`` (a share of the
    estimated row delay), both measured by the coverage study (docs/calibration.md)."""
    rows = cam.resolution[1]
    out = []
    d_off = abs(cal.timeshift_cam_imu_s - cam.timeshift_cam_imu_s)
    s_off = math.hypot(cal.uncertainty["timeshift_cam_imu_s"], floor_offset_s)
    if d_off > sigmas * s_off:
        out.append(
            f"timeshift_cam_imu: stated {cam.timeshift_cam_imu_s * 1e3:+.2f} ms, the data say "
            f"{cal.timeshift_cam_imu_s * 1e3:+.2f} +- {s_off * 1e3:.2f} ms"
        )
    # a row delay refused as too uncertain to use still shows a stated one far from it
    ld = cal.row_delay_s
    if ld is None:
        ld = cal.stats.get("row_delay_estimate_s")
    sig = cal.uncertainty.get("row_delay_s")
    if ld is not None and sig is not None and cam.row_delay_s is not None:
        s_ld = math.hypot(sig, floor_readout * ld)
        if abs(ld - cam.row_delay_s) > sigmas * s_ld:
            out.append(
                f"readout: stated {readout_time_s(cam.row_delay_s, rows) * 1e3:.2f} ms, the data "
                f"say {readout_time_s(ld, rows) * 1e3:.2f} +- "
                f"{readout_time_s(s_ld, rows) * 1e3:.2f} ms"
                + ("" if cal.row_delay_s is not None else " (too uncertain to use it)")
            )
    if cal.readout_direction is not None and cal.readout_direction != cam.readout_direction:
        out.append(
            f"readout direction: stated {cam.readout_direction}, the data say "
            f"{cal.readout_direction}"
        )
    return out


def apply_timing(
    rec: Recording,
    timing: str,
    method: str,
    calibration: Any = None,
    out_pixels: int | None = None,
    command: str = "python -m src.correct",
    progress: bool = True,
) -> tuple[Recording, dict[str, Any]]:
    """The recording with the timing ``timing`` asks for, and what was done (for
    ``summary.json``). ``calibration``: the estimation's settings (keys of
    ``conf/calibrate.yaml``; plus ``check_windows``, ``check_frames``, ``check_sigmas``,
    ``check_budget``).

    Raises:
        TimingError: an unknown ``timing``; an impossible stated or estimated timing
            (:func:`check_possible`); ``estimate`` on a recording that determines no line
            delay while it states none.
        CalibrationError: ``estimate`` on a recording that determines nothing.
    """
    if timing not in TIMINGS:
        raise TimingError(f"timing must be one of {list(TIMINGS)}, got {timing!r}")
    cfg = dict(calibration or {})
    windows = int(cfg.pop("check_windows", 3))
    block = int(cfg.pop("check_frames", 10))
    sigmas = float(cfg.pop("check_sigmas", 3.0))
    budget = float(cfg.pop("check_budget", 0.1))
    floors = (float(cfg.pop("check_floor_offset_s", 0.0001)),
              float(cfg.pop("check_floor_readout", 0.01)))  # fmt: skip
    # timing=estimate replaces the stated row delay: only its offset (the search's centre) counts
    stated = replace(rec.camera, row_delay_s=None) if timing == "estimate" else rec.camera
    check_possible(rec, stated, "stated")
    if timing == "stated":
        return rec, {"mode": "stated"}
    opts = _options(cfg)
    if timing == "estimate":
        cal = calibrate_recording(rec, opts, progress=progress)
        cam = calibrated_camera(rec, cal)
        check_possible(rec, cam, "estimated")
        if cam.row_delay_s is None:
            raise TimingError(
                f"{rec.root}: timing=estimate: the row delay is refused "
                f"({cal.refused.get('row_delay_s')}) and the recording states none; give "
                "readout_s=... (the sensor's readout) with timing=stated"
            )
        if "row_delay_s" in cal.refused:
            log.warning(
                f"timing=estimate: row delay refused ({cal.refused['row_delay_s']}); the "
                f"stated {cam.row_delay_s * 1e6:.3f} us/row is used"
            )
        info = {"mode": "estimate", **_estimate_info(cal, "src.calibration estimate", len(rec))}
        info["stated"] = cal.stated
        log.info(
            f"timing=estimate: timeshift_cam_imu {cal.timeshift_cam_imu_s * 1e3:+.3f} ms, "
            f"row delay {cam.row_delay_s * 1e6:.4f} us ({cam.readout_direction})"
        )
        return replace(rec, camera=cam), info
    frames = check_frames(len(rec), windows, block)
    if timing == "auto":
        if rec.imu is None or rec.camera.T_cam_imu is None or rec.camera.row_delay_s is None:
            return rec, {"mode": "stated", "check": "skipped: nothing to check against"}
        w, h = rec.camera.resolution
        fitted = None
        for n_win, n_frames in ((windows, block), *_SMALLER_CHECKS):
            if n_win * n_frames > windows * block:
                continue
            trial = check_frames(len(rec), n_win, n_frames)
            pred = predicted_seconds(rec, method, len(trial), out_pixels or w * h)
            share = pred["check_s"] / max(pred["correct_s"], 1e-9)
            if share <= budget:
                fitted = (n_win, n_frames, trial)
                break
        if fitted is None:
            msg = (
                f"skipped: even its smallest form ({len(trial)} frames) would cost about "
                f"{100 * share:.0f}% of the run (> check_budget={budget:.0%}); timing=check "
                "forces it"
            )
            log.info(f"timing=auto: the timing check is {msg}")
            return rec, {"mode": "stated", "check": msg, "predicted": pred}
        windows, block, frames = fitted
        log.info(
            f"timing=auto: checking the stated offset, readout and direction on {len(frames)} "
            f"frames ({windows} blocks of {block}), predicted {pred['check_s']:.0f} s = "
            f"{100 * share:.0f}% of the run's {pred['correct_s']:.0f} s (check_budget="
            f"{budget:.0%})"
        )
    try:
        cal = calibrate_recording(rec, check_options(opts, block), frames=frames,
                                  progress=progress)  # fmt: skip
    except CalibrationError as err:
        log.warning(f"timing check: the recording cannot check its timing: {err}")
        return rec, {"mode": "stated", "check": f"not possible: {err}"}
    bad = disagreements(rec.camera, cal, sigmas, *floors)
    info = {"mode": "stated", "check": "done", **_estimate_info(cal, "timing check", len(frames))}
    info["disagreements"] = bad
    if bad:
        log.warning(
            f"timing check ({len(frames)} frames): the stated timing disagrees with the data by "
            f"more than {sigmas:g} sigma: {'; '.join(bad)}. Fix: {command} input={rec.root} ... "
            "timing=estimate (or python -m src.calibrate input=... out_dir=<dir>, then "
            "calib=<dir>/camchain-imucam.yaml)"
        )
    else:
        off = cal.timeshift_cam_imu_s
        log.info(
            f"timing check ({len(frames)} frames): the stated timing agrees with the data "
            f"(offset {off * 1e3:+.2f} +- {cal.uncertainty['timeshift_cam_imu_s'] * 1e3:.2f} ms)"
        )
    if not math.isfinite(cal.cost_at_estimate):
        info["check"] = "done (cost not finite)"
    return rec, info
