"""Reader of any layout described by a ``recording.yaml`` (``src.formats.description``): a folder
holding one (``input=<folder>``) or the file itself (``input=<file>.yaml``).

Frames are image files (a ``{n}`` pattern or a glob, in name order; ``src.data.frames``) or one
video (decoded in order, ``src.data.video.frames``); their times come from the times table, never
from file names or the video's presentation times. Every value read is checked: a row that is not
a number names its file and line; times must increase; a times table with fewer rows than frames,
a missing frames folder, a pattern that matches nothing are refused. ``T_cam_imu`` /
``readout_s`` ``estimate`` leave the camera's ``T_cam_imu`` / ``row_delay_s`` None and say so in
``Recording.estimate`` (``python -m src.calibrate`` estimates them; ``src.correct`` refuses to
guess).
"""

from __future__ import annotations

import glob
import logging
import re
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from src.data.readers import Reader
from src.data.readers.options import NoOptions
from src.formats.description import DESCRIPTION_FILE, Description, TableSpec, read_description
from src.formats.recording import (
    ImuSamples,
    Recording,
    RecordingError,
    RsCamera,
    check_camera_model,
    parse_T_cam_imu,
)
from src.formats.sensor import row_delay_from_readout
from src.formats.textio import time_parser
from src.formats.video import is_video

log = logging.getLogger(__name__)

_SPLIT = re.compile(r"[,\s]+")


def detect(path: Path, options: NoOptions) -> Path | None:
    if path.is_dir() and (path / DESCRIPTION_FILE).is_file():
        return path / DESCRIPTION_FILE
    if path.is_file() and path.suffix.lower() in (".yaml", ".yml"):
        try:
            doc = yaml.safe_load(path.read_text(encoding="utf-8"))
        except (yaml.YAMLError, UnicodeDecodeError):
            return None
        if isinstance(doc, dict) and "frames" in doc and "gyro" in doc:
            return path
    return None


def _rows(spec: TableSpec) -> list[tuple[int, list[str]]]:
    """``(1-based line, fields)`` of each data row of ``spec.file``."""
    if not spec.file.is_file():
        raise RecordingError(f"{spec.file}: file not found ({spec.key}.file)")
    out = []
    with spec.file.open("r", encoding="utf-8", errors="replace") as f:
        for lineno, raw in enumerate(f, start=1):
            line = raw.strip()
            if lineno <= spec.skip_rows or not line or line.startswith("#"):
                continue
            parts = line.split(spec.delimiter) if spec.delimiter else _SPLIT.split(line)
            out.append((lineno, [p.strip() for p in parts]))
    if not out:
        raise RecordingError(f"{spec.file}: no data rows ({spec.key})")
    return out


def _field(spec: TableSpec, lineno: int, parts: list[str], col: int) -> str:
    if col >= len(parts):
        raise RecordingError(
            f"{spec.file}:{lineno}: {len(parts)} columns, {spec.key} needs column {col} (0-based)"
        )
    return parts[col]


def _read_table(spec: TableSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(ns (M,), values (M, len(columns)) in the project's unit, lines (M,))``; a table without
    a time column has its one column as ``ns``."""
    rows = _rows(spec)
    parse = time_parser(spec.time_unit)
    time_col = spec.columns[0] if spec.time_column is None else spec.time_column
    value_cols = () if spec.time_column is None else spec.columns
    ns = np.empty(len(rows), dtype=np.int64)
    values = np.empty((len(rows), len(value_cols)), dtype=np.float64)
    for i, (lineno, parts) in enumerate(rows):
        token = _field(spec, lineno, parts, time_col)
        try:
            ns[i] = parse(token)
        except ValueError as err:
            raise RecordingError(f"{spec.file}:{lineno}: time column {time_col}: {err}") from None
        for j, col in enumerate(value_cols):
            token = _field(spec, lineno, parts, col)
            try:
                values[i, j] = float(token)
            except ValueError:
                raise RecordingError(
                    f"{spec.file}:{lineno}: column {col} ({spec.key}) is not a number: {token!r}"
                ) from None
    if not np.isfinite(values).all():
        k = int(np.nonzero(~np.isfinite(values).all(axis=1))[0][0])
        raise RecordingError(f"{spec.file}:{rows[k][0]}: non-finite value ({spec.key})")
    lines = np.array([r[0] for r in rows], dtype=np.int64)
    bad = np.nonzero(np.diff(ns) <= 0)[0]
    if bad.size:
        k = int(bad[0])
        raise RecordingError(
            f"{spec.file}:{lines[k + 1]}: {spec.key} times do not increase ({int(ns[k])} ns on "
            f"line {lines[k]}, then {int(ns[k + 1])} ns)"
        )
    return ns, values * spec.scale, lines


def _frame_files(desc: Description) -> tuple[list[Path], list[int] | None]:
    """The image files of ``desc.frames`` in order, and each one's ``{n}`` (or None)."""
    full = str(desc.path.parent / desc.frames)
    folder = Path(full).parent
    if not folder.is_dir():
        raise RecordingError(f"{desc.path}: frames: folder {folder} not found")
    if "{n}" in full:
        head, _, tail = full.partition("{n}")
        if "{n}" in tail:
            raise RecordingError(f"{desc.path}: frames: {{n}} may appear once, in {desc.frames!r}")
        rx = re.compile(re.escape(head) + r"(\d+)" + re.escape(tail) + r"\Z")
        found = [
            (int(m.group(1)), Path(p))
            for p in glob.glob(glob.escape(head) + "*" + glob.escape(tail))
            if (m := rx.match(p))
        ]
        found.sort()
        numbers = [n for n, _ in found]
        if len(set(numbers)) != len(numbers):
            raise RecordingError(f"{desc.path}: frames: two files have the same number {{n}}")
        files = [p for _, p in found]
    else:
        numbers = None
        files = sorted(Path(p) for p in glob.glob(full))
    if not files:
        raise RecordingError(f"{desc.path}: frames: no file matches {desc.frames!r} in {folder}")
    return files, numbers


def _frame_ns(desc: Description, count: int, numbers: list[int] | None) -> np.ndarray:
    spec = desc.frame_times
    ns = _read_table(spec)[0]
    if desc.frame_row == "number":
        if numbers is None:
            raise RecordingError(
                f"{desc.path}: frame_times.row: number needs a frames pattern with {{n}}"
            )
        too_big = [n for n in numbers if not 1 <= n <= len(ns)]
        if too_big:
            raise RecordingError(
                f"{spec.file}: {len(ns)} rows, fewer than frame {too_big[0]} needs "
                f"(frame_times.row: number; frames {numbers[0]}..{numbers[-1]})"
            )
        return ns[np.asarray(numbers) - 1]
    if len(ns) != count:
        raise RecordingError(
            f"{spec.file}: {len(ns)} rows for {count} frames (frame_times.row: order needs one "
            "row per frame)"
        )
    return ns


def _imu(desc: Description, info: dict[str, Any]) -> ImuSamples:
    ns, gyro, _ = _read_table(desc.gyro)
    if desc.accelerometer is None:
        acc = np.zeros_like(gyro)
        info["accelerometer"] = "none described (zeros)"
    else:
        acc_ns, acc, _ = _read_table(desc.accelerometer)
        if acc_ns.shape != ns.shape or not np.array_equal(acc_ns, ns):
            acc = np.stack([np.interp(ns, acc_ns, acc[:, k]) for k in range(3)], axis=1)
            info["accelerometer"] = (
                f"{desc.accelerometer.file.name}, interpolated to the gyro times"
            )
    return ImuSamples(ns=ns, gyro=gyro, acc=acc, source=desc.gyro.file,
                      has_accelerometer=desc.accelerometer is not None)  # fmt: skip


def _inline_camera(desc: Description, size: tuple[int, int]) -> RsCamera:
    spec = desc.camera
    dist = np.asarray(spec.distortion, dtype=np.float64)
    check_camera_model(desc.path, "camera", spec.distortion_model, dist)
    k = np.asarray(spec.intrinsics, dtype=np.float64)
    if k[0] <= 0 or k[1] <= 0:
        raise RecordingError(f"{desc.path}: camera.intrinsics fx, fy must be > 0, got {k.tolist()}")
    return RsCamera(
        intrinsics=k,
        distortion_model=spec.distortion_model,
        distortion=dist,
        resolution=(int(size[0]), int(size[1])),
        T_cam_imu=None,
        timeshift_cam_imu_s=0.0,
        row_delay_s=None,
        source=desc.path,
        row_delay_source="",
    )


def _T_cam_imu(desc: Description, cam: RsCamera) -> tuple[np.ndarray | None, str]:
    value = desc.T_cam_imu
    if value is None:
        if "T_cam_imu" in desc.estimate:
            return None, f"estimate ({desc.path.name}): python -m src.calibrate estimates it"
        if cam.T_cam_imu is None:
            raise RecordingError(
                f"{desc.path}: T_cam_imu: give a 4 x 4 / 3 x 3 matrix, three "
                "axis letters (e.g. yXz) or estimate"
            )
        return cam.T_cam_imu, f"T_cam_imu of {cam.source.name}"
    if isinstance(value, str):
        from src.formats.imu_orientation import orientation_matrix

        T = np.eye(4)
        T[:3, :3] = orientation_matrix(value, what=f"{desc.path}: T_cam_imu")
        return T, f"T_cam_imu {value} in {desc.path.name}"
    try:
        T = parse_T_cam_imu(value)
    except RecordingError as err:
        raise RecordingError(f"{desc.path}: {err}") from None
    return T, f"T_cam_imu in {desc.path.name}"


def open_description(path: Path, options: NoOptions) -> Recording:
    """Read the recording ``path`` (a ``recording.yaml``, or a folder holding one) describes."""
    path = path / DESCRIPTION_FILE if path.is_dir() else path
    desc = read_description(path)
    info: dict[str, Any] = {"description": str(desc.path)}
    single = desc.path.parent / desc.frames
    frames, images = None, []
    if "{n}" not in desc.frames and not glob.has_magic(desc.frames) and is_video(single):
        from src.data.video.frames import VideoFrames, index_video

        index = index_video(single)
        frames, size, numbers, count = VideoFrames(index), index.size, None, len(index.frame_ns)
        info["video"] = str(single)
    else:
        import cv2

        images, numbers = _frame_files(desc)
        first = cv2.imread(str(images[0]), cv2.IMREAD_UNCHANGED)
        if first is None:
            raise RecordingError(f"{images[0]}: cannot be decoded as an image (frames)")
        size, count = (first.shape[1], first.shape[0]), len(images)
    frame_ns = _frame_ns(desc, count, numbers)
    imu = _imu(desc, info)
    spec = desc.camera
    if spec.intrinsics is not None:
        cam = _inline_camera(desc, size)
    else:
        from src.data.video.recording import lens_or_camchain_camera

        cam, profile = lens_or_camchain_camera(desc.path, size, spec.lens, spec.calib, spec.block)
        if cam.row_delay_s is None and profile is not None and profile.readout_s:
            cam = replace(
                cam,
                row_delay_s=row_delay_from_readout(profile.readout_s, size[1]),
                row_delay_source=f"frame_readout_time {profile.readout_s * 1e3:.3f} ms of the "
                f"lens profile {profile.path.name} (calibrated in {profile.describe()})",
            )
            log.warning(f"{desc.path}: no readout_s; using the {cam.row_delay_source}, which may "
                        "not be this recording's mode (readout_s=... overrides it)")  # fmt: skip
    T, info["imu_axes"] = _T_cam_imu(desc, cam)
    row_delay, row_source = cam.row_delay_s, cam.row_delay_source
    if desc.readout_s is not None:
        row_delay = row_delay_from_readout(desc.readout_s, size[1])
        row_source = f"readout_s {desc.readout_s * 1e3:.3f} ms in {desc.path.name}"
    elif "readout" in desc.estimate:
        row_delay, row_source = None, ""
        info["readout_source"] = (
            f"estimate ({desc.path.name}): python -m src.calibrate estimates it"
        )
    shift = cam.timeshift_cam_imu_s if desc.timeshift_cam_imu is None else desc.timeshift_cam_imu
    if desc.timeshift_cam_imu is None and cam.source == desc.path:
        info["timeshift_cam_imu"] = "unknown: 0 assumed (timeshift_cam_imu=... sets it)"
    cam = replace(
        cam,
        T_cam_imu=T,
        row_delay_s=row_delay,
        row_delay_source=row_source,
        timeshift_cam_imu_s=float(shift),
        readout_direction=desc.readout_direction,
    )
    return Recording(
        root=desc.path.parent,
        format="description",
        camera=cam,
        camera_name="cam0",
        frame_ns=frame_ns,
        images=images,
        imu=imu,
        exposure_ms=None,
        stamp_row=desc.stamp_row,
        frames_source=desc.frame_times.file,
        frames=frames,
        info=info,
        estimate=desc.estimate,
    )


READER = Reader(
    "description",
    NoOptions,
    f"{DESCRIPTION_FILE} (a description file: docs/formats.md), or input=<file>.yaml",
    detect,
    open_description,
)
