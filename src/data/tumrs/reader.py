"""Reader of the raw TUM rolling-shutter "dso" export (layout: ``docs/formats.md``).

``read_sequence(".../dataset-seqN")`` parses ``dso/camchain.yaml``, ``dso/imu.txt``,
``dso/gt_imu.csv``, ``dso/cam0/times.txt`` and lists ``dso/cam{0,1}/images/<ns>.png`` into typed
numpy arrays. Strict where the layout is confirmed, lenient where the spec says unconfirmed:
``times.txt`` may have 2 or 3 columns, header/comment lines start with ``#``, ``gt_imu.csv`` may
have a non-``#`` header line, extra Kalibr keys are ignored.

Conventions
- All timestamps are int64 nanoseconds. A frame's file name ``<ns>`` is the time of cam1's first
  row; cam0 (global shutter) is exposed at that time; cam1 row ``r`` is read at
  ``ns * 1e-9 + r * row_delay_s`` (:func:`src.formats.sensor.row_time_s`).
- ``T_cam_imu`` maps IMU-frame points into the camera frame; ``T_cn_cnm1`` maps cam0 points into
  cam1. Mocap poses are ``T_world_imu`` (quaternion scalar first).
"""

from __future__ import annotations

import re
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from src.formats.sensor import TUM_READOUT_S, CameraCalib, RigCalib, line_delay_s
from src.formats.textio import RawFormatError, Table, load_yaml, numeric_array, read_table
from src.utils.errors import InputNotFoundError, UserError

__all__ = [
    "RawFormatError",
    "RawSequence",
    "find_sequences",
    "parse_camchain",
    "read_sequence",
    "read_times",
    "seq_id_of",
]

_SEQ_RE = re.compile(r"^dataset-seq(\d+)$")
_MAX_LISTED = 5


@dataclass(frozen=True)
class RawSequence:
    """One parsed ``dataset-seqN`` (see the module docstring for conventions).

    Attributes:
        root: the ``dataset-seqN`` folder.
        seq_id: ``N``.
        calib: the rig calibration.
        frame_ns: ``(N,)`` int64 frame times (= file names, = cam1 first-row time).
        exposure_ms: ``(N,)`` float64, or ``None`` when ``times.txt`` has 2 columns.
        cam0_images, cam1_images: ``N`` paths each, in ``frame_ns`` order.
        imu_ns: ``(M,)`` int64 in the camera clock (``timeshift_cam_imu`` applied); gyro
            ``(M, 3)`` rad/s; acc ``(M, 3)`` m/s^2 (specific force), both in the IMU frame.
        mocap_ns: ``(K,)`` int64; mocap_t ``(K, 3)`` m; mocap_q_wxyz ``(K, 4)``: ``T_world_imu``.
        row_delay_s: seconds per raw cam1 row.
    """

    root: Path
    seq_id: int
    calib: RigCalib
    frame_ns: np.ndarray
    exposure_ms: np.ndarray | None
    cam0_images: list[Path]
    cam1_images: list[Path]
    imu_ns: np.ndarray
    gyro: np.ndarray
    acc: np.ndarray
    mocap_ns: np.ndarray
    mocap_t: np.ndarray
    mocap_q_wxyz: np.ndarray
    row_delay_s: float


def _matrix(path: Path, key: str, value, shape: tuple[int, ...]) -> np.ndarray:
    return numeric_array(path, key, value, shape, RawFormatError)


def _camera(path: Path, name: str, node) -> CameraCalib:
    if not isinstance(node, dict):
        raise RawFormatError(f"{path}: missing camera block {name!r}")
    for key in ("intrinsics", "distortion_coeffs", "resolution", "T_cam_imu"):
        if key not in node:
            raise RawFormatError(f"{path}: {name}.{key} is missing")
    model = node.get("camera_model", "pinhole")
    dist_model = node.get("distortion_model", "equidistant")
    if model != "pinhole":
        raise RawFormatError(f"{path}: {name}.camera_model must be 'pinhole', got {model!r}")
    if dist_model != "equidistant":
        raise RawFormatError(
            f"{path}: {name}.distortion_model must be 'equidistant', got {dist_model!r}"
        )
    res = node["resolution"]
    if (
        not isinstance(res, list)
        or len(res) != 2
        or not all(isinstance(r, int) and r > 0 for r in res)
    ):
        raise RawFormatError(f"{path}: {name}.resolution must be [W, H] positive ints, got {res!r}")
    T = _matrix(path, f"{name}.T_cam_imu", node["T_cam_imu"], (4, 4))
    if not np.allclose(T[3], [0, 0, 0, 1]):
        raise RawFormatError(f"{path}: {name}.T_cam_imu last row must be [0, 0, 0, 1]")
    shift = node.get("timeshift_cam_imu", 0.0)
    if isinstance(shift, bool) or not isinstance(shift, int | float) or not np.isfinite(shift):
        raise RawFormatError(f"{path}: {name}.timeshift_cam_imu must be seconds, got {shift!r}")
    return CameraCalib(
        intrinsics=_matrix(path, f"{name}.intrinsics", node["intrinsics"], (4,)),
        distortion=_matrix(path, f"{name}.distortion_coeffs", node["distortion_coeffs"], (4,)),
        resolution=(int(res[0]), int(res[1])),
        T_cam_imu=T,
        camera_model=model,
        distortion_model=dist_model,
        timeshift_cam_imu=float(shift),
    )


def parse_camchain(path: str | Path) -> RigCalib:
    """Parse a Kalibr ``camchain.yaml`` with ``cam0`` (GS) and ``cam1`` (RS, with ``T_cn_cnm1``).

    Raises:
        FileNotFoundError: no such file.
        RawFormatError: YAML syntax error (with its line) or a missing / malformed key.
    """
    path = Path(path)
    doc = load_yaml(path)
    if not isinstance(doc, dict):
        raise RawFormatError(f"{path}: expected a mapping with cam0 and cam1")
    cam0 = _camera(path, "cam0", doc.get("cam0"))
    cam1 = _camera(path, "cam1", doc.get("cam1"))
    if "T_cn_cnm1" not in doc["cam1"]:
        raise RawFormatError(f"{path}: cam1.T_cn_cnm1 is missing")
    return RigCalib(
        cam0=cam0,
        cam1=cam1,
        T_cn_cnm1=_matrix(path, "cam1.T_cn_cnm1", doc["cam1"]["T_cn_cnm1"], (4, 4)),
    )


def read_times(
    path: Path, error_cls: type[ValueError] = RawFormatError
) -> tuple[Table, np.ndarray | None]:
    """``times.txt`` with 3 columns (ns, s, exposure ms) or 2 (ns, s): the table and the
    exposures (None with 2 columns); a file that is neither gets the 3-column error."""
    try:
        table = read_table(path, 3, error_cls=error_cls)
        return table, table.values[:, 1].copy()
    except error_cls as e3:
        try:
            return read_table(path, 2, error_cls=error_cls), None
        except error_cls:
            raise e3 from None


def _list_images(folder: Path) -> dict[int, Path]:
    if not folder.is_dir():
        raise InputNotFoundError(f"{folder}: image folder not found")
    out: dict[int, Path] = {}
    for p in folder.iterdir():
        if p.suffix.lower() != ".png" or p.name.startswith("."):
            continue
        if not p.stem.isdigit():
            raise RawFormatError(f"{p}: image name must be <integer ns>.png")
        out[int(p.stem)] = p
    return out


def _first(names, n: int = _MAX_LISTED) -> str:
    items = sorted(names)
    more = f" ... (+{len(items) - n} more)" if len(items) > n else ""
    return ", ".join(f"{x}.png" for x in items[:n]) + more


def seq_id_of(seq_dir: Path) -> int:
    """``N`` of a ``dataset-seqN`` folder name; ValueError naming the path otherwise."""
    m = _SEQ_RE.match(seq_dir.name)
    if m is None:
        raise UserError(f"{seq_dir}: folder name must be dataset-seq<N>")
    return int(m.group(1))


def read_sequence(seq_dir: str | Path, row_delay_s: float | None = None) -> RawSequence:
    """Read one ``dataset-seqN`` folder (``dso/`` inside).

    Args:
        seq_dir: path of ``dataset-seqN``.
        row_delay_s: seconds per raw cam1 row; default
            :func:`src.formats.sensor.line_delay_s` of the TUM sensor's readout over the raw
            rows (the real sensor's readout kept at any raw size, as the simulator does).

    Raises:
        FileNotFoundError: a missing folder or file (named).
        RawFormatError: malformed content, with file and line; cam0/cam1 image names that differ
            or do not match ``times.txt`` (the first few listed).
    """
    root = Path(seq_dir)
    seq_id = seq_id_of(root)
    dso = root / "dso"
    if not dso.is_dir():
        raise InputNotFoundError(f"{dso}: folder not found")
    calib = parse_camchain(dso / "camchain.yaml")

    times_path = dso / "cam0" / "times.txt"
    times, exposure = read_times(times_path)
    frame_ns = times.ns
    # the seconds column must agree with the file name (to float precision)
    bad = np.abs(times.values[:, 0] - frame_ns * 1e-9) > 1e-3
    if bad.any():
        i = int(np.argmax(bad))
        raise RawFormatError(
            f"{times_path}:{times.lines[i]}: seconds {times.values[i, 0]!r} disagree with "
            f"file name {frame_ns[i]}"
        )

    imgs0 = _list_images(dso / "cam0" / "images")
    imgs1 = _list_images(dso / "cam1" / "images")
    only0, only1 = imgs0.keys() - imgs1.keys(), imgs1.keys() - imgs0.keys()
    if only0 or only1:
        raise RawFormatError(
            f"{dso}: cam0/images and cam1/images names differ: "
            f"only in cam0: [{_first(only0)}]; only in cam1: [{_first(only1)}]"
        )
    listed = set(frame_ns.tolist())
    missing, extra = listed - imgs0.keys(), imgs0.keys() - listed
    if missing or extra:
        raise RawFormatError(
            f"{times_path}: frames and images differ: listed without image: [{_first(missing)}]; "
            f"images not listed: [{_first(extra)}]"
        )

    imu = read_table(dso / "imu.txt", 7)
    gt = read_table(dso / "gt_imu.csv", 8, delimiter=",")
    q = gt.values[:, 3:7]
    norm = np.linalg.norm(q, axis=1)
    if (np.abs(norm - 1.0) > 1e-3).any():
        i = int(np.argmax(np.abs(norm - 1.0) > 1e-3))
        raise RawFormatError(
            f"{dso / 'gt_imu.csv'}:{gt.lines[i]}: quaternion norm {norm[i]:.6f} is not 1"
        )
    if row_delay_s is None:
        row_delay_s = line_delay_s(TUM_READOUT_S, calib.cam1.resolution[1])
    if not row_delay_s > 0:
        raise UserError(f"row_delay_s must be > 0, got {row_delay_s}")
    return RawSequence(
        root=root,
        seq_id=seq_id,
        calib=calib,
        frame_ns=frame_ns,
        exposure_ms=exposure,
        cam0_images=[imgs0[int(t)] for t in frame_ns],
        cam1_images=[imgs1[int(t)] for t in frame_ns],
        imu_ns=imu.ns - np.int64(round(calib.cam1.timeshift_cam_imu * 1e9)),
        gyro=imu.values[:, 0:3].copy(),
        acc=imu.values[:, 3:6].copy(),
        mocap_ns=gt.ns,
        mocap_t=gt.values[:, 0:3].copy(),
        mocap_q_wxyz=q.copy(),
        row_delay_s=float(row_delay_s),
    )


def find_sequences(raw_dir: str | Path) -> dict[int, Path]:
    """Every ``dataset-seq<N>`` folder directly under ``raw_dir``, keyed by ``N`` (sorted).

    Raises:
        FileNotFoundError: ``raw_dir`` is not a folder.
    """
    raw_dir = Path(raw_dir)
    if not raw_dir.is_dir():
        raise InputNotFoundError(f"{raw_dir}: folder not found")
    found = {}
    for p in raw_dir.iterdir():
        m = _SEQ_RE.match(p.name)
        if m and p.is_dir():
            found[int(m.group(1))] = p
    return dict(sorted(found.items()))
