"""The description file ``recording.yaml``: the layout of any recording the other readers do not
know (phone loggers, a folder of frames with a time file and a gyro text log), in a few lines
(docs/formats.md, "The description file"; read by ``src.data.readers.description``).

```yaml
frames: frames/RE_frame-{n}.jpg   # image files: a pattern with {n} (the frame number) or a
                                  # glob; or one video file (frames decoded in order)
frame_times:                      # the frame times: one row per frame
  file: framestamp.txt
  column: 0                       # 0-based column (default 0)
  unit: s                         # s | ms | us | ns
  row: number                     # number: frame {n} is row n (1-based); order: the k-th frame
                                  # (name order, or video order) is the k-th row (default)
  stamp: first                    # the instant a time stamps: first (capture of the first-read
                                  # row) | middle | exposure_start (src.formats.recording)
gyro:
  file: gyro.txt
  columns: [0, 1, 2]              # x, y, z (0-based)
  time_column: 3
  unit: rad/s                     # src.formats.units.GYRO_UNITS
  time_unit: s
accelerometer:                    # optional (absent: zeros); file default: the gyro's
  columns: [4, 5, 6]
  unit: m/s^2                     # src.formats.units.ACC_UNITS
camera:                           # one of: intrinsics (+ distortion), calib, lens
  intrinsics: [573.8534, 575.0448, 406.0101, 309.0112]   # fx, fy, cx, cy (pixels)
  distortion_model: none          # none | radtan | equidistant
T_cam_imu: yXz                    # 4 x 4 / 3 x 3 (IMU points into the camera), 3 axis letters
                                  # (src.formats.imu_orientation), or estimate
readout_s: estimate               # seconds, first row to last, or estimate
```

``T_cam_imu`` and ``readout_s`` may be left out when the camera's camchain / lens profile
states them (a camera without them then has none: the commands ask for them). Every table
(``frame_times``, ``gyro``, ``accelerometer``) also takes ``delimiter`` (default:
any run of commas and white space) and ``skip_rows`` (lines skipped at the top, default 0;
lines starting with ``#`` are always skipped). Optional top-level keys: ``readout_direction``
(``top_to_bottom``), ``timeshift_cam_imu`` (s, ``t_imu = t_cam + shift``; default 0, said so).
Paths are relative to the description file. An unknown key, a unit not in
``src.formats.units`` or a value of the wrong type is refused with the file and the key.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from src.formats.recording import STAMP_ROWS, RecordingError
from src.formats.sensor import READOUT_DIRECTIONS
from src.formats.textio import load_yaml
from src.formats.units import ACC_UNITS, GYRO_UNITS, TIME_UNITS, unit_factor

__all__ = [
    "DESCRIPTION_FILE",
    "ESTIMATE",
    "CameraSpec",
    "Description",
    "TableSpec",
    "read_description",
]

DESCRIPTION_FILE = "recording.yaml"
"""The description's name beside the data (``input=<folder>`` finds it)."""
ESTIMATE = "estimate"
"""The value of ``T_cam_imu`` / ``readout_s`` that leaves them to ``python -m src.calibrate``."""

_ROWS = ("number", "order")


@dataclass(frozen=True)
class TableSpec:
    """Where one text table's values are: ``file``, the value ``columns`` (0-based), their
    factor to the project's unit (``scale``), the time column and its ns per unit."""

    file: Path
    columns: tuple[int, ...]
    scale: float
    time_column: int | None
    time_unit: str
    delimiter: str | None
    skip_rows: int
    key: str


@dataclass(frozen=True)
class CameraSpec:
    """The camera: a Kalibr camchain (``calib``, ``block``), a Gyroflow lens profile (``lens``)
    or inline ``intrinsics`` (fx, fy, cx, cy) with ``distortion_model`` / ``distortion``."""

    calib: Path | None = None
    block: str = "cam0"
    lens: Path | None = None
    intrinsics: tuple[float, ...] | None = None
    distortion_model: str = "none"
    distortion: tuple[float, ...] = ()


@dataclass(frozen=True)
class Description:
    """A parsed ``recording.yaml`` (module docstring); ``path`` is the file."""

    path: Path
    frames: str
    frame_times: TableSpec
    frame_row: str
    stamp_row: str
    gyro: TableSpec
    accelerometer: TableSpec | None
    camera: CameraSpec
    T_cam_imu: Any
    readout_s: float | str | None
    readout_direction: str = "top_to_bottom"
    timeshift_cam_imu: float | None = None
    estimate: tuple[str, ...] = field(default=())


def _check_keys(path: Path, where: str, node: Any, known: tuple[str, ...], required=()) -> dict:
    if not isinstance(node, dict):
        raise RecordingError(
            f"{path}: {where} must be a mapping (keys {list(known)}), got {node!r}"
        )
    bad = sorted(str(k) for k in node if k not in known)
    if bad:
        raise RecordingError(f"{path}: unknown key(s) {bad} in {where}; known: {list(known)}")
    missing = [k for k in required if k not in node]
    if missing:
        raise RecordingError(f"{path}: {where} needs {missing}")
    return node


def _int(path: Path, key: str, value: Any, minimum: int = 0) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < minimum:
        raise RecordingError(f"{path}: {key} must be an integer >= {minimum}, got {value!r}")
    return value


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, int | float):
        raise RecordingError(f"{path}: {key} must be a number, got {value!r}")
    return float(value)


def _choice(path: Path, key: str, value: Any, choices) -> str:
    if value not in choices:
        raise RecordingError(f"{path}: {key} must be one of {list(choices)}, got {value!r}")
    return str(value)


def _file(path: Path, key: str, value: Any) -> Path:
    if not isinstance(value, str) or not value:
        raise RecordingError(f"{path}: {key} must be a file name, got {value!r}")
    return (path.parent / value).expanduser()


_TABLE_KEYS = ("file", "delimiter", "skip_rows")


def _table(
    path: Path,
    key: str,
    node: Any,
    value_key: str,
    units: dict,
    n: int,
    default_file: Path | None = None,
) -> TableSpec:
    """A table's spec; ``value_key`` is ``column`` (one value) or ``columns`` (``n`` values)."""
    times = key != "frame_times"
    known = (*_TABLE_KEYS, value_key, "unit", *(("time_column", "time_unit") if times else ()))
    required = [k for k in ("file",) if default_file is None] + (
        ["unit"] + (["columns", "time_column", "time_unit"] if times else [])
    )
    node = _check_keys(path, key, node, known, required)
    file = _file(path, f"{key}.file", node["file"]) if "file" in node else default_file
    if times:
        cols = node["columns"]
        if not (isinstance(cols, list) and len(cols) == n):
            raise RecordingError(
                f"{path}: {key}.columns must list {n} column numbers, got {cols!r}"
            )
        columns = tuple(_int(path, f"{key}.columns", c) for c in cols)
        scale = unit_factor(units, node["unit"], f"{path}: {key}.unit")
        time_column = _int(path, f"{key}.time_column", node["time_column"])
        time_unit = node["time_unit"]
    else:
        columns = (_int(path, f"{key}.column", node.get("column", 0)),)
        scale, time_column, time_unit = 1.0, None, node["unit"]
    unit_factor(TIME_UNITS, time_unit, f"{path}: {key}.{'time_unit' if times else 'unit'}")
    delimiter = node.get("delimiter")
    if delimiter is not None and (not isinstance(delimiter, str) or not delimiter):
        raise RecordingError(f"{path}: {key}.delimiter must be a character, got {delimiter!r}")
    return TableSpec(
        file=file,
        columns=columns,
        scale=scale,
        time_column=time_column,
        time_unit=str(time_unit),
        delimiter=delimiter,
        skip_rows=_int(path, f"{key}.skip_rows", node.get("skip_rows", 0)),
        key=key,
    )


def _camera(path: Path, node: Any) -> CameraSpec:
    known = ("calib", "block", "lens", "intrinsics", "distortion_model", "distortion")
    node = _check_keys(path, "camera", node, known)
    given = [k for k in ("calib", "lens", "intrinsics") if k in node]
    if len(given) != 1:
        raise RecordingError(
            f"{path}: camera needs exactly one of calib (a Kalibr camchain), lens (a Gyroflow "
            f"lens profile) or intrinsics [fx, fy, cx, cy]; got {given or 'none'}"
        )
    if "calib" in node:
        return CameraSpec(
            calib=_file(path, "camera.calib", node["calib"]), block=str(node.get("block", "cam0"))
        )
    if "lens" in node:
        return CameraSpec(lens=_file(path, "camera.lens", node["lens"]))
    k = node["intrinsics"]
    if not (isinstance(k, list) and len(k) == 4):
        raise RecordingError(f"{path}: camera.intrinsics must be [fx, fy, cx, cy], got {k!r}")
    dist = node.get("distortion") or []
    if not isinstance(dist, list):
        raise RecordingError(f"{path}: camera.distortion must be a list, got {dist!r}")
    return CameraSpec(
        intrinsics=tuple(_number(path, "camera.intrinsics", x) for x in k),
        distortion_model=str(node.get("distortion_model", "none")),
        distortion=tuple(_number(path, "camera.distortion", x) for x in dist),
    )


_KEYS = (
    "frames",
    "frame_times",
    "gyro",
    "accelerometer",
    "camera",
    "T_cam_imu",
    "readout_s",
    "readout_direction",
    "timeshift_cam_imu",
)


def read_description(path: str | Path) -> Description:
    """Parse and check ``recording.yaml`` (module docstring); nothing is read but the file.

    Raises:
        InputNotFoundError: no such file.
        RecordingError: YAML errors, unknown keys, missing keys, a unit not documented, a value
            of the wrong type (each naming the file and the key).
    """
    path = Path(path).expanduser()
    doc = load_yaml(path, RecordingError)
    doc = _check_keys(
        path, "the description", doc, _KEYS, ("frames", "frame_times", "gyro", "camera")
    )
    if not isinstance(doc["frames"], str) or not doc["frames"]:
        raise RecordingError(f"{path}: frames must be a pattern, a glob or a video file name")
    ft = doc["frame_times"]
    ft_node = _check_keys(
        path,
        "frame_times",
        ft,
        ("file", "column", "unit", "row", "stamp", "delimiter", "skip_rows"),
    )
    times = _table(
        path,
        "frame_times",
        {k: v for k, v in ft_node.items() if k not in ("row", "stamp")},
        "column",
        TIME_UNITS,
        1,
    )
    gyro = _table(path, "gyro", doc["gyro"], "columns", GYRO_UNITS, 3)
    acc = None
    if doc.get("accelerometer") is not None:
        node = _check_keys(
            path,
            "accelerometer",
            doc["accelerometer"],
            (*_TABLE_KEYS, "columns", "unit", "time_column", "time_unit"),
        )
        node = {"time_column": gyro.time_column, "time_unit": gyro.time_unit, **node}
        acc = _table(path, "accelerometer", node, "columns", ACC_UNITS, 3, default_file=gyro.file)
    estimate = []
    T = doc.get("T_cam_imu")
    if T == ESTIMATE:
        estimate.append("T_cam_imu")
        T = None
    readout = doc.get("readout_s")
    if readout == ESTIMATE:
        estimate.append("readout")
        readout = None
    elif readout is not None:
        readout = _number(path, "readout_s", readout)
        if readout <= 0:
            raise RecordingError(f"{path}: readout_s must be > 0 seconds or estimate")
    shift = doc.get("timeshift_cam_imu")
    return Description(
        path=path,
        frames=doc["frames"],
        frame_times=times,
        frame_row=_choice(path, "frame_times.row", ft_node.get("row", "order"), _ROWS),
        stamp_row=_choice(path, "frame_times.stamp", ft_node.get("stamp", "first"), STAMP_ROWS),
        gyro=gyro,
        accelerometer=acc,
        camera=_camera(path, doc["camera"]),
        T_cam_imu=T,
        readout_s=readout,
        readout_direction=_choice(
            path,
            "readout_direction",
            doc.get("readout_direction", "top_to_bottom"),
            READOUT_DIRECTIONS,
        ),
        timeshift_cam_imu=None if shift is None else _number(path, "timeshift_cam_imu", shift),
        estimate=tuple(estimate),
    )
