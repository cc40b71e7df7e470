"""Open a user's rolling-shutter recording of any supported layout (TUM-RS ``dso/``, EuRoC / ASL
with a Kalibr camchain, WHU-style): :func:`open_recording` detects the layout and calls its reader;
the types and conventions are :mod:`src.formats.recording`.
"""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

from src.formats.recording import FORMATS, Recording, RecordingError

__all__ = ["detect_format", "open_recording"]


def detect_format(path: Path, whu_layout=None) -> str:
    """The layout of ``path`` (one of :data:`FORMATS`).

    Raises:
        RecordingError: no layout matches, naming what was looked for.
    """
    path = Path(path)
    if not path.is_dir():
        raise RecordingError(f"input={path}: folder not found")
    if (path / "dso" / "camchain.yaml").is_file() or (
        path.name == "dso" and (path / "camchain.yaml").is_file()
    ):
        return "tumrs"
    if (path / "mav0").is_dir() or path.name == "mav0":
        return "euroc"
    from src.formats.whu import load_layout

    lay = load_layout(whu_layout)
    if (path / lay.calib_file).is_file() and (path / lay.frames_file).is_file():
        return "whu"
    raise RecordingError(
        f"input={path}: unknown recording layout; looked for dso/camchain.yaml (TUM-RS dso "
        f"export), mav0/ (EuRoC / ASL), {lay.calib_file} + {lay.frames_file} (WHU-style, the "
        "layout of conf/data/whu.yaml); give format=tumrs|euroc|whu to get that reader's message"
    )


def open_recording(
    path: str | Path,
    format: str = "auto",
    calib: str | Path | None = None,
    camera: str = "cam0",
    row_delay_s: float | None = None,
    readout_s: float | None = None,
    timeshift_cam_imu_s: float | None = None,
    whu_layout=None,
    require_row_delay: bool = True,
    readout_direction: str | None = None,
) -> Recording:
    """Read a recording of any supported layout.

    Args:
        path: the recording folder (``dataset-seqN`` or its ``dso``; a folder holding ``mav0``
            or ``mav0`` itself; a WHU-style sequence folder).
        format: one of :data:`FORMATS` or ``"auto"`` (:func:`detect_format`).
        calib: EuRoC only: the Kalibr camchain YAML (default: the one ``*camchain*.yaml`` in the
            sequence folder or in ``mav0``).
        camera: EuRoC only: the camera (``cam0``: ``mav0/cam0`` and the camchain's ``cam0``).
        row_delay_s, readout_s, timeshift_cam_imu_s, readout_direction: overrides of the
            calibration's (:meth:`RsCamera.with_overrides`).
        whu_layout: WHU only: a ``WhuLayout`` / mapping / YAML path (default conf/data/whu.yaml).
        require_row_delay: refuse a camera without a row delay (False: the calibration, which
            estimates it, reads such recordings; ``camera.row_delay_s`` is then None).

    Raises:
        RecordingError: an unknown layout, a missing or malformed file (named, with its line),
            unknown row delay.
    """
    path = Path(path).expanduser()
    fmt = detect_format(path, whu_layout) if format == "auto" else format
    if fmt == "tumrs":
        from src.data.tumrs.recording import read_tumrs_recording

        rec = read_tumrs_recording(path)
    elif fmt == "euroc":
        from src.data.euroc.reader import read_euroc_recording

        rec = read_euroc_recording(path, calib=calib, camera=camera)
    elif fmt == "whu":
        from src.data.whu.recording import read_whu_recording

        rec = read_whu_recording(path, whu_layout)
    else:
        raise RecordingError(f"format must be auto or one of {list(FORMATS)}, got {format!r}")
    cam = rec.camera.with_overrides(row_delay_s, readout_s, timeshift_cam_imu_s, readout_direction)
    if cam.row_delay_s is None and require_row_delay:
        raise RecordingError(
            f"{cam.source}: no rolling-shutter row delay: add line_delay (s per row), "
            "row_delay_s or readout_s (s for the whole image) to the camera, or give "
            "row_delay_s=... / readout_s=... (Kalibr's rolling-shutter calibration reports it), "
            "or estimate it from the recording (timing=estimate, or python -m src.calibrate)"
        )
    return replace(rec, camera=cam)
