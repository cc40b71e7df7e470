"""``export=rosbag|rosbag1|rosbag2|mcap`` of ``src.correct``: the corrected frames in a ROS bag a
robot stack can replay.

- ``export=rosbag`` writes a bag of the input's kind (the input must be a bag); ``rosbag1``,
  ``rosbag2`` (sqlite3) or ``mcap`` choose the kind.
- A bag input: every topic of the input is copied unchanged (same messages, same bag times; byte
  for byte within ROS 1 or within ROS 2, converted by ``rosbags.convert`` between the two), and
  two topics are added: ``<image_topic>/rs_corrected`` (``sensor_msgs/Image``, ``mono8``, the
  corrected frames) and ``<image_topic>/rs_corrected/camera_info`` (the output pinhole camera, no
  distortion), both stamped with the corrected frame's time (its reference row's capture, the
  camera clock: ``times.txt``) and the input image's ``frame_id``.
- Any other input (a video, a folder layout): a new bag with the recording's IMU on ``/imu0``
  (``sensor_msgs/Imu``, stamps moved to the camera clock, ``t_cam = t_imu - timeshift_cam_imu``)
  and the corrected frames on ``/cam0/image_raw/rs_corrected`` (+ ``camera_info``).

Written to ``<out_dir>/rosbag/`` as ``<name>.bag`` (ROS 1) or a bag folder ``<name>`` (ROS 2 of
the input's kind; ``<name>_rosbag2`` / ``<name>_mcap`` otherwise), ``<name>`` the input bag's,
under a temporary name and renamed when complete (``src.formats.rosbag.BagWriter``).
"""

from __future__ import annotations

import logging
import shutil
from collections.abc import Sequence
from pathlib import Path

import cv2

from src.data.rosbag.reader import open_bag
from src.formats.recording import BAG_FORMATS, Recording, RsCamera
from src.formats.rosbag import (
    CAMERA_INFO,
    IMAGE,
    IMU,
    BagWriter,
    camera_info_msg,
    image_msg,
    imu_msg,
    is_ros1,
)
from src.inference.outdir import frame_path
from src.utils.errors import UserError
from src.utils.io import TMP_MARK, temp_path

log = logging.getLogger(__name__)

__all__ = ["BAG_EXPORTS", "CORRECTED_SUFFIX", "BagExportError", "export_rosbag"]

BAG_EXPORTS = ("rosbag", *BAG_FORMATS)
CORRECTED_SUFFIX = "/rs_corrected"


class BagExportError(UserError):
    """The corrected bag cannot be written as asked."""


def _kind(rec: Recording, export: str) -> str:
    if export != "rosbag":
        return export
    if rec.format not in BAG_FORMATS:
        raise BagExportError(
            f"export=rosbag writes a bag of the input's kind, and {rec.root} is a {rec.format} "
            "recording: give export=rosbag1, rosbag2 or mcap"
        )
    return rec.format


def _name(rec: Recording) -> str:
    name = rec.root.name
    return name[: -len(rec.root.suffix)] if rec.root.suffix in (".bag", ".db3", ".mcap") else name


def _frame(out_dir: Path, t: int):
    path = frame_path(out_dir, t)
    image = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)  # grey (mono8) or BGR (bgr8) as written
    if image is None:
        raise BagExportError(f"{path}: corrected frame missing or unreadable")
    return image


def _write_corrected(w: BagWriter, out_dir: Path, out_ns: Sequence[int], topic: str,
                     frame_id: str, camera: RsCamera) -> None:  # fmt: skip
    img_conn = w.connection(topic + CORRECTED_SUFFIX, IMAGE)
    info_conn = w.connection(topic + CORRECTED_SUFFIX + "/camera_info", CAMERA_INFO)
    for seq, t in enumerate(out_ns):
        image = _frame(out_dir, t)
        w.write(img_conn, t, image_msg(w.ts, w.kind, image, t, frame_id, seq), IMAGE)
        info = camera_info_msg(w.ts, w.kind, camera.intrinsics, "none", (), camera.resolution,
                               t, frame_id, seq)  # fmt: skip
        w.write(info_conn, t, info, CAMERA_INFO)


def _copy_bag(w: BagWriter, src: Path) -> None:
    reader = open_bag(src)
    try:
        conns = {}
        for c in reader.connections:
            if c.topic not in conns:
                conns[c.topic] = w.connection(c.topic, c.msgtype, like=c)
        for c, t, raw in reader.messages():
            w.write_raw(conns[c.topic], t, raw)
    finally:
        reader.close()


def export_rosbag(
    out_dir: Path, out_ns: Sequence[int], rec: Recording, camera: RsCamera, export: str = "rosbag"
) -> Path:
    """Write the corrected bag (module docstring); returns its path.

    Args:
        out_dir: the run's ``out_dir`` (its ``frames/<ns>.png`` are the corrected frames).
        out_ns: the corrected frames' stamps, in order.
        rec: the recording corrected.
        camera: the output camera (``src.inference.outputs.output_camera``).
        export: ``rosbag`` (the input's kind), ``rosbag1``, ``rosbag2`` or ``mcap``.

    Raises:
        BagExportError: ``export=rosbag`` for an input that is not a bag, a frame missing.
    """
    kind = _kind(rec, export)
    root = Path(out_dir) / "rosbag"
    name = _name(rec)
    if is_ros1(kind):
        target = root / f"{name}.bag"
    else:  # rosbag2 and mcap are both folders: the kind in the name unless it is the input's
        target = root / (name if kind == rec.format else f"{name}_{kind}")
    for stray in root.glob(f".{target.name}{TMP_MARK}*") if root.is_dir() else []:
        shutil.rmtree(stray, ignore_errors=True)  # left by an interrupted run
    if rec.format in BAG_FORMATS:
        topic = str(rec.info.get("image_topic") or rec.camera_name)
        frame_id = str(rec.info.get("image_frame_id") or "")
        same_family = is_ros1(rec.format) == is_ros1(kind)
        first = kind if same_family else rec.format
        stage = target if same_family else root / f".{target.name}.stage" / (
            f"{name}.bag" if is_ros1(first) else name
        )  # fmt: skip
        with BagWriter(stage, first) as w:
            _copy_bag(w, rec.root)
            _write_corrected(w, out_dir, out_ns, topic, frame_id, camera)
        if not same_family:
            from rosbags.convert import convert

            tmp = temp_path(root / target.name)
            shutil.rmtree(tmp, ignore_errors=True)
            tmp.mkdir(parents=True)
            try:
                convert(
                    srcs=[stage], dst=tmp / target.name,
                    dst_storage="mcap" if kind == "mcap" else "sqlite3", dst_version=9,
                    compress=None, compress_mode="file", default_typestore=None, typestore=None,
                    exclude_topics=[], include_topics=[], exclude_msgtypes=[], include_msgtypes=[],
                )  # fmt: skip
                if target.is_dir():
                    shutil.rmtree(target)
                elif target.exists():
                    target.unlink()
                (tmp / target.name).replace(target)
            finally:
                shutil.rmtree(tmp, ignore_errors=True)
                shutil.rmtree(stage.parent, ignore_errors=True)
    else:
        topic, frame_id = "/cam0/image_raw", "cam0"
        with BagWriter(target, kind) as w:
            if rec.imu is not None:
                conn = w.connection("/imu0", IMU)
                shift = round(rec.camera.timeshift_cam_imu_s * 1e9)
                for seq, (t, g, a) in enumerate(zip(rec.imu.ns, rec.imu.gyro, rec.imu.acc,
                                                    strict=True)):  # fmt: skip
                    t_cam = int(t) - shift
                    w.write(conn, t_cam, imu_msg(w.ts, kind, t_cam, g, a, "imu0", seq), IMU)
            _write_corrected(w, out_dir, out_ns, topic, frame_id, camera)
    log.info(
        f"export={export}: {len(out_ns)} corrected frames on {topic}{CORRECTED_SUFFIX} -> {target}"
    )
    return target
