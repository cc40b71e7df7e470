"""A video file read as a recording to correct: an MP4 / MOV with the gyroscope embedded in its
metadata (``format=video``: GoPro GPMF through telemetry-parser), or any video with a Gyroflow
``.gcsv`` log (``format=gcsv``: ``<video stem>.gcsv`` beside it, or ``gyro_log=<file>``).

- **Frames**: PyAV (``src.data.video.frames``), each stamped with its presentation time (ns,
  the video's clock); gaps in the presentation times (dropped frames) are kept as they are and
  reported (``Recording.info["frame_gaps"]``).
- **IMU**: telemetry-parser's samples (``src.data.video.telemetry``) on the same clock, in the
  camera's normalised axes; ``T_cam_imu`` is the rotation of the camera model's orientation
  (``src.formats.imu_orientation``; a model not in that table needs ``imu_orientation=``), no
  lever arm. The camera-IMU time offset is unknown and taken as 0 unless ``timeshift_cam_imu=``
  says otherwise (the log says so).
- **Timing**: a frame's presentation time is taken as the start of its first row's exposure
  when the file lists exposures (GoPro SHUT: ``stamp_row=exposure_start``, each row timed at the
  middle of its exposure), else as its first row's capture (``first``). The readout is the
  file's (GoPro SROT, a gcsv's ``frame_readout_time``), else the lens profile's
  ``frame_readout_time`` (of the mode the profile was calibrated in: said loudly), else unknown
  (``src.data.recording.open_recording`` then asks for it). A readout direction other than top
  to bottom is refused.
- **Lens**: ``lens=<Gyroflow lens profile>`` (``src.formats.lens_profile``) scaled to the video's
  size, or ``calib=<Kalibr camchain>`` (block ``camera``, its resolution the video's).
- **Stabilised video**: a file recorded with in-camera stabilisation (GoPro ``EISE=Y``, ``EISA``
  other than ``N``) has already been warped: refused unless ``allow_stabilized=true``.
"""

from __future__ import annotations

import logging
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from src.data.rectify import scale_intrinsics
from src.data.video.frames import VideoFrames, frame_gaps, index_video
from src.data.video.telemetry import Telemetry, read_telemetry
from src.formats.gcsv import read_gcsv_header
from src.formats.imu_orientation import (
    CAMERA_IMU_ORIENTATIONS,
    GYROFLOW_AXES,
    orientation_matrix,
)
from src.formats.kalibr import camera_from_camchain, read_camchain
from src.formats.lens_profile import LensProfile, check_aspect, read_lens_profile
from src.formats.recording import ImuSamples, Recording, RecordingError, RsCamera, truth_dir
from src.formats.sensor import row_delay_from_readout
from src.formats.video import find_gyro_log

log = logging.getLogger(__name__)

__all__ = [
    "camera_orientation",
    "check_stabilization",
    "lens_or_camchain_camera",
    "read_video_recording",
    "stabilized",
]

_NOT_STABILIZED = ("N", "NA", "N/A", "OFF", "")


def check_stabilization(tel: Telemetry, allow: bool, gcsv: bool = False) -> Any:
    """Refuse a video the camera stabilised (:func:`stabilized`) unless ``allow``; returns the
    flags found (or a note that the file states none), for ``Recording.info``.

    Raises:
        RecordingError: stabilised and not ``allow``.
    """
    why = stabilized(tel)
    if why is not None:
        if not allow:
            raise RecordingError(
                f"{tel.path}: recorded with in-camera stabilisation ({why}): the frames are "
                "already warped, so the gyroscope no longer describes them; record with "
                "stabilisation off, or give allow_stabilized=true to correct it anyway"
            )
        log.warning(f"{tel.path}: stabilised in the camera ({why}); corrected anyway "
                    "(allow_stabilized=true): expect a wrong correction")  # fmt: skip
    elif not tel.stabilization and not gcsv:
        log.warning(
            f"{tel.path}: the file does not say whether the camera stabilised it; a "
            "stabilised video cannot be corrected with its gyroscope"
        )
    return dict(tel.stabilization) or "not stated by the file"


def stabilized(tel: Telemetry) -> str | None:
    """What says the video was stabilised in the camera, or None."""
    eise = tel.stabilization.get("EISE")
    if eise is not None and eise.upper() == "Y":
        return "EISE=Y"
    eisa = tel.stabilization.get("EISA")
    if eisa is not None and eisa.upper() not in _NOT_STABILIZED:
        return f"EISA={eisa}"
    return None


def model_name(tel: Telemetry) -> str:
    """The camera's maker and model, the maker once (telemetry-parser's model may repeat it:
    ``GoPro`` + ``GoPro Max``)."""
    model = str(tel.model or "")
    return (model if model.startswith(str(tel.camera)) else f"{tel.camera} {model}").strip()


def camera_orientation(tel: Telemetry, gcsv: bool, override: str | None) -> tuple[np.ndarray, str]:
    """``(R, where it came from)`` with ``camera = R @ imu`` for the samples of ``tel``: the
    override, Gyroflow's axes for a ``.gcsv``, else the camera model's row of the axis table.

    Raises:
        RecordingError: a model not in the table and no override (the message names it).
    """
    if override:
        return orientation_matrix(override), f"imu_orientation={override}"
    if gcsv:
        return orientation_matrix(GYROFLOW_AXES), (
            f"Gyroflow's axes ({GYROFLOW_AXES}) after the log's own orientation"
        )
    key = (tel.camera, tel.model)
    if key not in CAMERA_IMU_ORIENTATIONS:
        known = ", ".join(f"{c} {m}" for c, m in CAMERA_IMU_ORIENTATIONS)
        raise RecordingError(
            f"{tel.path}: the IMU axes of a {model_name(tel)} are not known to this "
            f"project (measured: {known}); give imu_orientation=<3 letters> (e.g. YxZ: camera "
            "x = +Y, y = -X, z = +Z of telemetry-parser's axes; docs/formats.md)"
        )
    spec = CAMERA_IMU_ORIENTATIONS[key]
    return orientation_matrix(spec), f"the {model_name(tel)} row of the axis table ({spec})"


def lens_or_camchain_camera(
    path: Path,
    size: tuple[int, int],
    lens: str | Path | None,
    calib: str | Path | None,
    camera: str,
) -> tuple[RsCamera, Any]:
    """The RS camera at the video's size, and the lens profile (or None). With both ``lens`` and
    ``calib`` (src.calibrate's camchain of a video calibrated with that profile), the camchain
    gives the camera and its timing, and must hold the profile's lens.

    Raises:
        RecordingError: neither given, a camchain of another size, a camchain whose lens is not
            the profile's.
    """
    if not lens and not calib:
        raise RecordingError(
            f"{path}: a video has no lens calibration; give lens=<Gyroflow lens profile JSON> "
            "(github.com/gyroflow/lens_profiles) or calib=<Kalibr camchain>"
        )
    profile, cam = None, None
    if lens:
        profile = read_lens_profile(lens)
        check_aspect(profile, size, path)
        cam = RsCamera(
            intrinsics=scale_intrinsics(profile.intrinsics, profile.size, size),
            distortion_model=profile.distortion_model,
            distortion=profile.distortion,
            resolution=(int(size[0]), int(size[1])),
            T_cam_imu=None,
            timeshift_cam_imu_s=0.0,
            row_delay_s=None,
            source=profile.path,
            row_delay_source="",
        )
    if not calib:
        return cam, profile
    cpath = Path(calib).expanduser()
    chain = camera_from_camchain(cpath, read_camchain(cpath), camera)
    if tuple(chain.resolution) != tuple(size):
        raise RecordingError(
            f"{cpath}: {camera}.resolution {list(chain.resolution)} is not the video's "
            f"{size[0]}x{size[1]} ({path})"
        )
    if cam is not None and not (
        chain.distortion_model == cam.distortion_model
        and np.allclose(chain.intrinsics, cam.intrinsics, rtol=1e-9, atol=1e-9)
        and np.allclose(chain.distortion, cam.distortion, rtol=1e-9, atol=1e-12)
    ):
        raise RecordingError(
            f"calib={cpath} and lens={profile.path} describe different lenses ({camera}.intrinsics "
            f"{np.round(chain.intrinsics, 3).tolist()}, the profile's at {size[0]}x{size[1]} "
            f"{np.round(cam.intrinsics, 3).tolist()}); give one of them"
        )
    return chain, profile


def _imu_axes(
    path: Path,
    cam: RsCamera,
    tel: Telemetry,
    gcsv: bool,
    camera: str,
    lens: str | Path | None,
    imu_orientation: str | None,
    info: dict[str, Any],
) -> tuple[np.ndarray | None, str, tuple[str, ...]]:
    """``(T_cam_imu, where it comes from, what is left to estimate)``: the camchain's (unless
    ``imu_orientation`` is given), else the rotation of ``imu_orientation`` or of the camera
    model's axis table; a model outside the table leaves it to ``src.calibrate``
    (``info["estimate_refusal"]`` says how)."""
    estimate: tuple[str, ...] = ()
    if cam.T_cam_imu is not None and not imu_orientation:
        T = np.asarray(cam.T_cam_imu, dtype=np.float64)
        orient_source = f"{camera}.T_cam_imu in {cam.source.name}"
    else:
        try:
            R, orient_source = camera_orientation(tel, gcsv, imu_orientation)
            T = np.eye(4)
            T[:3, :3] = R
        except RecordingError as err:  # a model outside the axis table: left to src.calibrate
            T, orient_source, estimate = (
                None,
                "unknown (python -m src.calibrate estimates it)",
                ("T_cam_imu",),
            )
            lens_arg = f" lens={lens}" if lens else ""
            info["estimate_refusal"] = (
                f"{str(err).split('; give ')[0]}: python -m src.calibrate input={path}{lens_arg} "
                "out_dir=<dir> estimates them and prints the imu_orientation=<3 letters> to give "
                "(or give calib=<dir>/camchain-imucam.yaml, or timing=estimate)"
            )
    return T, orient_source, estimate


def _readout(
    path: Path, cam: RsCamera, tel: Telemetry, profile: LensProfile | None, gcsv: bool, h: int
) -> tuple[float | None, str | None]:
    """``(row_delay_s, its source)``: the camchain's or the overrides', else the file's readout
    (``frame_readout_time`` of a ``.gcsv``, GoPro ``SROT``), else the lens profile's (warned: it
    was measured in the profile's mode), else None."""
    row_delay, readout_source = cam.row_delay_s, cam.row_delay_source
    if row_delay is None and tel.readout_s:
        row_delay = row_delay_from_readout(tel.readout_s, h)
        what = "frame_readout_time" if gcsv else "SROT"
        readout_source = f"{what} {tel.readout_s * 1e3:.3f} ms in {tel.path.name}"
    if row_delay is None and profile is not None and profile.readout_s:
        row_delay = row_delay_from_readout(profile.readout_s, h)
        readout_source = (
            f"frame_readout_time {profile.readout_s * 1e3:.3f} ms of the lens profile "
            f"{profile.path.name} (calibrated in {profile.describe()}; this video's mode may "
            "read out differently)"
        )
        log.warning(
            f"{path}: the file states no readout; using the lens profile's frame_readout_time "
            f"{profile.readout_s * 1e3:.3f} ms, measured in the mode {profile.describe()}, "
            "which may not be this video's (readout_s=... overrides it)"
        )
    return row_delay, readout_source


def _frame_times(tel: Telemetry, n: int, info: dict[str, Any]) -> tuple[np.ndarray | None, str]:
    """``(exposure_ms, stamp_row)`` of the ``n`` frames: ``exposure_start`` with the file's
    exposures (GoPro ``SHUT``; too few: the last repeated, noted in ``info``), else ``first``
    with none."""
    exposure_ms, stamp_row = None, "first"
    if tel.exposure_s is not None and len(tel.exposure_s):
        e = np.asarray(tel.exposure_s, dtype=np.float64) * 1e3
        if len(e) < n:
            info["exposure_note"] = (
                f"{len(e)} exposures for {n} frames: the last {n - len(e)} take the last one"
            )
            e = np.concatenate([e, np.full(n - len(e), e[-1])])
        exposure_ms, stamp_row = e[:n], "exposure_start"
        info["frame_time"] = "presentation time = start of row 0's exposure (GoPro SHUT)"
    else:
        info["frame_time"] = "presentation time = capture of row 0 (the file lists no exposure)"
    return exposure_ms, stamp_row


def read_video_recording(
    path: str | Path,
    lens: str | Path | None = None,
    calib: str | Path | None = None,
    camera: str = "cam0",
    gyro_log: str | Path | None = None,
    imu_orientation: str | None = None,
    allow_stabilized: bool = False,
) -> Recording:
    """Read a video with embedded telemetry or with a ``.gcsv`` log (module docstring).

    Args:
        path: the video file.
        lens: a Gyroflow lens profile JSON.
        calib: a Kalibr camchain instead of ``lens`` (block ``camera``).
        gyro_log: a Gyroflow ``.gcsv`` (default: ``<stem>.gcsv`` beside the video, if any;
            else the video's own telemetry).
        imu_orientation: the IMU axes -> camera axes (``src.formats.imu_orientation``), instead
            of the camera model's.
        allow_stabilized: correct a video the camera stabilised (warned, not refused).

    Raises:
        RecordingError: an unreadable or truncated video, no gyroscope, a stabilised video,
            a lens profile of another aspect ratio, a readout direction other than top to
            bottom, IMU sample times that go backwards. A camera model outside
            the axis table without ``imu_orientation`` is not refused here: its ``T_cam_imu`` is
            left to estimate (``src.calibrate`` searches the axes; ``src.correct`` refuses with
            that command, ``info["estimate_refusal"]``).
    """
    path = Path(path).expanduser()
    if not path.is_file():
        raise RecordingError(f"input={path}: video file not found")
    index = index_video(path)
    log_path = Path(gyro_log).expanduser() if gyro_log else find_gyro_log(path)
    gcsv = log_path is not None
    if gcsv and not log_path.is_file():
        raise RecordingError(f"gyro_log={log_path}: file not found")
    if gcsv:
        read_gcsv_header(log_path)
    tel = read_telemetry(log_path if gcsv else path)
    info: dict[str, Any] = {
        "video": str(path),
        "codec": index.codec,
        "frame_rate": index.rate,
        "telemetry": str(tel.path),
        "camera_model": model_name(tel),
    }
    info["stabilization"] = check_stabilization(tel, allow_stabilized, gcsv)
    if tel.readout_direction != "top_to_bottom":
        raise RecordingError(
            f"{tel.path}: frame_readout_direction is {tel.readout_direction.replace('_', ' ')}; "
            "only a top-to-bottom readout is supported (rotate the video so that it reads top "
            "to bottom)"
        )
    cam, profile = lens_or_camchain_camera(path, index.size, lens, calib, camera)
    T, orient_source, estimate = _imu_axes(
        path, cam, tel, gcsv, camera, lens, imu_orientation, info
    )
    shift = cam.timeshift_cam_imu_s
    h = index.size[1]
    row_delay, readout_source = _readout(path, cam, tel, profile, gcsv, h)
    cam = replace(cam, T_cam_imu=T, row_delay_s=row_delay, row_delay_source=readout_source,
                  timeshift_cam_imu_s=shift)  # fmt: skip
    info["imu_axes"] = orient_source
    info["readout_source"] = readout_source or None
    if profile is not None:
        info["lens_profile"] = {"file": str(profile.path), "calibrated": profile.describe()}
    if shift == 0.0:
        info["timeshift_cam_imu"] = "unknown: 0 assumed (timeshift_cam_imu=... sets it)"
    n = len(index.frame_ns)
    exposure_ms, stamp_row = _frame_times(tel, n, info)
    gaps = frame_gaps(index.frame_ns, index.rate)
    info["frame_gaps"] = gaps
    if gaps:
        missing = sum(g["missing_frames"] for g in gaps)
        log.warning(
            f"{path}: {len(gaps)} gaps in the frame times (about {missing} dropped frames, the "
            f"first after frame {gaps[0]['after_frame']}: {gaps[0]['gap_s'] * 1e3:.1f} ms); the "
            "frames are corrected at their own times"
        )
    acc = tel.acc if tel.acc is not None else np.zeros_like(tel.gyro)
    if tel.acc is None:
        info["accelerometer"] = "none in the file (zeros)"
    imu = ImuSamples(ns=tel.ns, gyro=tel.gyro, acc=acc, source=tel.path,
                     has_accelerometer=tel.acc is not None)  # fmt: skip
    return Recording(
        root=path,
        format="gcsv" if gcsv else "video",
        camera=cam,
        camera_name=path.stem,
        frame_ns=index.frame_ns,
        images=[],
        imu=imu,
        exposure_ms=exposure_ms,
        stamp_row=stamp_row,
        frames_source=path,
        truth=truth_dir(path.parent),
        frames=VideoFrames(index),
        info=info,
        estimate=estimate,
    )
