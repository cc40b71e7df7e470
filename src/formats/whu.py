"""Folder names, file patterns, column orders and units of a WHU-style RS-VI sequence.

The WHU RS-VI release layout could not be confirmed offline, so everything the reader assumes is a
field here, read from ``conf/data/whu.yaml`` (key ``layout``). The defaults describe what the
simulator's ``format=whu`` writer produces:

```
<root>/seq01/
  rs/images/<stamp>.png     rolling-shutter images; <stamp> = first-row time
  gs/images/<stamp>.png     global-shutter images of the same camera, same instants, same names
  frames.txt                one line per frame: t = <stamp> (first-row time of the RS image)
  imu.txt                   t wx wy wz ax ay az   (IMU frame; rad/s, m/s^2)
  groundtruth.txt           t tx ty tz qx qy qz qw   (T_world_imu)
  calib.yaml                intrinsics, distortion_coeffs, resolution, row_delay, T_cam_imu
```
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from src.utils.errors import InputNotFoundError, UserError

__all__ = [
    "GT_COLUMNS",
    "IMU_COLUMNS",
    "WhuLayout",
    "default_layout_path",
    "load_layout",
]

IMU_COLUMNS = ("t", "wx", "wy", "wz", "ax", "ay", "az")
GT_COLUMNS = ("t", "tx", "ty", "tz", "qw", "qx", "qy", "qz")
_TIME_UNITS = ("s", "ms", "us", "ns")
_GYRO_UNITS = {"rad/s": 1.0, "deg/s": 3.141592653589793 / 180.0}
_ACC_UNITS = {"m/s^2": 1.0, "g": 9.80665}


@dataclass(frozen=True)
class WhuLayout:
    """Where and how a WHU-style sequence stores each item (see the module docstring).

    Column lists name each column of a file in order; ``_`` marks a column to ignore. The IMU file
    needs ``t wx wy wz ax ay az``; the ground truth ``t tx ty tz qw qx qy qz`` (any order).
    ``calib_keys`` maps the reader's names to the keys of the calibration YAML.
    """

    seq_dir: str = "seq{n:02d}"
    rs_images: str = "rs/images"
    gs_images: str = "gs/images"
    image_name: str = "{stamp}.png"
    frames_file: str = "frames.txt"
    frames_columns: tuple[str, ...] = ("t",)
    imu_file: str = "imu.txt"
    imu_columns: tuple[str, ...] = ("t", "wx", "wy", "wz", "ax", "ay", "az")
    gt_file: str = "groundtruth.txt"
    gt_columns: tuple[str, ...] = ("t", "tx", "ty", "tz", "qx", "qy", "qz", "qw")
    gt_pose: str = "T_world_imu"
    calib_file: str = "calib.yaml"
    calib_keys: tuple[tuple[str, str], ...] = (
        ("intrinsics", "intrinsics"),
        ("distortion", "distortion_coeffs"),
        ("resolution", "resolution"),
        ("row_delay", "row_delay"),
        ("T_cam_imu", "T_cam_imu"),
    )
    delimiter: str = "whitespace"
    comment: str = "#"
    time_unit: str = "s"
    gyro_unit: str = "rad/s"
    acc_unit: str = "m/s^2"
    row_delay_unit: str = "s"
    gs_instant: str = "first_row"

    @property
    def split(self) -> str | None:
        """``str.split`` argument of the delimiter."""
        return None if self.delimiter == "whitespace" else self.delimiter

    @property
    def gyro_scale(self) -> float:
        """Factor to rad/s."""
        return _GYRO_UNITS[self.gyro_unit]

    @property
    def acc_scale(self) -> float:
        """Factor to m/s^2."""
        return _ACC_UNITS[self.acc_unit]

    def calib_key(self, name: str) -> str:
        return dict(self.calib_keys)[name]

    def to_dict(self) -> dict[str, Any]:
        d = dataclasses.asdict(self)
        d["frames_columns"] = list(self.frames_columns)
        d["imu_columns"] = list(self.imu_columns)
        d["gt_columns"] = list(self.gt_columns)
        d["calib_keys"] = dict(self.calib_keys)
        return d

    @classmethod
    def from_mapping(cls, m: Mapping[str, Any]) -> WhuLayout:
        """Build from a ``layout:`` block (missing keys keep their defaults); validates."""
        m = dict(m)
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(m) - names)
        if unknown:
            raise UserError(f"whu layout: unknown key(s) {unknown}; known: {sorted(names)}")
        for key in ("frames_columns", "imu_columns", "gt_columns"):
            if key in m:
                m[key] = tuple(str(c) for c in m[key])
        if "calib_keys" in m:
            merged = dict(cls.calib_keys)
            extra = sorted(set(m["calib_keys"]) - set(merged))
            if extra:
                raise UserError(f"whu layout: unknown calib_keys {extra}; known: {sorted(merged)}")
            merged.update({str(k): str(v) for k, v in dict(m["calib_keys"]).items()})
            m["calib_keys"] = tuple(merged.items())
        out = cls(**m)
        out.validate()
        return out

    def validate(self) -> None:
        def need(cond: bool, key: str, what: str) -> None:
            if not cond:
                raise UserError(f"whu layout: {key} {what}, got {getattr(self, key)!r}")

        need(self.time_unit in _TIME_UNITS, "time_unit", f"must be one of {list(_TIME_UNITS)}")
        need(self.row_delay_unit in _TIME_UNITS, "row_delay_unit",
             f"must be one of {list(_TIME_UNITS)}")  # fmt: skip
        need(self.gyro_unit in _GYRO_UNITS, "gyro_unit", f"must be one of {list(_GYRO_UNITS)}")
        need(self.acc_unit in _ACC_UNITS, "acc_unit", f"must be one of {list(_ACC_UNITS)}")
        need(self.gs_instant in ("first_row", "mid_row"), "gs_instant",
             "must be 'first_row' or 'mid_row'")  # fmt: skip
        need(self.gt_pose in ("T_world_imu", "T_world_cam"), "gt_pose",
             "must be 'T_world_imu' or 'T_world_cam'")  # fmt: skip
        need(self.image_name.count("{stamp}") == 1, "image_name", "must contain {stamp} once")
        need("{n" in self.seq_dir, "seq_dir", "must contain {n} (the sequence number)")
        for key, required in (
            ("frames_columns", ("t",)),
            ("imu_columns", IMU_COLUMNS),
            ("gt_columns", GT_COLUMNS),
        ):
            cols = getattr(self, key)
            named = [c for c in cols if c != "_"]
            need(sorted(named) == sorted(required) and cols[0] == "t", key,
                 f"must start with 't' and name each of {list(required)} once "
                 "('_' = ignored column)")  # fmt: skip


def default_layout_path() -> Path:
    """``conf/data/whu.yaml`` of this checkout."""
    return Path(__file__).resolve().parents[2] / "conf" / "data" / "whu.yaml"


def load_layout(source: str | Path | Mapping[str, Any] | WhuLayout | None = None) -> WhuLayout:
    """A ``WhuLayout`` from a YAML file (its ``layout:`` key), a mapping, or the default file."""
    if isinstance(source, WhuLayout):
        return source
    if source is None or isinstance(source, (str, Path)):
        path = Path(source) if source is not None else default_layout_path()
        if not path.is_file():
            raise InputNotFoundError(f"{path}: layout file not found")
        doc = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
        if "layout" not in doc:
            raise UserError(f"{path}: no `layout:` block")
        return WhuLayout.from_mapping(doc["layout"] or {})
    return WhuLayout.from_mapping(source)
