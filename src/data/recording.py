"""Open a user's rolling-shutter recording of any supported layout, the one way every command does
it: :func:`open_input` (a composed config: ``input=`` and the keys of the shared input config,
``src.data.readers.options``) or :func:`open_recording` (a path and those keys). The layout is
``format=`` or the first reader of ``src.data.readers.READERS`` whose ``detect`` recognises the
path; its reader opens it, then the options every layout shares apply (a camchain given as
``calib=`` to a layout without one of its own, the readout / offset / direction overrides,
``T_cam_imu=``). The types and conventions are :mod:`src.formats.recording`.
"""

from __future__ import annotations

import logging
from dataclasses import fields, replace
from pathlib import Path
from typing import Any

from src.data.readers import READERS, get_reader, readers
from src.data.readers.options import (
    CommonOptions,
    common_options,
    input_defaults,
    input_options,
    reader_options,
)
from src.formats.description import ESTIMATE
from src.formats.recording import Recording, RecordingError, parse_T_cam_imu

log = logging.getLogger(__name__)

__all__ = ["detect_format", "find_input", "open_input", "open_recording", "parse_T_cam_imu"]


def find_input(path: str | Path, **keys: Any) -> tuple[Path, str]:
    """``(the path to read, its layout)`` of ``path`` under ``format=auto``: the first reader
    whose ``detect`` recognises it (``keys``: input options a ``detect`` may need, such as
    ``whu_layout``).

    Raises:
        RecordingError: nothing at ``path``, or no reader recognises it (listing what each
            looked for), or a reader recognises it but finds it ambiguous or incomplete.
    """
    path = Path(path).expanduser()
    if not path.exists():
        raise RecordingError(f"input={path}: not found")
    keys = {**input_defaults(), **keys}
    for reader in readers():
        found = reader.detect(path, reader_options(reader, _own(reader, keys), f"input={path}"))
        if found is not None:
            return found, reader.name
    looked = "; ".join(f"{r.name}: {r.looks_for}" for r in readers())
    raise RecordingError(
        f"input={path}: unknown recording {'file' if path.is_file() else 'layout'}; looked for "
        f"{looked}; give format=<one of {list(READERS)}> to get that reader's message"
    )


def detect_format(path: str | Path, **keys: Any) -> str:
    """The layout of ``path`` (a name of ``READERS``, see :func:`find_input`)."""
    return find_input(path, **keys)[1]


def _own(reader: Any, keys: dict[str, Any]) -> dict[str, Any]:
    return {f.name: keys[f.name] for f in fields(reader.options) if f.name in keys}


def _apply_calib(rec: Recording, calib: str, camera: str) -> Recording:
    """``rec`` with the camera of block ``camera`` of the camchain ``calib`` (a layout whose
    reader takes no camchain); what the camchain leaves out (a readout, a T_cam_imu) stays."""
    from src.formats.kalibr import camera_from_camchain, read_camchain

    path = Path(calib).expanduser()
    cam = camera_from_camchain(path, read_camchain(path), camera)
    if tuple(cam.resolution) != tuple(rec.camera.resolution):
        raise RecordingError(
            f"{path}: {camera}.resolution {list(cam.resolution)} is not the recording's "
            f"{rec.camera.resolution[0]}x{rec.camera.resolution[1]} ({rec.root})"
        )
    estimate = tuple(
        e
        for e in rec.estimate
        if not (e == "readout" and cam.row_delay_s is not None)
        and not (e == "T_cam_imu" and cam.T_cam_imu is not None)
    )
    if cam.row_delay_s is None:
        cam = replace(
            cam, row_delay_s=rec.camera.row_delay_s, row_delay_source=rec.camera.row_delay_source
        )
    if cam.T_cam_imu is None:
        cam = replace(cam, T_cam_imu=rec.camera.T_cam_imu)
    rec.info["calibration"] = f"{camera} of {path}"
    return replace(rec, camera=cam, estimate=estimate)


def open_recording(path: str | Path, require_row_delay: bool = True, **keys: Any) -> Recording:
    """Read a recording of any supported layout.

    Args:
        path: the recording (a folder, a video, a bag, a ``recording.yaml``).
        require_row_delay: refuse a camera without a row delay (False: the calibration, which
            estimates it, reads such recordings; ``camera.row_delay_s`` is then None).
        keys: keys of the shared input config (``src.data.readers.options``: ``format``,
            ``calib``, ``camera``, ``readout_s``, ``lens``, ``image_topic``...); a key the
            recording's reader does not read, set to another value than its default, is refused.

    Raises:
        RecordingError: an unknown layout or option, a missing or malformed file (named, with
            its line), an unknown readout (the message names the ways to give it).
    """
    unknown = sorted(set(keys) - set(input_defaults()))
    if unknown:
        raise TypeError(f"open_recording: not input options: {unknown}")
    keys = {**input_defaults(), **keys}
    path = Path(path).expanduser()
    fmt = str(keys["format"])
    if fmt == "auto":
        path, fmt = find_input(path, **keys)
        reader = get_reader(fmt)
    elif fmt in READERS:
        reader = get_reader(fmt)
        if path.exists():
            path = (
                reader.detect(path, reader_options(reader, _own(reader, keys), f"input={path}"))
                or path
            )
    else:
        raise RecordingError(f"format must be auto or one of {list(READERS)}, got {fmt!r}")
    common = common_options(keys)
    opts = reader_options(reader, keys, f"input={path}")
    rec = reader.open(path, opts)
    try:
        return _finish(rec, common, opts, require_row_delay)
    except BaseException:
        rec.close()
        raise


def _finish(rec: Recording, common: CommonOptions, opts: Any, require: bool) -> Recording:
    if common.calib and not hasattr(opts, "calib"):
        rec = _apply_calib(rec, common.calib, common.camera)
    stated = rec.camera.row_delay_s
    cam = rec.camera.with_overrides(
        common.row_delay_s, common.readout_s, common.timeshift_cam_imu, common.readout_direction
    )
    if stated is not None and cam.row_delay_s != stated and rec.camera.row_delay_source:
        from src.formats.sensor import readout_time_s

        log.warning(
            f"{cam.row_delay_source} replaces the readout of {rec.camera.row_delay_source} "
            f"({readout_time_s(stated, cam.resolution[1]) * 1e3:.3f} ms)"
        )
    estimate = rec.estimate
    if common.T_cam_imu == ESTIMATE:  # as a description file's `T_cam_imu: estimate`
        cam = replace(cam, T_cam_imu=None)
        estimate = (*(e for e in estimate if e != "T_cam_imu"), "T_cam_imu")
        rec.info["T_cam_imu"] = "T_cam_imu=estimate override"
    elif common.T_cam_imu is not None:
        cam = replace(cam, T_cam_imu=parse_T_cam_imu(common.T_cam_imu))
        rec.info["T_cam_imu"] = "T_cam_imu= override"
    if cam.row_delay_s is not None:
        estimate = tuple(e for e in estimate if e != "readout")
    if cam.T_cam_imu is not None:
        estimate = tuple(e for e in estimate if e != "T_cam_imu")
    if estimate:
        log.warning(
            f"{rec.info.get('description', rec.root)}: {' and '.join(estimate)} left to "
            "estimate (python -m src.calibrate estimates them)"
        )
    if require and estimate:
        raise RecordingError(
            rec.info.get("estimate_refusal")  # the reader's own words (a video of unknown axes)
            or f"{rec.info.get('description', rec.root)} says {' and '.join(estimate)}: estimate; "
            f"estimate them with python -m src.calibrate input={rec.root} out_dir=<dir> and give "
            "calib=<dir>/camchain-imucam.yaml, or give timing=estimate"
        )
    if cam.row_delay_s is None and require:
        raise RecordingError(
            f"{cam.source}: no rolling-shutter row delay (readout) for {rec.root}: give "
            "readout_s=<s, first row to last> (or row_delay_s=<s per row>), a lens profile with a "
            "frame_readout_time (lens=<Gyroflow lens JSON>, videos), or a Kalibr camchain "
            "with line_delay (calib=<camchain-imucam.yaml>; Kalibr's rolling-shutter "
            "calibration reports it), or estimate it from the recording (timing=estimate, or "
            "python -m src.calibrate)"
        )
    if rec.frames is None:
        from src.data.frames import ImageFiles

        rec = replace(rec, frames=ImageFiles(rec.images, cam.resolution))
    return replace(rec, camera=cam, estimate=estimate)


def open_input(cfg: Any, require_row_delay: bool = True) -> Recording:
    """The recording ``cfg.input`` with the input keys of the composed config ``cfg`` (how
    ``src.correct``, ``src.calibrate`` and any other command open a recording)."""
    if not cfg.get("input"):
        raise RecordingError("give input=<recording>")
    return open_recording(str(cfg.input), require_row_delay, **input_options(cfg))
