"""Reader of WHU-style rolling-shutter VI sequences, driven by a ``WhuLayout``.

``read_sequence(seq_dir, layout)`` returns the RS/GS image paths of every frame, the IMU samples
(converted to rad/s and m/s^2), the ground-truth poses and the camera calibration. The layout
(``conf/data/whu.yaml`` key ``layout``) says where each item is and how it is written.

Conventions
- Timestamps are converted exactly to int64 nanoseconds.
- The frame stamp is the RS image's first-row time; RS row ``r`` is read at
  ``frame + r * row_delay_s``; the GS image of a frame is at ``gs_ns`` (first or middle row).
- ``T_cam_imu`` maps IMU-frame points into the camera; ground-truth poses are ``layout.gt_pose``
  (quaternion returned scalar first).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from src.formats.sensor import CameraCalib, middle_row, row_time_s
from src.formats.textio import (
    RawFormatError,
    Table,
    load_yaml,
    read_table,
    rigid_transform,
    time_parser,
)
from src.formats.whu import WhuLayout, load_layout
from src.utils.errors import InputNotFoundError

__all__ = [
    "WhuFormatError",
    "WhuSequence",
    "check_frames_listed",
    "find_sequences",
    "imu_of",
    "list_images",
    "read_calib",
    "read_layout_table",
    "read_sequence",
]

_MAX_LISTED = 5


class WhuFormatError(RawFormatError):
    """A WHU-style sequence does not match its layout (file, line and what is wrong)."""


@dataclass(frozen=True)
class WhuSequence:
    """One parsed WHU-style sequence.

    Attributes:
        root: the sequence folder. layout: the layout used.
        camera: the camera's calibration (``T_cam_imu`` maps IMU points into it).
        row_delay_s: seconds per image row.
        frame_ns: ``(N,)`` int64 first-row times. gs_ns: ``(N,)`` int64 GS image instants.
        rs_images, gs_images: ``N`` paths each.
        imu_ns ``(M,)``; gyro ``(M, 3)`` rad/s; acc ``(M, 3)`` m/s^2 (IMU frame, with gravity).
        gt_ns ``(K,)``; gt_t ``(K, 3)`` m; gt_q_wxyz ``(K, 4)``: ``layout.gt_pose``.
    """

    root: Path
    layout: WhuLayout
    camera: CameraCalib
    row_delay_s: float
    frame_ns: np.ndarray
    gs_ns: np.ndarray
    rs_images: list[Path]
    gs_images: list[Path]
    imu_ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray
    gt_ns: np.ndarray
    gt_t: np.ndarray
    gt_q_wxyz: np.ndarray


def read_calib(
    path: Path, layout: WhuLayout, error: type[ValueError] = WhuFormatError
) -> tuple[CameraCalib, float]:
    """The camera (equidistant lens) and the row delay (s) of a layout's calibration file.

    Raises:
        InputNotFoundError: no such file.
        error: a missing or malformed key (named with the layout's key and what it means), a
            row delay that is not > 0, a ``T_cam_imu`` that is not rigid.
    """
    doc = load_yaml(path, error)
    if not isinstance(doc, dict):
        raise error(f"{path}: expected a mapping")

    def get(name: str, shape: tuple[int, ...]) -> np.ndarray:
        key = layout.calib_key(name)
        if key not in doc:
            raise error(f"{path}: key {key!r} ({name}) is missing")
        try:
            arr = np.asarray(doc[key], dtype=np.float64)
        except (TypeError, ValueError):
            raise error(f"{path}: {key} is not numeric") from None
        if arr.shape != shape or not np.isfinite(arr).all():
            raise error(f"{path}: {key} must be finite with shape {shape}, got {arr.shape}")
        return arr

    res = get("resolution", (2,))
    if (res <= 1).any() or (res != np.round(res)).any():
        raise error(f"{path}: {layout.calib_key('resolution')} must be integers > 1")
    scale = {"s": 1.0, "ms": 1e-3, "us": 1e-6, "ns": 1e-9}[layout.row_delay_unit]
    row_delay = float(get("row_delay", ())) * scale
    if not row_delay > 0:
        raise error(f"{path}: {layout.calib_key('row_delay')} must be > 0")
    key = layout.calib_key("T_cam_imu")
    cam = CameraCalib(
        intrinsics=get("intrinsics", (4,)),
        distortion=get("distortion", (4,)),
        resolution=(int(res[0]), int(res[1])),
        T_cam_imu=rigid_transform(path, key, get("T_cam_imu", (4, 4)), error),
    )
    return cam, row_delay


def _columns(table, columns: tuple[str, ...], names: tuple[str, ...]) -> np.ndarray:
    """Values of the named columns (the table's ``values`` hold columns 1.. of the file)."""
    pos = {c: i - 1 for i, c in enumerate(columns) if c != "_"}
    return np.stack([table.values[:, pos[n]] for n in names], axis=-1)


def read_layout_table(
    root: Path, layout: WhuLayout, which: str, error: type[ValueError] = WhuFormatError
) -> Table:
    """The layout's ``frames``, ``imu`` or ``gt`` table of sequence ``root`` (its columns, time
    unit, separator and comment character; ``_`` columns skipped).

    Raises:
        InputNotFoundError: no such file.
        error: a malformed line (file and line).
    """
    name, cols = {
        "frames": (layout.frames_file, layout.frames_columns),
        "imu": (layout.imu_file, layout.imu_columns),
        "gt": (layout.gt_file, layout.gt_columns),
    }[which]
    skip = tuple(i for i, c in enumerate(cols) if c == "_")
    return read_table(
        root / name,
        len(cols),
        ignore=skip,
        delimiter=layout.split,
        comment=layout.comment,
        parse_time=time_parser(layout.time_unit),
        error_cls=error,
    )


def imu_of(table: Table, layout: WhuLayout) -> tuple[np.ndarray, np.ndarray]:
    """``(gyro, acc)`` of an IMU table in rad/s and m/s^2 (the layout's scales applied)."""
    gyro = _columns(table, layout.imu_columns, ("wx", "wy", "wz")) * layout.gyro_scale
    acc = _columns(table, layout.imu_columns, ("ax", "ay", "az")) * layout.acc_scale
    return gyro, acc


def read_sequence(
    seq_dir: str | Path, layout: WhuLayout | dict[str, Any] | str | Path | None = None
) -> WhuSequence:
    """Read one WHU-style sequence folder.

    Args:
        seq_dir: the sequence folder.
        layout: a ``WhuLayout``, a ``layout:`` mapping, a YAML file with a ``layout:`` key, or
            ``None`` for ``conf/data/whu.yaml``.

    Raises:
        FileNotFoundError: a missing folder or file (named).
        WhuFormatError: malformed content (file and line), RS/GS image names that differ or do
            not match the frame list (the first few listed).
    """
    lay = load_layout(layout)
    root = Path(seq_dir)
    if not root.is_dir():
        raise InputNotFoundError(f"{root}: folder not found")
    camera, row_delay = read_calib(root / lay.calib_file, lay)
    frames, imu, gt = (read_layout_table(root, lay, k) for k in ("frames", "imu", "gt"))
    images = {key: list_images(root / rel, lay) for key, rel in
              (("rs", lay.rs_images), ("gs", lay.gs_images))}  # fmt: skip
    only_rs, only_gs = (
        images["rs"].keys() - images["gs"].keys(),
        images["gs"].keys() - images["rs"].keys(),
    )
    if only_rs or only_gs:
        raise WhuFormatError(
            f"{root}: {lay.rs_images} and {lay.gs_images} names differ: only RS: "
            f"[{_first(images['rs'], only_rs)}]; only GS: [{_first(images['gs'], only_gs)}]"
        )
    check_frames_listed(root, lay, frames, images["rs"])
    q = _columns(gt, lay.gt_columns, ("qw", "qx", "qy", "qz"))
    norm = np.linalg.norm(q, axis=1)
    if (np.abs(norm - 1.0) > 1e-3).any():
        i = int(np.argmax(np.abs(norm - 1.0) > 1e-3))
        raise WhuFormatError(f"{root / lay.gt_file}:{gt.lines[i]}: quaternion norm {norm[i]:.6f}")
    mid_row = middle_row(camera.resolution[1])
    offset = 0.0 if lay.gs_instant == "first_row" else row_time_s(0.0, mid_row, row_delay)
    gyro, acc = imu_of(imu, lay)
    return WhuSequence(
        root=root,
        layout=lay,
        camera=camera,
        row_delay_s=row_delay,
        frame_ns=frames.ns,
        gs_ns=frames.ns + round(offset * 1e9),
        rs_images=[images["rs"][int(t)] for t in frames.ns],
        gs_images=[images["gs"][int(t)] for t in frames.ns],
        imu_ns=imu.ns,
        gyro=gyro,
        acc=acc,
        gt_ns=gt.ns,
        gt_t=_columns(gt, lay.gt_columns, ("tx", "ty", "tz")),
        gt_q_wxyz=q,
    )


def check_frames_listed(
    root: Path,
    layout: WhuLayout,
    frames: Table,
    images: dict[int, Path],
    error: type[ValueError] = WhuFormatError,
    extra_ok: bool = False,
) -> None:
    """Raise ``error`` unless the frame list and the RS images name the same stamps (images not
    listed are allowed with ``extra_ok``); the first few of each side are named."""
    listed = set(frames.ns.tolist())
    missing, extra = listed - images.keys(), images.keys() - listed
    if missing or (extra and not extra_ok):
        raise error(
            f"{root / layout.frames_file}: frames and images differ: listed without image (ns): "
            f"[{', '.join(str(t) for t in sorted(missing)[:_MAX_LISTED])}]; "
            f"images not listed: [{_first(images, set() if extra_ok else extra)}]"
        )


def list_images(
    folder: Path, lay: WhuLayout, error: type[ValueError] = WhuFormatError
) -> dict[int, Path]:
    """Images of ``folder`` named by ``lay.image_name``, keyed by their stamp in ns.

    Raises:
        InputNotFoundError: no such folder.
        error: an image whose name does not parse.
    """
    if not folder.is_dir():
        raise InputNotFoundError(f"{folder}: image folder not found")
    parse = time_parser(lay.time_unit)
    prefix, suffix = lay.image_name.split("{stamp}")
    out: dict[int, Path] = {}
    for p in folder.iterdir():
        name = p.name
        if name.startswith(".") or not (name.startswith(prefix) and name.endswith(suffix)):
            continue
        try:
            out[parse(name[len(prefix) : len(name) - len(suffix)])] = p
        except ValueError:
            raise error(f"{p}: image name must be {lay.image_name!r}") from None
    return out


def _first(images: dict[int, Path], keys, n: int = _MAX_LISTED) -> str:
    items = sorted(keys)
    more = f" ... (+{len(items) - n} more)" if len(items) > n else ""
    return ", ".join(images[k].name for k in items[:n]) + more


def find_sequences(root: str | Path, layout=None) -> dict[int, Path]:
    """Sequence folders under ``root`` named by ``layout.seq_dir`` (``N`` = 1..999), by ``N``."""
    lay = load_layout(layout)
    root = Path(root)
    if not root.is_dir():
        raise InputNotFoundError(f"{root}: folder not found")
    found = {}
    for n in range(1, 1000):
        p = root / lay.seq_dir.format(n=n)
        if p.is_dir():
            found[n] = p
    return found
