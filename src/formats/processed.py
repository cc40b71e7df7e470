"""The processed layout (``docs/formats.md``): its names and shapes, defined once here for every
reader and writer (``src.data.processed``, ``src.data.prepare.writer``, the synthetic sets, the
WHU conversion, the verification), and the facts the networks, the losses and the evaluation
depend on.

- A sequence is ``<root>/seqNN/`` (:func:`seq_dir_name`; ``seqN`` is read too,
  :data:`SEQ_DIR_RE`) holding :data:`CAM_DIR`; in it the per-sequence files of
  :data:`SEQUENCE_FILES` and, for each frame ``i``, ``<kind>/<i><suffix>`` for the kinds of
  :data:`FRAME_FILES` (:func:`frame_file`). The spec's four kinds (:data:`SPEC_FRAME_KINDS`) are
  in every processed folder, the authors' included; ``flows_rs2gs_cv`` is the project's extra.
  Shapes name ``n`` (frames), ``H`` and ``W`` (the image size); a number is a fixed size.
- Row poses are stored in metres / radians; the pose networks predict them scaled by
  :data:`POSE_SCALE` (the paper's factor, which keeps poses inside tanh's range).
- The row IMU has six channels ``gx, gy, gz, ax, ay, az`` (:data:`IMU_CHANNELS`, rad/s and m/s^2 in
  the rectified cam1 frame); each sensor setting of the paper's ablation feeds the channels of
  :data:`SENSOR_CHANNELS`.
- The networks' ResNet body has stride 32, so a processed image's width and height must be
  multiples of :data:`SIZE_MULTIPLE` (:func:`check_size`).
"""

from __future__ import annotations

import re
from collections.abc import Sequence
from dataclasses import dataclass

from src.utils.errors import UserError

__all__ = [
    "CAM_DIR",
    "FRAME_FILES",
    "IMU_CHANNELS",
    "META_FILE",
    "PACK_DIR",
    "POSE_SCALE",
    "SENSOR_CHANNELS",
    "SEQUENCE_FILES",
    "SEQ_DIR_RE",
    "SIZE_MULTIPLE",
    "SPEC_FRAME_KINDS",
    "SUMMARY_FILE",
    "LayoutFile",
    "check_sensors",
    "check_size",
    "frame_file",
    "select_imu",
    "seq_dir_name",
]


@dataclass(frozen=True)
class LayoutFile:
    """One file of the layout: ``name`` (a per-frame kind: its files' suffix), ``shape`` (``"n"``,
    ``"H"``, ``"W"`` or a fixed size per dimension) and ``dtype`` as ``src.prepare`` writes it
    (``"text"``: a comma-separated table, ``"png"``: an 8-bit grey image; readers take any float
    where it says a float)."""

    name: str
    shape: tuple[int | str, ...]
    dtype: str


CAM_DIR = "cam1"
"""The camera folder of a processed sequence (the rectified rolling-shutter camera)."""

SEQ_DIR_RE = re.compile(r"^seq(\d+)$")
"""A sequence folder's name: ``seq<N>``, ``N`` zero-padded or not."""

SEQUENCE_FILES: dict[str, LayoutFile] = {
    "camera": LayoutFile("camera.npy", (5,), "float64"),  # fx, fy, cx, cy, tx = P[0,3] / P[0,0]
    "lut": LayoutFile("v1_lut.npy", ("H", "W"), "int64"),  # raw scan line, processed-row units
    "row_poses": LayoutFile("pose_cam1_v1.npy", ("n", "H", 6), "float32"),  # tx ty tz rx ry rz
    "row_imu": LayoutFile("imu_cam1_v1.npy", ("n", "H", 6), "float32"),  # IMU_CHANNELS
    "pose_table": LayoutFile("pose_w_cam1.txt", ("n", 8), "text"),  # raw index, t xyz, q xyzw
}
"""The per-sequence files below ``seqNN/cam1/``, by role."""

FRAME_FILES: dict[str, LayoutFile] = {
    "images": LayoutFile(".png", ("H", "W"), "png"),  # the RS input
    "images_gs": LayoutFile(".png", ("H", "W"), "png"),  # GS1; written last (frame finished)
    "depth": LayoutFile(".npy", ("H", "W"), "float32"),  # z-depth, NaN = unknown
    "flows_rs2gs": LayoutFile(".npy", ("H", "W", 2), "float32"),  # RS -> GS1 (du, dv), NaN
    "flows_rs2gs_cv": LayoutFile(".npy", ("H", "W", 2), "float32"),  # constant-velocity variant
}
"""The per-frame folders below ``seqNN/cam1/``: frame ``i`` of kind ``k`` is
``k/<i><FRAME_FILES[k].name>``."""

SPEC_FRAME_KINDS = ("images", "images_gs", "depth", "flows_rs2gs")
"""The per-frame kinds of the spec (an authors' processed folder has exactly these)."""

META_FILE = "prepare_meta.json"
"""Settings the sequence was made with and the processed ``row_delay_s`` (absent: the authors')."""
SUMMARY_FILE = "prepare_summary.json"
"""Frames read, kept and dropped, timings (``src.prepare``)."""
PACK_DIR = "packed"
"""The reader's memory-mapped cache of the per-frame files."""


def seq_dir_name(seq_id: int) -> str:
    """Folder name of a processed sequence: ``seq01``, ``seq02``, ..."""
    return f"seq{int(seq_id):02d}"


def frame_file(kind: str, i: int) -> str:
    """``<kind>/<i><suffix>``: frame ``i``'s file of ``kind`` below ``seqNN/cam1/``."""
    return f"{kind}/{int(i)}{FRAME_FILES[kind].name}"


POSE_SCALE = 10.0
"""The pose networks predict ``POSE_SCALE * (tx, ty, tz, rx, ry, rz)``."""

IMU_CHANNELS = ("gx", "gy", "gz", "ax", "ay", "az")
"""Channel order of the processed row IMU (``imu_cam1_v1.npy``)."""

SENSOR_CHANNELS: dict[str, tuple[int, ...]] = {
    "none": (),
    "acc": (3, 4, 5),
    "gyr": (0, 1, 2),
    "full": (0, 1, 2, 3, 4, 5),
}
"""IMU channels (indices into :data:`IMU_CHANNELS`) that each sensor setting feeds."""

SIZE_MULTIPLE = 32
"""Processed width and height must be multiples of this (the networks' stride)."""


def check_sensors(sensors: str, name: str = "sensors") -> str:
    """``sensors`` if it is a key of :data:`SENSOR_CHANNELS`, else a UserError naming ``name``."""
    if sensors not in SENSOR_CHANNELS:
        raise UserError(f"{name} must be one of {list(SENSOR_CHANNELS)}, got {sensors!r}")
    return sensors


def select_imu(row_imu, sensors: str):
    """The channels of ``row_imu (..., 6)`` (tensor or array) that ``sensors`` selects.

    Returns:
        ``(..., C)`` with C = 0, 3 or 6.
    """
    return row_imu[..., list(SENSOR_CHANNELS[check_sensors(sensors)])]


def check_size(size: Sequence[int], name: str = "resolution") -> tuple[int, int]:
    """``(W, H)`` of a processed image, checked to be positive multiples of :data:`SIZE_MULTIPLE`.

    Raises:
        UserError: naming the setting ``name``, with the nearest sizes that work.
    """
    try:
        w, h = (int(x) for x in size)
    except (TypeError, ValueError):
        raise UserError(f"{name} must be [W, H] integers, got {size!r}") from None
    if w % SIZE_MULTIPLE or h % SIZE_MULTIPLE or w <= 0 or h <= 0:

        def near(x: int) -> int:
            return max(SIZE_MULTIPLE, SIZE_MULTIPLE * round(x / SIZE_MULTIPLE))

        raise UserError(
            f"{name}={[w, h]}: width and height must be positive multiples of {SIZE_MULTIPLE} "
            f"(the networks' stride), e.g. {[near(w), near(h)]}"
        )
    return w, h
