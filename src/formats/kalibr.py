"""Kalibr camchain YAML (``camchain.yaml``, ``camchain-imucam.yaml``): the project's one reader
and one writer of it, for every layout that carries one (the TUM-RS ``dso/`` export read by
``src.prepare`` and ``src.correct``, EuRoC / ASL, ``src.correct``'s ``camera.yaml``, the simulator).

A camera block ``camN:`` holds ``camera_model`` (``pinhole``), ``intrinsics`` ``[fu, fv, pu, pv]``,
``distortion_model`` (``radtan`` ``[k1, k2, r1, r2]`` or ``equidistant`` ``[k1, k2, k3, k4]``),
``distortion_coeffs``, ``resolution`` ``[W, H]``, ``T_cam_imu`` (4x4, IMU points into the camera)
and ``timeshift_cam_imu`` (s, ``t_imu = t_cam + shift``); a stereo rig's second camera has
``T_cn_cnm1`` (4x4, the previous camera's points into this one). The rolling-shutter readout is
one of ``line_delay`` (s between two rows, as Kalibr's rolling-shutter calibration reports it),
``row_delay_s`` (the same) or ``readout_s`` (s for the whole image: ``line_delay * (H - 1)``,
:func:`src.formats.sensor.row_delay_from_readout`).
``readout_direction`` (``top_to_bottom``, the default when absent, or ``bottom_to_top``) says
which row is read first; it is this project's key (Kalibr has none) and is written only for a
bottom-to-top camera, so other camchains stay as Kalibr writes them.

One set of rules for every caller (:func:`camera_from_camchain`): ``resolution`` is two integers
> 1 (``true`` is no integer), ``T_cam_imu`` and ``T_cn_cnm1`` are rigid (orthonormal rotation,
last row ``[0, 0, 0, 1]``), ``timeshift_cam_imu`` and the readout are numbers of seconds (not
booleans), at most one readout key. :func:`rig_from_camchain` adds what the stereo processing
needs (both cameras equidistant with ``T_cam_imu``, ``cam1.T_cn_cnm1``).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from src.formats.recording import RecordingError, RsCamera, camera_from_calib, check_camera_model
from src.formats.sensor import READOUT_DIRECTIONS, CameraCalib, RigCalib, row_delay_from_readout
from src.formats.textio import load_yaml, numeric_array, rigid_transform

__all__ = [
    "READOUT_KEYS",
    "camchain_block",
    "camchain_block_of_topic",
    "camera_from_camchain",
    "kalibr_camchain_text",
    "read_camchain",
    "rig_camchain_text",
    "rig_from_camchain",
]

READOUT_KEYS = ("line_delay", "row_delay_s", "readout_s")
_Error = type[ValueError]


def read_camchain(path: str | Path, error: _Error = RecordingError) -> dict[str, Any]:
    """The camchain's mapping (camera name -> block).

    Raises:
        InputNotFoundError: no such file.
        error: YAML syntax error (with its line), not a mapping.
    """
    path = Path(path)
    doc = load_yaml(path, error)
    if not isinstance(doc, dict) or not doc:
        raise error(f"{path}: not a Kalibr camchain (expected a mapping cam0: ..., cam1: ...)")
    return doc


def _seconds(path: Path, key: str, value: Any, positive: bool, error: _Error) -> float:
    ok = isinstance(value, int | float) and not isinstance(value, bool)
    out = float(value) if ok else float("nan")
    if not ok or not np.isfinite(out) or (positive and out <= 0):
        raise error(
            f"{path}: {key} must be a finite number of seconds{' > 0' if positive else ''}, "
            f"got {value!r}"
        )
    return out


def camera_from_camchain(
    path: str | Path,
    doc: Mapping[str, Any],
    name: str,
    error: _Error = RecordingError,
) -> RsCamera:
    """The ``RsCamera`` of block ``name`` of a camchain ``doc`` read from ``path``; its row delay
    is None when the block has none of :data:`READOUT_KEYS` (the caller may know the sensor's).

    Raises:
        error: a missing block or key, a malformed value, a camera model OpenCV cannot
            undistort, two readout keys at once (see the module docstring for the rules).
    """
    path = Path(path)
    node = doc.get(name)
    if not isinstance(node, dict):
        have = ", ".join(str(k) for k in doc) or "none"
        raise error(f"{path}: no camera block {name!r} (blocks: {have})")
    for key in ("intrinsics", "resolution"):
        if key not in node:
            raise error(f"{path}: {name}.{key} is missing")
    model = node.get("camera_model", "pinhole")
    if model != "pinhole":
        raise error(
            f"{path}: {name}.camera_model {model!r} is not supported; OpenCV undistorts Kalibr's "
            "pinhole camera with radtan or equidistant distortion"
        )
    dist_model = str(node.get("distortion_model", "none"))
    coeffs = node.get("distortion_coeffs") or []
    try:
        coeffs = np.asarray(coeffs, dtype=np.float64).reshape(-1)
    except (TypeError, ValueError):
        raise error(f"{path}: {name}.distortion_coeffs is not numeric: {coeffs!r}") from None
    try:
        check_camera_model(path, name, dist_model, coeffs)
    except RecordingError as err:
        raise error(str(err)) from None
    if not np.isfinite(coeffs).all():
        raise error(f"{path}: {name}.distortion_coeffs has non-finite values")
    res = node["resolution"]
    if not (
        isinstance(res, list)
        and len(res) == 2
        and all(isinstance(r, int) and not isinstance(r, bool) and r > 1 for r in res)
    ):
        raise error(f"{path}: {name}.resolution must be [W, H] integers > 1, got {res!r}")
    k = numeric_array(path, f"{name}.intrinsics", node["intrinsics"], (4,), error)
    if k[0] <= 0 or k[1] <= 0:
        raise error(f"{path}: {name}.intrinsics fu, fv must be > 0, got {k.tolist()}")
    T = None
    if "T_cam_imu" in node:
        T = rigid_transform(path, f"{name}.T_cam_imu", node["T_cam_imu"], error)
    shift = node.get("timeshift_cam_imu", 0.0)
    shift = _seconds(path, f"{name}.timeshift_cam_imu", shift, False, error)
    given = [key for key in READOUT_KEYS if key in node]
    if len(given) > 1:
        raise error(f"{path}: {name} gives {given}; give one readout key only")
    row_delay, source = None, ""
    if given:
        key = given[0]
        value = _seconds(path, f"{name}.{key}", node[key], True, error)
        row_delay = row_delay_from_readout(value, res[1]) if key == "readout_s" else value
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


def _calib(path: Path, name: str, cam: RsCamera, error: _Error) -> CameraCalib:
    """``cam`` as the stereo processing's equidistant ``CameraCalib`` (it needs ``T_cam_imu``)."""
    if cam.distortion_model != "equidistant":
        raise error(
            f"{path}: {name}.distortion_model must be 'equidistant' (the stereo rectification's "
            f"fisheye model), got {cam.distortion_model!r}"
        )
    if cam.T_cam_imu is None:
        raise error(f"{path}: {name}.T_cam_imu is missing")
    return CameraCalib(
        intrinsics=cam.intrinsics,
        distortion=cam.distortion,
        resolution=cam.resolution,
        T_cam_imu=cam.T_cam_imu,
        timeshift_cam_imu=cam.timeshift_cam_imu_s,
    )


def rig_from_camchain(
    path: str | Path, error: _Error = RecordingError
) -> tuple[RigCalib, RsCamera]:
    """The stereo rig of a camchain with ``cam0`` (global shutter) and ``cam1`` (rolling shutter,
    with ``T_cn_cnm1``), and ``cam1`` as an ``RsCamera`` (its row delay None when the file states
    none: :func:`src.data.tumrs.reader.tumrs_camera` adds the TUM-RS sensor's).

    Raises:
        InputNotFoundError: no such file.
        error: as :func:`camera_from_camchain`; a camera that is not equidistant or has no
            ``T_cam_imu``; ``cam1.T_cn_cnm1`` missing or not rigid.
    """
    path = Path(path)
    doc = read_camchain(path, error)
    cams = {n: camera_from_camchain(path, doc, n, error) for n in ("cam0", "cam1")}
    calibs = {n: _calib(path, n, cam, error) for n, cam in cams.items()}
    if "T_cn_cnm1" not in doc["cam1"]:
        raise error(f"{path}: cam1.T_cn_cnm1 is missing")
    T_cn_cnm1 = rigid_transform(path, "cam1.T_cn_cnm1", doc["cam1"]["T_cn_cnm1"], error)
    return RigCalib(**calibs, T_cn_cnm1=T_cn_cnm1), cams["cam1"]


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


def camchain_block_of_topic(path: Path, doc: Mapping[str, Any], topic: str) -> str:
    """The name of the block of camchain ``doc`` (read from ``path``) whose ``rostopic`` is
    ``topic`` (Kalibr names the blocks ``cam0``, ``cam1``... and states each one's topic).

    Raises:
        RecordingError: no block, or several, has that ``rostopic`` (the blocks' topics listed).
    """
    found = [k for k, v in doc.items() if isinstance(v, dict) and v.get("rostopic") == topic]
    if len(found) == 1:
        return str(found[0])
    have = ", ".join(f"{k}: {v.get('rostopic') if isinstance(v, dict) else None}"
                     for k, v in doc.items())  # fmt: skip
    what = "no block" if not found else f"{len(found)} blocks ({found})"
    raise RecordingError(
        f"{path}: {what} with rostopic {topic} (blocks: {have}); give image_topic=<the topic the "
        "camchain calibrates> or calib=<the camchain of this topic>"
    )


def kalibr_camchain_text(blocks: Mapping[str, Mapping[str, Any]]) -> str:
    """A camchain YAML of the named blocks (:func:`camchain_block`), full float precision."""
    return yaml.safe_dump(
        {k: dict(v) for k, v in blocks.items()}, default_flow_style=None, sort_keys=False, width=200
    )


def rig_camchain_text(
    rig: RigCalib, row_delay_s: float | None, timeshift_cam_imu: float = 0.0
) -> str:
    """The camchain of a stereo rig (the TUM-RS ``dso/camchain.yaml``): ``cam0`` and ``cam1``
    (with ``T_cn_cnm1`` and, when known, its ``line_delay``), both stating ``timeshift_cam_imu``
    (s, ``t_imu = t_cam + shift``); :func:`rig_from_camchain` reads it back exactly."""
    blocks = {}
    for i, name in enumerate(("cam0", "cam1")):
        calib = getattr(rig, name)
        camera = camera_from_calib(calib, row_delay_s if name == "cam1" else None, Path(), "")
        camera = replace(camera, timeshift_cam_imu_s=float(timeshift_cam_imu))
        node = camchain_block(camera, f"/{name}/image_raw")
        node["cam_overlaps"] = [1 - i]
        if name == "cam1":
            node["T_cn_cnm1"] = np.asarray(rig.T_cn_cnm1, dtype=np.float64).tolist()
        blocks[name] = node
    return kalibr_camchain_text(blocks)
