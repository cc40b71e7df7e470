"""A ROS bag read as a recording to correct (``rosbag1``, ``rosbag2`` sqlite3, ``mcap``; the
kinds and messages are ``src.formats.rosbag``), with ``rosbags`` (pure Python, no ROS).

- **Topics**: ``image_topic=`` (an ``Image`` or ``CompressedImage`` topic) and ``imu_topic=``
  (an ``Imu`` topic); each is found automatically when the bag has exactly one topic of its kind,
  else the error lists the bag's topics with their types and message counts.
- **Times**: every frame and IMU sample is stamped with its ``header.stamp`` (the sensor's clock),
  never the bag's receive time; frame stamps must increase in the bag's order, IMU stamps too.
  A frame's stamp is its first row's capture time (``stamp_row=first``, as Kalibr and the ROS
  camera drivers write it) unless ``stamp_row=`` says otherwise.
- **Calibration**: ``calib=<Kalibr camchain>`` (the block whose ``rostopic`` is the image topic,
  as Kalibr writes it; none matching is refused), by default the one ``*camchain*.yaml`` beside
  the bag; else the bag's
  ``CameraInfo`` (the topic ``<image namespace>/camera_info``, or the only ``CameraInfo`` topic)
  with ``T_cam_imu=`` for the camera-IMU rotation and ``readout_s=`` / ``row_delay_s=`` for the
  readout.
- **Frames**: :class:`BagFrames` reads the image messages in the bag's order (each once when read
  in order) and decodes them to grey.
"""

from __future__ import annotations

import logging
import threading
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import numpy as np
from rosbags.highlevel import AnyReader

from src.data.frames import FrameReadError
from src.formats.kalibr import camchain_block_of_topic, camera_from_camchain, read_camchain
from src.formats.recording import (
    ImuSamples,
    Recording,
    RecordingError,
    RsCamera,
    check_camera_model,
    truth_dir,
)
from src.formats.rosbag import (
    CAMERA_INFO,
    IMAGE_TYPES,
    IMU,
    BagMessageError,
    bag_kind,
    camera_info_fields,
    gray_from_message,
    stamp_ns,
)

log = logging.getLogger(__name__)

__all__ = ["BagFrames", "bag_topics", "open_bag", "read_bag_recording"]


def _increasing(path: Path, kind: str, topic: str, stamps: list[int]) -> np.ndarray:
    """``stamps`` as int64 ns, refused unless strictly increasing (naming the first message
    where they are not)."""
    t = np.asarray(stamps, dtype=np.int64)
    bad = np.nonzero(np.diff(t) <= 0)[0]
    if bad.size:
        k = int(bad[0])
        raise RecordingError(
            f"{path}: {kind} topic {topic}: header stamps go backwards (or repeat) at message "
            f"{k + 1}: {int(t[k])} ns then {int(t[k + 1])} ns"
        )
    return t


def open_bag(path: Path) -> AnyReader:
    """An open ``AnyReader`` of the bag at ``path``.

    Raises:
        RecordingError: not a bag, a truncated or corrupt one.
    """
    reader = AnyReader([Path(path)])
    try:
        reader.open()
    except Exception as err:  # rosbags raises its own error types per storage
        raise RecordingError(
            f"{path}: cannot be read as a ROS bag ({type(err).__name__}: {err}); a truncated or "
            "corrupt file?"
        ) from None
    return reader


def bag_topics(reader: AnyReader) -> dict[str, tuple[str, int]]:
    """topic -> (message type, message count)."""
    out: dict[str, tuple[str, int]] = {}
    for c in reader.connections:
        kind, count = out.get(c.topic, (c.msgtype, 0))
        out[c.topic] = (kind, count + int(c.msgcount))
    return out


def _listing(topics: dict[str, tuple[str, int]]) -> str:
    return "; ".join(f"{t} ({k}, {n} msgs)" for t, (k, n) in sorted(topics.items())) or "none"


def _pick(path: Path, topics: dict, want: Sequence[str], given: str | None, key: str) -> str:
    if given:
        if given not in topics:
            raise RecordingError(
                f"{path}: no topic {given} ({key}=); the bag has: {_listing(topics)}"
            )
        if topics[given][0] not in want:
            raise RecordingError(
                f"{path}: {key}={given} is a {topics[given][0]} topic, not {' / '.join(want)}"
            )
        return given
    found = [t for t, (k, n) in topics.items() if k in want and n > 0]
    if len(found) == 1:
        return found[0]
    what = " or ".join(w.split("/")[-1] for w in want)
    if not found:
        raise RecordingError(f"{path}: no {what} topic; the bag has: {_listing(topics)}")
    raise RecordingError(
        f"{path}: {len(found)} {what} topics ({', '.join(sorted(found))}); choose one with "
        f"{key}=<topic>; the bag has: {_listing(topics)}"
    )


def _read_imu(path: Path, reader: AnyReader, topic: str) -> ImuSamples:
    conns = [c for c in reader.connections if c.topic == topic]
    ns, gyro, acc = [], [], []
    no_acc = 0  # messages saying they have no accelerometer (covariance[0] = -1, sensor_msgs/Imu)
    try:
        for c, _, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, c.msgtype)
            ns.append(stamp_ns(m.header))
            w, a = m.angular_velocity, m.linear_acceleration
            gyro.append((w.x, w.y, w.z))
            acc.append((a.x, a.y, a.z))
            no_acc += int(float(m.linear_acceleration_covariance[0]) == -1.0)
    except Exception as err:
        raise RecordingError(
            f"{path}: topic {topic} breaks off after {len(ns)} messages ({type(err).__name__}: "
            f"{err}): a truncated or corrupt bag?"
        ) from None
    t = _increasing(path, "IMU", topic, ns)
    g, a = np.asarray(gyro, dtype=np.float64), np.asarray(acc, dtype=np.float64)
    if not (np.isfinite(g).all() and np.isfinite(a).all()):
        k = int(np.nonzero(~(np.isfinite(g).all(1) & np.isfinite(a).all(1)))[0][0])
        raise RecordingError(f"{path}: IMU topic {topic}: message {k} is not finite")
    return ImuSamples(ns=t, gyro=g.reshape(-1, 3), acc=a.reshape(-1, 3), source=path,
                      has_accelerometer=no_acc < len(ns))  # fmt: skip


def _index_images(
    path: Path, reader: AnyReader, topic: str
) -> tuple[np.ndarray, np.ndarray, tuple[int, int], str]:
    """Header stamps and bag times of the frames, the first frame's size, its frame_id."""
    conns = [c for c in reader.connections if c.topic == topic]
    stamps, times, size, frame_id = [], [], None, ""
    try:
        for c, t, raw in reader.messages(connections=conns):
            m = reader.deserialize(raw, c.msgtype)
            stamps.append(stamp_ns(m.header))
            times.append(int(t))
            if size is None:
                frame_id = str(m.header.frame_id)
                try:
                    image = gray_from_message(m, c.msgtype)
                except BagMessageError as err:
                    raise RecordingError(f"{path}: {topic} message 0: {err}") from None
                size = (int(image.shape[1]), int(image.shape[0]))
    except RecordingError:
        raise
    except Exception as err:
        raise RecordingError(
            f"{path}: topic {topic} breaks off after {len(stamps)} messages "
            f"({type(err).__name__}: {err}): a truncated or corrupt bag?"
        ) from None
    s = _increasing(path, "image", topic, stamps)
    if size is None:
        raise RecordingError(f"{path}: image topic {topic} has no message")
    return s, np.asarray(times, dtype=np.int64), size, frame_id


def _camera_info(path: Path, reader: AnyReader, topics: dict, image_topic: str,
                 given: str | None) -> tuple[str, dict[str, Any]]:  # fmt: skip
    if not given:
        ns = image_topic.rsplit("/", 1)[0]
        cand = f"{ns}/camera_info"
        if cand in topics and topics[cand][0] == CAMERA_INFO:
            given = cand
    topic = _pick(path, topics, (CAMERA_INFO,), given, "camera_info_topic")
    conns = [c for c in reader.connections if c.topic == topic]
    for c, _, raw in reader.messages(connections=conns):
        m = reader.deserialize(raw, c.msgtype)
        try:
            return topic, camera_info_fields(m)
        except BagMessageError as err:
            raise RecordingError(f"{path}: {topic}: {err}") from None
    raise RecordingError(f"{path}: {topic} has no message")


def _find_camchain(path: Path) -> Path | None:
    folder = path.parent
    found = sorted(folder.glob("*camchain*.yaml"))
    if path.is_dir():
        found += sorted(path.glob("*camchain*.yaml"))
    if len(found) > 1:
        raise RecordingError(
            f"{path}: several camchain files beside the bag ({', '.join(p.name for p in found)}); "
            "choose one with calib=<file>"
        )
    return found[0] if found else None


class BagFrames:
    """The frames of one image topic (a :class:`~src.formats.recording.FrameSource`): frame
    ``i`` is the image message stamped ``frame_ns[i]``, found from its bag time ``times[i]``."""

    def __init__(self, path: Path, topic: str, frame_ns: np.ndarray, times: np.ndarray,
                 size: tuple[int, int]) -> None:  # fmt: skip
        self.path, self.topic = Path(path), topic
        self.frame_ns, self.times = frame_ns, times
        self.size = size
        self._lock = threading.Lock()
        self._reader: AnyReader | None = None
        self._iter = None
        self._next = -1

    def _error(self, i: int, why: str) -> FrameReadError:
        return FrameReadError(
            f"{self.path}: {self.topic} frame {i} (stamp {int(self.frame_ns[i])} ns) {why}"
        )

    def _restart(self, i: int) -> None:
        if self._reader is None:
            try:
                self._reader = open_bag(self.path)
            except RecordingError as err:
                raise FrameReadError(str(err)) from None
        conns = [c for c in self._reader.connections if c.topic == self.topic]
        self._iter = self._reader.messages(connections=conns, start=int(self.times[i]))
        self._next = -1

    def read(self, i: int) -> np.ndarray:
        n = len(self.frame_ns)
        if not 0 <= i < n:
            raise IndexError(f"{self.path}: frame {i} out of range (0..{n - 1})")
        with self._lock:
            if self._iter is None or self._next != i:
                self._restart(i)
            want = int(self.frame_ns[i])
            while True:
                try:
                    c, _, raw = next(self._iter)
                    m = self._reader.deserialize(raw, c.msgtype)
                except StopIteration:
                    self._iter = None
                    raise self._error(i, "is missing: the bag ends before it") from None
                except Exception as err:
                    self._iter = None
                    raise self._error(i, f"cannot be read ({type(err).__name__}: {err})") from None
                stamp = stamp_ns(m.header)
                if stamp == want:
                    break
                if stamp > want:
                    self._iter = None
                    raise self._error(i, "is missing (the bag changed since it was indexed)")
            self._next = i + 1
            try:
                image = gray_from_message(m, c.msgtype)
            except BagMessageError as err:
                raise self._error(i, str(err)) from None
        w, h = self.size
        if image.shape != (h, w):
            raise self._error(i, f"is {image.shape[1]}x{image.shape[0]}, the camera {w}x{h}")
        return image

    def close(self) -> None:
        with self._lock:
            if self._reader is not None:
                self._reader.close()
            self._reader, self._iter, self._next = None, None, -1


def read_bag_recording(
    path: str | Path,
    image_topic: str | None = None,
    imu_topic: str | None = None,
    camera_info_topic: str | None = None,
    calib: str | Path | None = None,
) -> Recording:
    """Read a ROS 1 / ROS 2 / MCAP bag (see the module docstring).

    Raises:
        RecordingError: not a bag, corrupt or truncated, a topic missing or ambiguous (the
            message lists the topics), stamps that go backwards, an image encoding or camera
            model not supported, a calibration that does not fit the images.
    """
    path = Path(path).expanduser()
    kind = bag_kind(path)
    if kind is None:
        raise RecordingError(f"input={path}: not a ROS bag (.bag, a ROS 2 bag folder, .db3, .mcap)")
    reader = open_bag(path)
    try:
        topics = bag_topics(reader)
        img_topic = _pick(path, topics, IMAGE_TYPES, image_topic, "image_topic")
        imu = None
        imu_found = [t for t, (k, n) in topics.items() if k == IMU and n > 0]
        if imu_topic or imu_found:
            imu_t = _pick(path, topics, (IMU,), imu_topic, "imu_topic")
            imu = _read_imu(path, reader, imu_t)
        else:
            imu_t = None
        frame_ns, times, size, frame_id = _index_images(path, reader, img_topic)
        info: dict[str, Any] = {
            "bag_kind": kind,
            "image_topic": img_topic,
            "image_frame_id": frame_id,
            "imu_topic": imu_t,
            "topics": {t: {"type": k, "messages": n} for t, (k, n) in sorted(topics.items())},
        }
        chain = Path(calib).expanduser() if calib else _find_camchain(path)
        if chain is not None:
            doc = read_camchain(chain)
            block = camchain_block_of_topic(chain, doc, img_topic)
            cam = camera_from_camchain(chain, doc, block)
            info["calibration"] = f"{block} of {chain}"
        else:
            ci_topic, fields = _camera_info(path, reader, topics, img_topic, camera_info_topic)
            check_camera_model(path, ci_topic, fields["distortion_model"], fields["distortion"])
            cam = RsCamera(
                intrinsics=fields["intrinsics"],
                distortion_model=fields["distortion_model"],
                distortion=fields["distortion"],
                resolution=fields["resolution"],
                T_cam_imu=None,
                timeshift_cam_imu_s=0.0,
                row_delay_s=None,
                source=path,
                row_delay_source="",
            )
            info["calibration"] = f"CameraInfo on {ci_topic}"
            info["camera_info_topic"] = ci_topic
            log.warning(
                f"{path}: calibration from the CameraInfo on {ci_topic}: it has no camera-IMU "
                "rotation (give T_cam_imu=[[...4x4...]]) nor readout (readout_s=...), and no "
                "camera-IMU time offset (timeshift_cam_imu=...; 0 assumed)"
            )
        if tuple(cam.resolution) != tuple(size):
            raise RecordingError(
                f"{cam.source}: the calibration is {cam.resolution[0]}x{cam.resolution[1]}, the "
                f"images on {img_topic} are {size[0]}x{size[1]}"
            )
    finally:
        reader.close()
    return Recording(
        root=path,
        format=kind,
        camera=cam,
        camera_name=img_topic,
        frame_ns=frame_ns,
        images=[],
        imu=imu,
        exposure_ms=None,
        stamp_row="first",
        frames_source=path,
        truth=truth_dir(path.parent),
        frames=BagFrames(path, img_topic, frame_ns, times, size),
        info=info,
    )
