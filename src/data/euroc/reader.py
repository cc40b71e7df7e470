"""Reader of EuRoC / ASL recordings with a Kalibr camchain.

```
<sequence>/mav0/cam0/data/<ns>.png       images; data.csv lists "<ns>,<ns>.png" per frame
<sequence>/mav0/cam0/data.csv            "#timestamp [ns],filename"
<sequence>/mav0/imu0/data.csv            "#timestamp [ns],w_x,w_y,w_z [rad/s],a_x,a_y,a_z [m/s^2]"
<sequence>/camchain-imucam.yaml          Kalibr: the camera block of the same name (cam0)
```

The camchain is ``calib=<file>`` or the one ``*camchain*.yaml`` in the sequence folder or in
``mav0/``. The camera's readout comes from the block's ``line_delay`` / ``row_delay_s`` /
``readout_s`` (``src.formats.kalibr``) or an override; the reader never guesses it. Frame
stamps are the first row's capture time unless the user says otherwise (``stamp_row``).
"""

from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from src.formats.kalibr import camera_from_camchain, read_camchain
from src.formats.recording import ImuSamples, Recording, RecordingError, split_root, truth_dir
from src.formats.textio import read_table
from src.formats.units import ACC_UNITS, GYRO_UNITS, unit_factor

__all__ = ["euroc_paths", "find_camchain", "read_euroc_imu", "read_euroc_recording"]

_MAX_LISTED = 5


def euroc_paths(path: str | Path) -> tuple[Path, Path]:
    """``(sequence folder, mav0 folder)`` of a sequence folder or of its ``mav0``."""
    return split_root(Path(path), "mav0", "EuRoC / ASL layout: <seq>/mav0/cam0/...")


def find_camchain(seq: Path, mav0: Path) -> Path:
    """The one ``*camchain*.yaml`` beside ``mav0`` or inside it."""
    found = sorted({p for d in (seq, mav0) for p in d.glob("*camchain*.yaml")})
    if len(found) == 1:
        return found[0]
    if not found:
        raise RecordingError(
            f"{seq}: no Kalibr camchain (*camchain*.yaml) in {seq} or {mav0}; give "
            "calib=<camchain-imucam.yaml>"
        )
    raise RecordingError(
        f"{seq}: several camchain files ({', '.join(p.name for p in found)}); choose one with "
        "calib=<file>"
    )


def _frames(csv: Path, data: Path) -> tuple[np.ndarray, list[Path]]:
    table = read_table(csv, 2, delimiter=",", ignore=(1,), error_cls=RecordingError)
    names: dict[int, str] = {}
    with csv.open("r", encoding="utf-8") as f:
        for lineno, raw in enumerate(f, start=1):
            names[lineno] = raw.strip().split(",")[-1].strip()
    files = [data / names[int(line)] for line in table.lines]
    missing = [(int(line), p.name) for line, p in zip(table.lines, files, strict=True)
               if not p.is_file()]  # fmt: skip
    if missing:
        shown = ", ".join(f"line {ln}: {name}" for ln, name in missing[:_MAX_LISTED])
        more = f" ... (+{len(missing) - _MAX_LISTED} more)" if len(missing) > _MAX_LISTED else ""
        raise RecordingError(
            f"{csv}: {len(missing)} listed images missing in {data}: {shown}{more}"
        )
    return table.ns, files


def _header_units(path: Path) -> tuple[float, float]:
    """The factors to rad/s and m/s^2 of the units the header of ``imu0/data.csv`` states in
    brackets (``w_RS_S_x [rad s^-1]``, ``[deg s^-1]``...; ``src.formats.units``); a column
    without a bracket takes EuRoC's unit (ns, rad/s, m/s^2).

    Raises:
        RecordingError: a unit not in ``src.formats.units``, two units among the gyro (or the
            accelerometer) columns, a time unit other than ns.
    """
    with path.open("r", encoding="utf-8", errors="replace") as f:
        head = f.readline().strip()
    if not head.startswith("#"):
        return 1.0, 1.0
    units = [m.group(1) if (m := re.search(r"\[([^\]]*)\]", c)) else None
             for c in head[1:].split(",")]  # fmt: skip
    units += [None] * (7 - len(units))
    if units[0] not in (None, "ns"):
        raise RecordingError(f"{path}:1: timestamp unit [{units[0]}]: EuRoC stamps are [ns]")
    out = []
    for cols, table, default in ((units[1:4], GYRO_UNITS, "rad/s"), (units[4:7], ACC_UNITS,
                                                                     "m/s^2")):  # fmt: skip
        where = f"{path}:1 (header)"
        factors = {unit_factor(table, u if u is not None else default, where) for u in cols}
        if len(factors) > 1:
            raise RecordingError(f"{where}: the columns of one sensor in different units {cols}")
        out.append(factors.pop())
    return out[0], out[1]


def read_euroc_imu(path: Path) -> ImuSamples:
    """``imu0/data.csv``: ``ns, wx, wy, wz, ax, ay, az`` in the units its header states (EuRoC's
    rad/s, m/s^2 when it states none; :func:`_header_units`), strictly increasing, finite;
    errors name the file and line."""
    gyro_scale, acc_scale = _header_units(path)
    table = read_table(path, 7, delimiter=",", error_cls=RecordingError)
    return ImuSamples(
        ns=table.ns,
        gyro=table.values[:, :3] * gyro_scale,
        acc=table.values[:, 3:] * acc_scale,
        source=path,
    )


def read_euroc_recording(
    path: str | Path, calib: str | Path | None = None, camera: str = "cam0", imu: str = "imu0"
) -> Recording:
    """Read one EuRoC / ASL sequence (see the module docstring).

    Args:
        path: the sequence folder (holding ``mav0``) or ``mav0`` itself.
        calib: the Kalibr camchain (default: :func:`find_camchain`).
        camera: the camera folder under ``mav0`` and the camchain block of the same name.
        imu: the IMU folder under ``mav0`` (absent: a recording without IMU).

    Raises:
        RecordingError: missing folders or files, malformed lines (file:line), listed images
            that do not exist.
    """
    seq, mav0 = euroc_paths(path)
    cam_dir = mav0 / camera
    if not cam_dir.is_dir():
        have = ", ".join(sorted(p.name for p in mav0.iterdir() if p.is_dir())) or "nothing"
        raise RecordingError(f"{cam_dir}: camera folder not found (mav0 holds: {have})")
    csv = cam_dir / "data.csv"
    if not csv.is_file():
        raise RecordingError(f"{csv}: frame list not found")
    frame_ns, images = _frames(csv, cam_dir / "data")
    calib_path = Path(calib).expanduser() if calib else find_camchain(seq, mav0)
    cam = camera_from_camchain(calib_path, read_camchain(calib_path), camera)
    imu_csv = mav0 / imu / "data.csv"
    samples = read_euroc_imu(imu_csv) if imu_csv.is_file() else None
    return Recording(
        root=seq,
        format="euroc",
        camera=cam,
        camera_name=camera,
        frame_ns=frame_ns,
        images=images,
        imu=samples,
        exposure_ms=None,
        stamp_row="first",
        frames_source=csv,
        truth=truth_dir(seq),
    )
