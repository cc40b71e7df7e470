"""The gyroscope, accelerometer and camera facts a video file (or a Gyroflow ``.gcsv`` log)
carries, read with Gyroflow's ``telemetry-parser`` (never parsed by hand here).

What telemetry-parser 0.3 gives (measured on samples/karma.mp4 and on ``.gcsv`` files
written by ``src.formats.gcsv``; tests/data/test_video.py):

- ``Parser(path).normalized_imu()``: one dict per sample, ``timestamp_ms`` (ms from the first
  sample; for an MP4 that is the video's clock, 0 = the start of the file; a gcsv's own times
  ``t x tscale`` are restored from the parsed samples, as the format asks for the video's time
  source), ``gyro`` in **deg/s** (not rad/s), ``accl`` in m/s^2 (or
  None where the accelerometer, sampled at a lower rate, has no sample), in the camera's
  normalised axes (the file's own orientation applied where it states one, e.g. a ``.gcsv``'s
  ``orientation``); ``src.formats.imu_orientation`` maps them onto the camera frame;
- ``Parser(path).telemetry()``: the raw blocks, one per metadata payload: for GoPro ``Exposure``
  (SHUT, seconds per frame), ``Default`` (with ``EISE`` / ``EISA``, the in-camera stabilisation,
  and ``SROT``, the sensor readout in ms, on models that write them, as hexadecimal FourCC keys);
  for a ``.gcsv`` the header keys (``frame_readout_time`` in ms, ``frame_readout_direction``...)
  under ``Default`` / ``Metadata``.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import telemetry_parser

from src.formats.recording import RecordingError
from src.formats.video import mp4_truncation

__all__ = ["Telemetry", "read_telemetry"]

# GoPro FourCCs as telemetry-parser keys them when it has no name for them
_FOURCC = {"SROT": "0x53524f54", "EISE": "0x45495345", "EISA": "0x45495341"}


@dataclass(frozen=True)
class Telemetry:
    """The motion data of one file (see the module docstring).

    Attributes:
        path: the file read.
        camera, model: telemetry-parser's camera brand and model (``"GoPro"``, ``"HERO5 Black"``).
        ns: ``(M,)`` int64 sample times in ns on the video's clock.
        gyro: ``(M, 3)`` rad/s in the normalised IMU axes.
        acc: ``(M, 3)`` m/s^2 in the same axes (linearly interpolated to the gyro's times where
            the accelerometer is sampled apart), or None when the file has no accelerometer.
        exposure_s: ``(F,)`` exposure time of each frame (GoPro SHUT), or None.
        readout_s: the sensor readout stated by the file (GoPro SROT, a gcsv's
            ``frame_readout_time``), first row to last, or None.
        readout_direction: ``"top_to_bottom"`` unless the file says otherwise.
        stabilization: the in-camera stabilisation flags found (``{"EISE": "N", ...}``).
        metadata: other header facts (a gcsv's header).
    """

    path: Path
    camera: str
    model: str
    ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray | None
    exposure_s: np.ndarray | None
    readout_s: float | None
    readout_direction: str = "top_to_bottom"
    stabilization: dict[str, str] = field(default_factory=dict)
    metadata: dict[str, Any] = field(default_factory=dict)


_DIRECTIONS = {
    "0": "top_to_bottom",
    "toptobottom": "top_to_bottom",
    "1": "bottom_to_top",
    "180": "bottom_to_top",
    "bottomtotop": "bottom_to_top",
    "2": "left_to_right",
    "270": "left_to_right",
    "lefttoright": "left_to_right",
    "3": "right_to_left",
    "90": "right_to_left",
    "righttoleft": "right_to_left",
}


def _find(blocks: list[dict], key: str) -> list[Any]:
    """Every value of ``key`` in any group of any block."""
    out = []
    for block in blocks:
        for group in block.values():
            if isinstance(group, dict) and key in group:
                out.append(group[key])
    return out


def _log_start_ms(blocks: list[dict]) -> float | None:
    """A log's own time of its first gyro sample (a gcsv's first ``t`` x ``tscale``, ms), or None
    when the samples carry no time of their own (GoPro: times from the MP4 track)."""
    for block in blocks:
        data = (block.get("Gyroscope") or {}).get("Data")
        if isinstance(data, list) and data and isinstance(data[0], dict) and "t" in data[0]:
            return float(data[0]["t"]) * 1e3
    return None


def _parse(path: Path) -> tuple[telemetry_parser.Parser, list[dict], list[dict]]:
    try:
        parser = telemetry_parser.Parser(str(path))
        blocks = parser.telemetry()
        samples = parser.normalized_imu()
    except FileNotFoundError:
        raise RecordingError(f"{path}: file not found") from None
    except (OSError, ValueError, RuntimeError) as err:
        if (cut := mp4_truncation(path)) is not None:
            raise RecordingError(f"{path}: the file is cut short: {cut}") from None
        raise RecordingError(
            f"{path}: no gyroscope data: telemetry-parser finds no motion metadata in it ({err}); "
            "a video without an embedded gyro needs a Gyroflow .gcsv log beside it "
            f"({path.with_suffix('.gcsv').name}) or gyro_log=<file.gcsv>"
        ) from None
    return parser, blocks or [], samples or []


def read_telemetry(path: str | Path) -> Telemetry:
    """Read the motion data of a video file with embedded telemetry, or of a ``.gcsv`` log.

    Raises:
        RecordingError: no motion metadata, no gyroscope sample, sample times that do not
            increase (the sample named), non-finite values.
    """
    path = Path(path)
    parser, blocks, samples = _parse(path)
    rows = [s for s in samples if s.get("gyro") is not None]
    if not rows:
        raise RecordingError(
            f"{path}: no gyroscope samples in its metadata ({parser.camera} {parser.model}); "
            "give a Gyroflow .gcsv log with gyro_log=<file.gcsv>"
        )
    t_ms = np.array([float(s["timestamp_ms"]) for s in rows], dtype=np.float64)
    start = _log_start_ms(blocks)
    if start is not None:
        t_ms += start - t_ms[0]
    gyro = np.deg2rad(np.array([s["gyro"] for s in rows], dtype=np.float64))
    bad = np.nonzero(np.diff(t_ms) <= 0)[0]
    if bad.size:
        k = int(bad[0])
        raise RecordingError(
            f"{path}: gyroscope sample times go backwards (or repeat) at sample {k + 1}: "
            f"{t_ms[k]:.3f} ms then {t_ms[k + 1]:.3f} ms"
        )
    if not np.isfinite(gyro).all() or not np.isfinite(t_ms).all():
        k = int(np.nonzero(~(np.isfinite(gyro).all(1) & np.isfinite(t_ms)))[0][0])
        raise RecordingError(f"{path}: gyroscope sample {k} is not finite")
    acc_rows = [(float(s["timestamp_ms"]), s["accl"]) for s in samples if s.get("accl") is not None]
    acc = None
    if len(acc_rows) >= 2:
        ta = np.array([r[0] for r in acc_rows])
        va = np.array([r[1] for r in acc_rows], dtype=np.float64)
        order = np.argsort(ta, kind="stable")
        ta, va = ta[order], va[order]
        acc = np.stack([np.interp(t_ms, ta, va[:, k]) for k in range(3)], axis=1)
    exposure = None
    shut, units = [], set()
    for block in blocks:
        group = block.get("Exposure")
        if isinstance(group, dict) and group.get("Data") is not None:
            shut.append(np.asarray(group["Data"], dtype=np.float64).reshape(-1))
            units.add(str(group.get("Unit", "s")))
    if shut and units <= {"s", ""}:  # a unit this reader does not know: not used
        exposure = np.concatenate(shut)
    readout, direction = None, "top_to_bottom"
    srot = [v for v in _find(blocks, _FOURCC["SROT"]) + _find(blocks, "SROT") if v is not None]
    if srot:
        readout = float(np.asarray(srot[0], dtype=np.float64).reshape(-1)[0]) * 1e-3
    metadata: dict[str, Any] = {}
    for meta in _find(blocks, "Metadata"):
        if isinstance(meta, dict):
            metadata.update({str(k): v for k, v in meta.items()})
    if "frame_readout_time" in metadata:
        try:
            readout = float(metadata["frame_readout_time"]) * 1e-3
        except (TypeError, ValueError):
            raise RecordingError(
                f"{path}: frame_readout_time {metadata['frame_readout_time']!r} is not a number "
                "of ms"
            ) from None
        raw_dir = str(metadata.get("frame_readout_direction", "0")).strip().lower()
        if raw_dir not in _DIRECTIONS:
            raise RecordingError(
                f"{path}: frame_readout_direction {metadata['frame_readout_direction']!r} is "
                "unknown (0 top to bottom, 1 bottom to top, 2 left to right, 3 right to left)"
            )
        direction = _DIRECTIONS[raw_dir]
    if readout is not None and not (np.isfinite(readout) and readout >= 0):
        raise RecordingError(f"{path}: the stated readout {readout * 1e3} ms is not a time >= 0")
    stab = {}
    for name in ("EISE", "EISA"):
        found = _find(blocks, _FOURCC[name]) + _find(blocks, name)
        if found:
            stab[name] = str(found[0]).strip()
    return Telemetry(
        path=path,
        camera=str(parser.camera or ""),
        model=str(parser.model or ""),
        ns=np.rint(t_ms * 1e6).astype(np.int64),
        gyro=gyro,
        acc=acc,
        exposure_s=exposure,
        readout_s=readout,
        readout_direction=direction,
        stabilization=stab,
        metadata=metadata,
    )
