"""Reader of the raw TUM rolling-shutter "dso" export (layout: ``docs/formats.md``).

``read_sequence(".../dataset-seqN")`` parses ``dso/camchain.yaml`` (with the project's one
camchain reader, :mod:`src.formats.kalibr`), ``dso/imu.txt``, ``dso/gt_imu.csv``,
``dso/cam0/times.txt`` and lists ``dso/cam{0,1}/images/<ns>.png`` into typed numpy arrays; its parts
(:func:`tumrs_camera`, :func:`list_images`, :func:`read_frame_list`) also read the export as a
recording to correct (``src.data.tumrs.recording``). Strict where the layout is confirmed, lenient
where the spec says unconfirmed: ``times.txt`` may have 2 or 3 columns, header/comment lines start
with ``#``, ``gt_imu.csv`` may have a non-``#`` header line, extra Kalibr keys are ignored.

Conventions
- All timestamps are int64 nanoseconds. A frame's file name ``<ns>`` is the time of cam1's first
  row; cam0 (global shutter) is exposed at that time; cam1 row ``r`` is read at
  ``ns * 1e-9 + r * row_delay_s`` (:func:`src.formats.sensor.row_time_s`).
- ``T_cam_imu`` maps IMU-frame points into the camera frame; ``T_cn_cnm1`` maps cam0 points into
  cam1. Mocap poses are ``T_world_imu`` (quaternion scalar first).
"""

from __future__ import annotations

import re
from dataclasses import dataclass, replace
from pathlib import Path

import numpy as np

from src.formats.kalibr import camera_from_camchain, read_camchain, rig_from_camchain
from src.formats.recording import RsCamera
from src.formats.sensor import TUM_READOUT_S, RigCalib, row_delay_from_readout
from src.formats.textio import RawFormatError, Table, read_table
from src.utils.errors import InputNotFoundError, UserError

__all__ = [
    "RawFormatError",
    "RawSequence",
    "find_sequences",
    "list_images",
    "read_frame_list",
    "read_rs_timing",
    "read_sequence",
    "read_times",
    "seq_id_of",
    "tumrs_camera",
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
        row_delay_s: seconds per raw cam1 row (:func:`tumrs_camera`).
        row_delay_source: where it came from (an override, a camchain key, the sensor's).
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
    row_delay_source: str = ""


def tumrs_camera(cam: RsCamera, row_delay_s: float | None = None) -> RsCamera:
    """The rolling-shutter ``cam1`` of a TUM-RS camchain with its row delay, by the one rule of
    ``src.prepare`` and ``src.correct``: ``row_delay_s`` when given (an override), else the
    camchain's ``line_delay`` / ``row_delay_s`` / ``readout_s``
    (:func:`src.formats.kalibr.camera_from_camchain`), else the TUM-RS sensor's readout over the
    raw rows (:data:`src.formats.sensor.TUM_READOUT_S`, kept at any raw size as the simulator
    does; the real dataset's camchain states none).

    Raises:
        RecordingError: an override that is not a number > 0.
    """
    if cam.row_delay_s is None:
        cam = replace(
            cam,
            row_delay_s=row_delay_from_readout(TUM_READOUT_S, cam.resolution[1]),
            row_delay_source=f"the TUM-RS sensor's readout ({TUM_READOUT_S * 1e3:.2f} ms)",
        )
    return cam.with_overrides(row_delay_s=row_delay_s)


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


def list_images(folder: Path, error: type[ValueError] = RawFormatError) -> dict[int, Path]:
    """The ``<ns>.png`` images of ``folder``, by their stamp.

    Raises:
        InputNotFoundError: no such folder.
        error: a PNG not named by an integer.
    """
    if not folder.is_dir():
        raise InputNotFoundError(f"{folder}: image folder not found")
    out: dict[int, Path] = {}
    for p in folder.iterdir():
        if p.suffix.lower() != ".png" or p.name.startswith("."):
            continue
        if not p.stem.isdigit():
            raise error(f"{p}: image name must be <integer ns>.png")
        out[int(p.stem)] = p
    return out


def _first(names, n: int = _MAX_LISTED) -> str:
    items = sorted(names)
    more = f" ... (+{len(items) - n} more)" if len(items) > n else ""
    return ", ".join(f"{x}.png" for x in items[:n]) + more


def read_frame_list(
    times_path: Path,
    images: dict[int, Path],
    what: str = "images",
    error: type[ValueError] = RawFormatError,
) -> tuple[np.ndarray, np.ndarray | None]:
    """The frames of a ``times.txt`` (:func:`read_times`) that lists exactly ``images``
    (:func:`list_images`): ``(frame_ns, exposure_ms or None)``.

    Raises:
        error: malformed lines, a seconds column that disagrees with the file name, frames
            listed without image or images not listed (the first few named; ``what`` says which
            images).
    """
    times, exposure = read_times(times_path, error)
    frame_ns = times.ns
    # the seconds column must agree with the file name (to float precision)
    bad = np.abs(times.values[:, 0] - frame_ns * 1e-9) > 1e-3
    if bad.any():
        i = int(np.argmax(bad))
        raise error(
            f"{times_path}:{times.lines[i]}: seconds {times.values[i, 0]!r} disagree with "
            f"file name {frame_ns[i]}"
        )
    listed = set(frame_ns.tolist())
    missing, extra = listed - images.keys(), images.keys() - listed
    if missing or extra:
        raise error(
            f"{times_path}: frames and {what} differ: listed without image: [{_first(missing)}]; "
            f"images not listed: [{_first(extra)}]"
        )
    return frame_ns, exposure


def seq_id_of(seq_dir: Path) -> int:
    """``N`` of a ``dataset-seqN`` folder name; ValueError naming the path otherwise."""
    m = _SEQ_RE.match(seq_dir.name)
    if m is None:
        raise UserError(f"{seq_dir}: folder name must be dataset-seq<N>")
    return int(m.group(1))


def read_rs_timing(path: str | Path) -> tuple[float, float | None]:
    """``(timeshift_cam_imu_s, row_delay_s or None)`` of the rolling-shutter camera of a Kalibr
    camchain: its ``cam1`` block (the TUM-RS rig's RS camera), or its only block (what
    ``python -m src.calibrate`` writes for one camera). A rig calibrated once from one of its
    recordings times the others with it (``src.prepare``'s ``timing_camchain``).

    Raises:
        RawFormatError: not a camchain, no such block, malformed values, or a bottom-to-top
            readout (the TUM-RS processing reads top to bottom).
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(
            f"{path}: timing camchain not found (python -m src.calibrate "
            "input=<raw>/dataset-seqN out_dir=<dir> writes <dir>/camchain-imucam.yaml)"
        )
    doc = read_camchain(path, RawFormatError)
    name = next(iter(doc)) if len(doc) == 1 else "cam1"
    cam = camera_from_camchain(path, doc, name, RawFormatError)
    if cam.readout_direction != "top_to_bottom":
        raise RawFormatError(
            f"{path}: {name} reads {cam.readout_direction}; the TUM-RS processing reads the "
            "rolling-shutter camera top to bottom"
        )
    return float(cam.timeshift_cam_imu_s), cam.row_delay_s


def read_sequence(
    seq_dir: str | Path,
    row_delay_s: float | None = None,
    timeshift_cam_imu_s: float | None = None,
) -> RawSequence:
    """Read one ``dataset-seqN`` folder (``dso/`` inside).

    Args:
        seq_dir: path of ``dataset-seqN``.
        row_delay_s: seconds per raw cam1 row, an override of the camchain's (None: the rule
            of :func:`tumrs_camera`, the same as ``src.correct``'s).
        timeshift_cam_imu_s: ``t_imu = t_cam + shift`` (s), an override of the camchain's
            ``cam1.timeshift_cam_imu`` (None: the camchain's).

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
    calib, cam1 = rig_from_camchain(dso / "camchain.yaml", RawFormatError)
    cam1 = tumrs_camera(cam1, row_delay_s)
    if timeshift_cam_imu_s is not None:
        shifted = replace(calib.cam1, timeshift_cam_imu=float(timeshift_cam_imu_s))
        calib = replace(calib, cam1=shifted)
    imgs0 = list_images(dso / "cam0" / "images")
    imgs1 = list_images(dso / "cam1" / "images")
    only0, only1 = imgs0.keys() - imgs1.keys(), imgs1.keys() - imgs0.keys()
    if only0 or only1:
        raise RawFormatError(
            f"{dso}: cam0/images and cam1/images names differ: "
            f"only in cam0: [{_first(only0)}]; only in cam1: [{_first(only1)}]"
        )
    frame_ns, exposure = read_frame_list(dso / "cam0" / "times.txt", imgs0)

    imu = read_table(dso / "imu.txt", 7)
    gt = read_table(dso / "gt_imu.csv", 8, delimiter=",")
    q = gt.values[:, 3:7]
    norm = np.linalg.norm(q, axis=1)
    if (np.abs(norm - 1.0) > 1e-3).any():
        i = int(np.argmax(np.abs(norm - 1.0) > 1e-3))
        raise RawFormatError(
            f"{dso / 'gt_imu.csv'}:{gt.lines[i]}: quaternion norm {norm[i]:.6f} is not 1"
        )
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
        row_delay_s=float(cam1.row_delay_s),
        row_delay_source=cam1.row_delay_source,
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
