"""ROS bags (read and written with ``rosbags``, no ROS install): the kinds, how to tell them
apart by content, and the ``sensor_msgs`` messages this project reads and writes.

Kinds (``Recording.format``, ``src.formats.recording.BAG_FORMATS``):

- ``rosbag1``: a ROS 1 ``.bag`` file (starts with ``#ROSBAG V2.0``);
- ``rosbag2``: a ROS 2 bag with the sqlite3 storage: a folder with ``metadata.yaml`` and a
  ``.db3`` file (``SQLite format 3``), or the ``.db3`` file alone;
- ``mcap``: a ROS 2 bag with the MCAP storage: a folder with ``metadata.yaml`` and a ``.mcap``
  file (starts with ``0x89 MCAP0``), or the ``.mcap`` file alone.

Messages (all stamps are the ``header.stamp`` the sensor driver wrote, never the bag's receive
time):

- ``sensor_msgs/Image``: ``mono8``, ``8UC1``, ``mono16``, ``16UC1`` (scaled to 8 bits by
  ``/ 257`` as the PNG reader does), ``bgr8``, ``rgb8``, ``bgra8``, ``rgba8`` (to grey with
  OpenCV); ``sensor_msgs/CompressedImage`` (JPEG, PNG: decoded by OpenCV);
- ``sensor_msgs/Imu``: ``angular_velocity`` (rad/s), ``linear_acceleration`` (m/s^2) in the
  message's frame;
- ``sensor_msgs/CameraInfo``: ``K``, ``D`` with ``distortion_model`` ``plumb_bob`` (OpenCV
  k1, k2, p1, p2, k3: Kalibr's ``radtan``) or ``equidistant`` (k1..k4), ``width``, ``height``.
"""

from __future__ import annotations

from pathlib import Path
from typing import Any

import cv2
import numpy as np
from rosbags.typesys import Stores, get_typestore

from src.formats.recording import BAG_FORMATS
from src.utils.io import temp_path

__all__ = [
    "CAMERA_INFO",
    "COMPRESSED_IMAGE",
    "IMAGE",
    "IMAGE_TYPES",
    "IMU",
    "BagMessageError",
    "BagWriter",
    "bag_kind",
    "camera_info_fields",
    "camera_info_msg",
    "gray_from_message",
    "image_msg",
    "imu_msg",
    "is_ros1",
    "serialize",
    "stamp_ns",
    "typestore",
]

IMAGE = "sensor_msgs/msg/Image"
COMPRESSED_IMAGE = "sensor_msgs/msg/CompressedImage"
IMAGE_TYPES = (IMAGE, COMPRESSED_IMAGE)
IMU = "sensor_msgs/msg/Imu"
CAMERA_INFO = "sensor_msgs/msg/CameraInfo"
_MAGIC = {
    b"#ROSBAG V2.0": "rosbag1",
    b"\x89MCAP0\r\n": "mcap",
    b"SQLite format 3\x00": "rosbag2",
}
_DISTORTION = {"plumb_bob": "radtan", "equidistant": "equidistant"}
_STORES = {"rosbag1": Stores.ROS1_NOETIC, "rosbag2": Stores.ROS2_HUMBLE, "mcap": Stores.ROS2_HUMBLE}


class BagMessageError(ValueError):
    """A message cannot be turned into an image / IMU sample / camera (callers add the file)."""


def _magic(path: Path) -> str | None:
    try:
        with path.open("rb") as f:
            head = f.read(16)
    except OSError:
        return None
    for magic, kind in _MAGIC.items():
        if head.startswith(magic):
            return kind
    return None


def bag_kind(path: str | Path) -> str | None:
    """The kind of bag ``path`` is (one of ``src.formats.recording.BAG_FORMATS``), from its
    content, or None."""
    path = Path(path)
    if path.is_file():
        return _magic(path)
    if path.is_dir() and (path / "metadata.yaml").is_file():
        for f in sorted(path.iterdir()):
            if f.suffix in (".db3", ".mcap") and (kind := _magic(f)) is not None:
                return kind
    return None


def is_ros1(kind: str) -> bool:
    return kind == "rosbag1"


def typestore(kind: str):
    """The message definitions written into a bag of ``kind`` (ROS 1 Noetic, ROS 2 Humble)."""
    return get_typestore(_STORES[kind])


def stamp_ns(header: Any) -> int:
    """``header.stamp`` in ns."""
    return int(header.stamp.sec) * 1_000_000_000 + int(header.stamp.nanosec)


def gray_from_message(msg: Any, msgtype: str) -> np.ndarray:
    """``(H, W)`` uint8 grey image of an ``Image`` / ``CompressedImage`` message (module
    docstring).

    Raises:
        BagMessageError: an encoding this reader does not take, a size that does not match the
            data, data OpenCV cannot decode.
    """
    if msgtype == COMPRESSED_IMAGE:
        data = np.asarray(msg.data, dtype=np.uint8)
        image = cv2.imdecode(data, cv2.IMREAD_UNCHANGED) if data.size else None
        if image is None:
            raise BagMessageError(f"compressed image ({msg.format!r}) cannot be decoded")
    else:
        h, w, step = int(msg.height), int(msg.width), int(msg.step)
        enc = str(msg.encoding).lower()
        channels = {"mono8": 1, "8uc1": 1, "mono16": 1, "16uc1": 1, "bgr8": 3, "rgb8": 3,
                    "8uc3": 3, "bgra8": 4, "rgba8": 4}  # fmt: skip
        if enc not in channels:
            raise BagMessageError(
                f"image encoding {msg.encoding!r} is not supported (mono8, mono16, bgr8, rgb8, "
                "bgra8, rgba8, 8UC1, 16UC1, 8UC3)"
            )
        depth = 2 if "16" in enc else 1
        data = np.asarray(msg.data, dtype=np.uint8)
        row = w * channels[enc] * depth
        if step < row or data.size < step * h:
            raise BagMessageError(
                f"{w}x{h} {msg.encoding} image needs {row * h} bytes ({step} per row), the "
                f"message holds {data.size}"
            )
        rows = data[: step * h].reshape(h, step)[:, :row]
        if depth == 2:
            dt = ">u2" if int(msg.is_bigendian) else "<u2"
            image = np.ascontiguousarray(rows).view(dt).reshape(h, w).astype(np.uint16)
        else:
            image = rows.reshape(h, w, channels[enc]) if channels[enc] > 1 else rows
        if enc in ("rgb8",):
            image = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGB2GRAY)
        elif enc == "rgba8":
            image = cv2.cvtColor(np.ascontiguousarray(image), cv2.COLOR_RGBA2GRAY)
    if image.ndim == 3:
        code = cv2.COLOR_BGRA2GRAY if image.shape[2] == 4 else cv2.COLOR_BGR2GRAY
        image = cv2.cvtColor(np.ascontiguousarray(image), code)
    if image.dtype == np.uint16:
        image = np.rint(image / 257.0).astype(np.uint8)
    elif image.dtype != np.uint8:
        raise BagMessageError(f"unsupported pixel type {image.dtype} (want 8 or 16 bit)")
    return np.ascontiguousarray(image)


def camera_info_fields(msg: Any) -> dict[str, Any]:
    """``intrinsics`` (fx, fy, cx, cy), ``distortion_model`` (Kalibr's name),
    ``distortion``, ``resolution`` (W, H) of a ``CameraInfo``.

    Raises:
        BagMessageError: a distortion model other than plumb_bob / equidistant, a K without
            focal lengths.
    """
    K = np.asarray(getattr(msg, "k", None) if hasattr(msg, "k") else msg.K, dtype=np.float64)
    D = np.asarray(getattr(msg, "d", None) if hasattr(msg, "d") else msg.D, dtype=np.float64)
    model = str(msg.distortion_model)
    if model not in _DISTORTION:
        raise BagMessageError(
            f"CameraInfo distortion_model {model!r} is not supported (plumb_bob, equidistant); "
            "give calib=<Kalibr camchain>"
        )
    if K.size != 9 or K[0] <= 0 or K[4] <= 0:
        raise BagMessageError(f"CameraInfo K {K.tolist()} has no focal lengths")
    d = D.reshape(-1)
    if model == "plumb_bob" and d.size == 5 and d[4] == 0.0:
        d = d[:4]
    return {
        "intrinsics": np.array([K[0], K[4], K[2], K[5]]),
        "distortion_model": _DISTORTION[model],
        "distortion": d,
        "resolution": (int(msg.width), int(msg.height)),
    }


def _header(ts, kind: str, ns: int, frame_id: str, seq: int):
    Time = ts.types["builtin_interfaces/msg/Time"]
    Header = ts.types["std_msgs/msg/Header"]
    stamp = Time(sec=int(ns // 1_000_000_000), nanosec=int(ns % 1_000_000_000))
    if is_ros1(kind):
        return Header(seq=int(seq), stamp=stamp, frame_id=frame_id)
    return Header(stamp=stamp, frame_id=frame_id)


def image_msg(ts, kind: str, image: np.ndarray, ns: int, frame_id: str, seq: int = 0):
    """A ``mono8`` ``Image`` of a ``(H, W)`` uint8 image stamped ``ns`` (``bgr8`` of an
    ``(H, W, 3)`` BGR one)."""
    image = np.ascontiguousarray(image, dtype=np.uint8)
    h, w = image.shape[:2]
    colour = image.ndim == 3
    return ts.types[IMAGE](
        header=_header(ts, kind, ns, frame_id, seq),
        height=h,
        width=w,
        encoding="bgr8" if colour else "mono8",
        is_bigendian=0,
        step=w * (3 if colour else 1),
        data=image.reshape(-1),
    )


def camera_info_msg(
    ts,
    kind: str,
    intrinsics: np.ndarray,
    distortion_model: str,
    distortion: np.ndarray,
    size: tuple[int, int],
    ns: int,
    frame_id: str,
    seq: int = 0,
):
    """A ``CameraInfo`` of a pinhole camera with ``radtan`` / ``equidistant`` / no distortion."""
    fx, fy, cx, cy = (float(x) for x in intrinsics)
    K = np.array([fx, 0.0, cx, 0.0, fy, cy, 0.0, 0.0, 1.0])
    P = np.array([fx, 0.0, cx, 0.0, 0.0, fy, cy, 0.0, 0.0, 0.0, 1.0, 0.0])
    model = {"radtan": "plumb_bob", "equidistant": "equidistant", "none": "plumb_bob"}[
        distortion_model
    ]
    D = np.asarray(distortion, dtype=np.float64).reshape(-1)
    if distortion_model == "none":
        D = np.zeros(5)
    roi = ts.types["sensor_msgs/msg/RegionOfInterest"](
        x_offset=0, y_offset=0, height=0, width=0, do_rectify=False
    )
    arrays = {"d": D, "k": K, "r": np.eye(3).reshape(-1), "p": P}
    if is_ros1(kind):
        arrays = {k.upper(): v for k, v in arrays.items()}
    return ts.types[CAMERA_INFO](
        header=_header(ts, kind, ns, frame_id, seq),
        height=int(size[1]),
        width=int(size[0]),
        distortion_model=model,
        binning_x=0,
        binning_y=0,
        roi=roi,
        **arrays,
    )


def imu_msg(ts, kind: str, ns: int, gyro, acc, frame_id: str, seq: int = 0):
    """An ``Imu`` message without orientation (``orientation_covariance[0] = -1``)."""
    V = ts.types["geometry_msgs/msg/Vector3"]
    Q = ts.types["geometry_msgs/msg/Quaternion"]
    no_orientation = np.zeros(9)
    no_orientation[0] = -1.0
    return ts.types[IMU](
        header=_header(ts, kind, ns, frame_id, seq),
        orientation=Q(x=0.0, y=0.0, z=0.0, w=1.0),
        orientation_covariance=no_orientation,
        angular_velocity=V(x=float(gyro[0]), y=float(gyro[1]), z=float(gyro[2])),
        angular_velocity_covariance=np.zeros(9),
        linear_acceleration=V(x=float(acc[0]), y=float(acc[1]), z=float(acc[2])),
        linear_acceleration_covariance=np.zeros(9),
    )


def serialize(ts, kind: str, msg: Any, msgtype: str) -> bytes:
    """The bytes of ``msg`` in a bag of ``kind`` (ROS 1 wire format or CDR)."""
    if is_ros1(kind):
        return bytes(ts.serialize_ros1(msg, msgtype))
    return bytes(ts.serialize_cdr(msg, msgtype))


class BagWriter:
    """Write a bag of ``kind`` at ``path`` (a ``.bag`` file for ``rosbag1``, a bag folder for
    ``rosbag2`` / ``mcap``) under a temporary name, renamed into place when the ``with`` block
    ends without an error (an existing bag at ``path`` is replaced then); on an error the
    temporary bag is deleted and nothing at ``path`` changes.

    ``connection(topic, msgtype, like=...)`` adds a topic, with the message definition of the
    connection ``like`` of a bag of the same family (ROS 1 / ROS 2) when given, so that its
    messages can be copied byte for byte (:meth:`write_raw`), else with this project's
    typestore (:func:`typestore`); :meth:`write` serialises a message.
    """

    def __init__(self, path: str | Path, kind: str) -> None:
        if kind not in BAG_FORMATS:
            raise ValueError(f"bag kind must be one of {list(BAG_FORMATS)}, got {kind!r}")
        self.path, self.kind = Path(path), kind
        self.ts = typestore(kind)
        self._writer = None
        self._tmp: Path | None = None

    def __enter__(self) -> BagWriter:
        import shutil

        from rosbags.rosbag1 import Writer as Writer1
        from rosbags.rosbag2 import StoragePlugin
        from rosbags.rosbag2 import Writer as Writer2

        parent = self.path.parent
        parent.mkdir(parents=True, exist_ok=True)
        # a folder per writer: a bag writer wants to create its path itself
        self._tmp = temp_path(self.path)
        if self._tmp.exists():
            shutil.rmtree(self._tmp)
        self._tmp.mkdir()
        target = self._tmp / self.path.name
        if is_ros1(self.kind):
            self._writer = Writer1(target)
        else:
            plugin = StoragePlugin.MCAP if self.kind == "mcap" else StoragePlugin.SQLITE3
            self._writer = Writer2(target, version=9, storage_plugin=plugin)
        self._writer.open()
        return self

    def connection(self, topic: str, msgtype: str, like: Any = None):
        if like is not None:
            ext = like.ext
            if is_ros1(self.kind):
                return self._writer.add_connection(
                    topic, msgtype, msgdef=like.msgdef.data, md5sum=like.digest,
                    callerid=getattr(ext, "callerid", None),
                    latching=getattr(ext, "latching", None),
                )  # fmt: skip
            return self._writer.add_connection(
                topic, msgtype, msgdef=like.msgdef.data, rihs01=like.digest,
                serialization_format=getattr(ext, "serialization_format", "cdr"),
                offered_qos_profiles=getattr(ext, "offered_qos_profiles", ()),
            )  # fmt: skip
        return self._writer.add_connection(topic, msgtype, typestore=self.ts)

    def write(self, conn: Any, t_ns: int, msg: Any, msgtype: str) -> None:
        self._writer.write(conn, int(t_ns), serialize(self.ts, self.kind, msg, msgtype))

    def write_raw(self, conn: Any, t_ns: int, data: bytes | memoryview) -> None:
        self._writer.write(conn, int(t_ns), data)

    def __exit__(self, exc_type, exc, tb) -> None:
        import os
        import shutil

        try:
            self._writer.close()
        except Exception:
            if exc_type is None:
                shutil.rmtree(self._tmp, ignore_errors=True)
                raise
        if exc_type is not None:
            shutil.rmtree(self._tmp, ignore_errors=True)
            return
        if self.path.is_dir():
            shutil.rmtree(self.path)
        os.replace(self._tmp / self.path.name, self.path)
        shutil.rmtree(self._tmp, ignore_errors=True)
