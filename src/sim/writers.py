"""The text files of the TUM-RS and WHU-style layouts (``docs/formats.md``), the ROS bags of
``format=rosbag1|rosbag2|mcap`` (:func:`write_sim_bag`) and the video of ``format=gcsv``
(:func:`write_sim_video`).

Floats are written with Python's shortest round-trip repr, so reading them back is exact. Files
are written with the project's atomic writer (:mod:`src.utils.io`). The Kalibr camchain is written
by the project's one camchain writer, :func:`src.formats.kalibr.rig_camchain_text`.
"""

from __future__ import annotations

from collections.abc import Sequence
from fractions import Fraction
from pathlib import Path

import av
import cv2
import numpy as np
import yaml

from src.formats.lens_profile import lens_profile_doc
from src.formats.recording import RsCamera
from src.formats.rosbag import (
    CAMERA_INFO,
    IMAGE,
    IMU,
    BagWriter,
    camera_info_msg,
    image_msg,
    imu_msg,
)
from src.formats.sensor import CameraCalib, RigCalib
from src.formats.textio import format_time
from src.formats.whu import WhuLayout

__all__ = [
    "BAG_TOPICS",
    "gt_csv_text",
    "imu_text",
    "lens_profile",
    "times_text",
    "whu_texts",
    "write_sim_bag",
    "write_sim_video",
]

BAG_TOPICS = {"image": "/cam0/image_raw", "camera_info": "/cam0/camera_info", "imu": "/imu0"}
"""The topics of a simulated bag (the RS camera, its CameraInfo, the IMU)."""


def _row(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def imu_text(ns: np.ndarray, gyro: np.ndarray, acc: np.ndarray) -> str:
    """``imu.txt``: ``ns wx wy wz ax ay az`` (rad/s, m/s^2), one ``#`` header line."""
    lines = ["# timestamp[ns] wx[rad/s] wy[rad/s] wz[rad/s] ax[m/s^2] ay[m/s^2] az[m/s^2]"]
    lines += [f"{int(t)} {_row(g)} {_row(a)}" for t, g, a in zip(ns, gyro, acc, strict=True)]
    return "\n".join(lines) + "\n"


def gt_csv_text(ns: np.ndarray, t: np.ndarray, q_wxyz: np.ndarray) -> str:
    """``gt_imu.csv``: ``ns,tx,ty,tz,qw,qx,qy,qz`` (``T_world_imu``), one ``#`` header line."""
    lines = ["# timestamp[ns],tx[m],ty[m],tz[m],qw,qx,qy,qz"]
    lines += [
        ",".join([str(int(a)), *(repr(float(x)) for x in (*p, *q))])
        for a, p, q in zip(ns, t, q_wxyz, strict=True)
    ]
    return "\n".join(lines) + "\n"


def lens_profile(name: str, cam: CameraCalib, readout_s: float, fps: float) -> dict:
    """The Gyroflow lens profile (``lens.json``) of camera ``cam``:
    :func:`src.formats.lens_profile.lens_profile_doc`'s OpenCV fisheye profile for an equidistant
    lens, its OpenCV standard one (``use_opencv_standard``, ``calib_params``: k1, k2, p1, p2) for
    a radtan lens; :func:`src.formats.lens_profile.read_lens_profile` reads either back."""
    doc = lens_profile_doc(name, cam.resolution, cam.intrinsics, cam.distortion, readout_s, fps)
    if cam.distortion_model == "radtan":
        doc["calib_params"] = doc.pop("fisheye_params")
        doc["use_opencv_fisheye"], doc["use_opencv_standard"] = False, True
    elif cam.distortion_model != "equidistant":
        raise ValueError(f"lens_profile: no profile of a {cam.distortion_model!r} lens")
    return doc


def times_text(frame_ns: np.ndarray, exposure_ms: float) -> str:
    """``cam0/times.txt``: ``<ns> <seconds> <exposure ms>``, one ``#`` header line."""
    lines = ["# filename timestamp[s] exposure[ms]"]
    lines += [f"{int(t)} {format_time(int(t), 's')} {exposure_ms!r}" for t in frame_ns]
    return "\n".join(lines) + "\n"


def whu_texts(
    layout: WhuLayout,
    rig: RigCalib,
    row_delay_s: float,
    frame_ns: np.ndarray,
    imu: tuple[np.ndarray, np.ndarray, np.ndarray],
    gt: tuple[np.ndarray, np.ndarray, np.ndarray],
) -> dict[str, str]:
    """Relative path -> content of the WHU-style text files, following ``layout``.

    ``rig.cam1`` is the camera (its RS and GS images); ``imu = (ns, gyro, acc)`` in rad/s and
    m/s^2 are converted to the layout's units; ``gt = (ns, t, q_wxyz)`` are ``T_world_imu``.
    """
    if layout.gt_pose != "T_world_imu":
        raise ValueError("whu writer: only layout.gt_pose = T_world_imu is written")
    sep = " " if layout.split is None else layout.split
    unit = layout.time_unit
    frames = [f"{layout.comment} timestamp[{unit}] (first-row time of the RS image)"]
    frames += [
        sep.join(format_time(int(t), unit) if c == "t" else "0" for c in layout.frames_columns)
        for t in frame_ns
    ]

    imu_ns, gyro, acc = imu
    cols = {
        "wx": gyro[:, 0] / layout.gyro_scale, "wy": gyro[:, 1] / layout.gyro_scale,
        "wz": gyro[:, 2] / layout.gyro_scale, "ax": acc[:, 0] / layout.acc_scale,
        "ay": acc[:, 1] / layout.acc_scale, "az": acc[:, 2] / layout.acc_scale,
    }  # fmt: skip
    imu_lines = [f"{layout.comment} " + sep.join(layout.imu_columns)]
    for i, t in enumerate(imu_ns):
        imu_lines.append(
            sep.join(
                format_time(int(t), unit)
                if c == "t"
                else ("0" if c == "_" else repr(float(cols[c][i])))
                for c in layout.imu_columns
            )
        )
    gt_ns, pos, q = gt
    gcols = {"tx": pos[:, 0], "ty": pos[:, 1], "tz": pos[:, 2], "qw": q[:, 0], "qx": q[:, 1],
             "qy": q[:, 2], "qz": q[:, 3]}  # fmt: skip
    gt_lines = [f"{layout.comment} " + sep.join(layout.gt_columns)]
    for i, t in enumerate(gt_ns):
        gt_lines.append(
            sep.join(
                format_time(int(t), unit)
                if c == "t"
                else ("0" if c == "_" else repr(float(gcols[c][i])))
                for c in layout.gt_columns
            )
        )
    cam = rig.cam1
    if cam.distortion_model != "equidistant":
        raise ValueError("whu writer: the WHU-style calibration states an equidistant lens only")
    scale = {"s": 1.0, "ms": 1e3, "us": 1e6, "ns": 1e9}[layout.row_delay_unit]
    calib = {
        layout.calib_key("intrinsics"): cam.intrinsics.tolist(),
        layout.calib_key("distortion"): cam.distortion.tolist(),
        layout.calib_key("resolution"): list(cam.resolution),
        layout.calib_key("row_delay"): row_delay_s * scale,
        layout.calib_key("T_cam_imu"): cam.T_cam_imu.tolist(),
        "camera_model": "pinhole",
        "distortion_model": "equidistant",
    }
    return {
        layout.frames_file: "\n".join(frames) + "\n",
        layout.imu_file: "\n".join(imu_lines) + "\n",
        layout.gt_file: "\n".join(gt_lines) + "\n",
        layout.calib_file: yaml.safe_dump(calib, default_flow_style=None, sort_keys=False),
    }


def write_sim_bag(
    path: Path,
    kind: str,
    frame_ns: np.ndarray,
    images: Sequence[Path],
    imu: tuple[np.ndarray, np.ndarray, np.ndarray],
    camera: RsCamera,
) -> Path:
    """A bag of ``kind`` (``src.formats.recording.BAG_FORMATS``) at ``path``: the RS frames (the PNG
    files ``images``) as ``mono8`` ``Image`` messages on ``/cam0/image_raw`` with their
    ``CameraInfo`` (the lens: ``equidistant`` or ``plumb_bob``) on ``/cam0/camera_info``, and
    ``imu = (ns, gyro, acc)`` (rad/s, m/s^2, IMU frame) as ``Imu`` messages on ``/imu0``; header
    stamps and bag times are the sample times, all messages written in time order (images before
    IMU at equal times)."""
    events = [(int(t), 0, i) for i, t in enumerate(frame_ns)]
    events += [(int(t), 1, i) for i, t in enumerate(imu[0])]
    events.sort()
    with BagWriter(path, kind) as w:
        c_img = w.connection(BAG_TOPICS["image"], IMAGE)
        c_info = w.connection(BAG_TOPICS["camera_info"], CAMERA_INFO)
        c_imu = w.connection(BAG_TOPICS["imu"], IMU)
        for t, what, i in events:
            if what == 0:
                image = cv2.imread(str(images[i]), cv2.IMREAD_GRAYSCALE)
                if image is None:
                    raise FileNotFoundError(f"{images[i]}: rendered frame missing")
                w.write(c_img, t, image_msg(w.ts, kind, image, t, "cam0", i), IMAGE)
                info = camera_info_msg(
                    w.ts, kind, camera.intrinsics, camera.distortion_model, camera.distortion,
                    camera.resolution, t, "cam0", i,
                )  # fmt: skip
                w.write(c_info, t, info, CAMERA_INFO)
            else:
                msg = imu_msg(w.ts, kind, t, imu[1][i], imu[2][i], "imu0", i)
                w.write(c_imu, t, msg, IMU)
    return path


def write_sim_video(path: Path, frame_ns: np.ndarray, images: Sequence[Path], fps: float) -> Path:
    """A lossless H.264 MP4 (``qp`` 0, full-range ``yuvj420p``: its luma is the grey image, bit
    for bit) of the PNG frames ``images``, each presented at its stamp ``frame_ns`` (a 1 ns time
    base: the video's clock is the recording's). Written under a temporary name."""
    from src.utils.io import temp_path

    path = Path(path)
    tmp = temp_path(path, keep_suffix=True)
    clock = Fraction(1, 1_000_000_000)
    try:
        with av.open(str(tmp), mode="w", format="mp4") as container:
            stream = container.add_stream("libx264", rate=Fraction(fps).limit_denominator(1001))
            stream.pix_fmt = "yuvj420p"
            stream.time_base = clock
            stream.options = {"qp": "0", "preset": "veryfast"}
            for t, image_path in zip(frame_ns, images, strict=True):
                image = cv2.imread(str(image_path), cv2.IMREAD_GRAYSCALE)
                if image is None:
                    raise FileNotFoundError(f"{image_path}: rendered frame missing")
                if not stream.codec_context.is_open:
                    stream.width, stream.height = image.shape[1], image.shape[0]
                frame = av.VideoFrame.from_ndarray(image, format="gray").reformat(format="yuvj420p")
                frame.pts, frame.time_base = int(t), clock
                for packet in stream.encode(frame):
                    container.mux(packet)
            for packet in stream.encode():
                container.mux(packet)
        tmp.replace(path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path
