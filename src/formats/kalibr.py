"""Kalibr camchain YAML (``camchain-imucam.yaml``): one camera block read into an ``RsCamera``,
and written back.

A camera block ``camN:`` holds ``camera_model`` (``pinhole``), ``intrinsics`` ``[fu, fv, pu, pv]``,
``distortion_model`` (``radtan`` ``[k1, k2, r1, r2]`` or ``equidistant`` ``[k1, k2, k3, k4]``),
``distortion_coeffs``, ``resolution`` ``[W, H]``, ``T_cam_imu`` (4x4, IMU points into the camera)
and ``timeshift_cam_imu`` (s, ``t_imu = t_cam + shift``). The rolling-shutter readout is one of
``line_delay`` (s between two rows, as Kalibr's rolling-shutter calibration reports it),
``row_delay_s`` (the same) or ``readout_s`` (s for the whole image: ``line_delay * (H - 1)``).
``readout_direction`` (``top_to_bottom``, the default when absent, or ``bottom_to_top``) says
which row is read first; it is this project's key (Kalibr has none) and is written only for a
bottom-to-top camera, so other camchains stay as Kalibr writes them.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from src.formats.recording import RecordingError, RsCamera, check_camera_model
from src.formats.sensor import READOUT_DIRECTIONS, line_delay_s
from src.formats.textio import load_yaml, numeric_array

__all__ = [
    "READOUT_KEYS",
    "camchain_block",
    "camera_from_camchain",
    "kalibr_camchain_text",
    "read_camchain",
]

READOUT_KEYS = ("line_delay", "row_delay_s", "readout_s")


def read_camchain(path: str | Path) -> dict[str, Any]:
    """The camchain's mapping (camera name -> block).

    Raises:
        RecordingError: missing file, YAML syntax error (with its line), not a mapping.
    """
    path = Path(path)
    if not path.is_file():
        raise RecordingError(f"{path}: calibration file not found")
    doc = load_yaml(path, RecordingError)
    if not isinstance(doc, dict) or not doc:
        raise RecordingError(f"{path}: expected a Kalibr camchain (a mapping cam0: ..., cam1: ...)")
    return doc


def _array(path: Path, key: str, value: Any, shape: tuple[int, ...]) -> np.ndarray:
    return numeric_array(path, key, value, shape, RecordingError)


def _seconds(path: Path, key: str, value: Any, positive: bool) -> float:
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise RecordingError(f"{path}: {key} must be a number of seconds, got {value!r}") from None
    if not np.isfinite(out) or (positive and out <= 0):
        raise RecordingError(f"{path}: {key} must be a finite number{' > 0' if positive else ''}")
    return out


def camera_from_camchain(
    path: str | Path,
    doc: Mapping[str, Any],
    name: str,
) -> RsCamera:
    """The ``RsCamera`` of block ``name`` of a camchain ``doc`` read from ``path``; its row delay
    is None when the block has none of :data:`READOUT_KEYS` (the caller may know the sensor's).

    Raises:
        RecordingError: a missing block or key, a malformed value, a camera model OpenCV cannot
            undistort, two readout keys at once.
    """
    path = Path(path)
    node = doc.get(name)
    if not isinstance(node, dict):
        have = ", ".join(str(k) for k in doc) or "none"
        raise RecordingError(f"{path}: no camera block {name!r} (blocks: {have})")
    for key in ("intrinsics", "resolution"):
        if key not in node:
            raise RecordingError(f"{path}: {name}.{key} is missing")
    model = node.get("camera_model", "pinhole")
    if model != "pinhole":
        raise RecordingError(
            f"{path}: {name}.camera_model {model!r} is not supported; OpenCV undistorts Kalibr's "
            "pinhole camera with radtan or equidistant distortion"
        )
    dist_model = str(node.get("distortion_model", "none"))
    coeffs = np.asarray(node.get("distortion_coeffs") or [], dtype=np.float64).reshape(-1)
    check_camera_model(path, name, dist_model, coeffs)
    if not np.isfinite(coeffs).all():
        raise RecordingError(f"{path}: {name}.distortion_coeffs has non-finite values")
    res = node["resolution"]
    if not (
        isinstance(res, list) and len(res) == 2 and all(isinstance(r, int) and r > 1 for r in res)
    ):
        raise RecordingError(f"{path}: {name}.resolution must be [W, H] ints > 1, got {res!r}")
    k = _array(path, f"{name}.intrinsics", node["intrinsics"], (4,))
    if k[0] <= 0 or k[1] <= 0:
        raise RecordingError(f"{path}: {name}.intrinsics fu, fv must be > 0, got {k.tolist()}")
    T = None
    if "T_cam_imu" in node:
        T = _array(path, f"{name}.T_cam_imu", node["T_cam_imu"], (4, 4))
        if not np.allclose(T[3], [0, 0, 0, 1]) or not np.allclose(
            T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6
        ):
            raise RecordingError(
                f"{path}: {name}.T_cam_imu must be a rigid transform (orthonormal rotation, last "
                "row [0, 0, 0, 1])"
            )
    shift = _seconds(path, f"{name}.timeshift_cam_imu", node.get("timeshift_cam_imu", 0.0), False)
    given = [key for key in READOUT_KEYS if key in node]
    if len(given) > 1:
        raise RecordingError(f"{path}: {name} gives {given}; give one readout key only")
    row_delay, source = None, ""
    if given:
        key = given[0]
        value = _seconds(path, f"{name}.{key}", node[key], True)
        row_delay = line_delay_s(value, res[1]) if key == "readout_s" else value
        source = f"{name}.{key} in {path.name}"
    direction = node.get("readout_direction", "top_to_bottom")
    if direction not in READOUT_DIRECTIONS:
        raise RecordingError(
            f"{path}: {name}.readout_direction must be one of {list(READOUT_DIRECTIONS)}, got "
            f"{direction!r}"
        )
    return RsCamera(
        intrinsics=k,
        distortion_model=dist_model,
        distortion=coeffs,
        resolution=(int(res[0]), int(res[1])),
        T_cam_imu=T,
        timeshift_cam_imu_s=shift,
        row_delay_s=row_delay,
        source=path,
        row_delay_source=source,
        readout_direction=str(direction),
    )


def camchain_block(camera: RsCamera, rostopic: str = "/cam0/image_raw") -> dict[str, Any]:
    """The Kalibr block of ``camera`` (``line_delay`` written when the row delay is known; a
    global-shutter camera has ``row_delay_s=None``)."""
    node: dict[str, Any] = {
        "camera_model": "pinhole",
        "intrinsics": [float(x) for x in camera.intrinsics],
        "distortion_model": camera.distortion_model,
        "distortion_coeffs": [float(x) for x in camera.distortion],
        "resolution": [int(camera.resolution[0]), int(camera.resolution[1])],
    }
    if camera.T_cam_imu is not None:
        node["T_cam_imu"] = np.asarray(camera.T_cam_imu, dtype=np.float64).tolist()
    node["timeshift_cam_imu"] = float(camera.timeshift_cam_imu_s)
    if camera.row_delay_s is not None:
        node["line_delay"] = float(camera.row_delay_s)
    if camera.readout_direction != "top_to_bottom":
        node["readout_direction"] = camera.readout_direction
    node["rostopic"] = rostopic
    return node


def kalibr_camchain_text(blocks: Mapping[str, Mapping[str, Any]]) -> str:
    """A camchain YAML of the named blocks (:func:`camchain_block`), full float precision."""
    return yaml.safe_dump(
        {k: dict(v) for k, v in blocks.items()}, default_flow_style=None, sort_keys=False, width=200
    )
