"""What ``src.correct`` writes besides the frames: the output camera, the frame times, the side by
side video and the corrected sequence in the layouts SLAM systems read.

- ``camera.yaml``: the output pinhole camera as a Kalibr camchain block (``cam0``: intrinsics,
  resolution, no distortion, the input's ``T_cam_imu``; a global-shutter camera now, so no
  ``line_delay``); the IMU time shift is 0 because the exports below move the IMU to the camera's
  clock;
- ``times.txt``: ``<ns> <seconds>`` of every corrected frame (its reference row's capture time,
  camera clock), one ``#`` header line;
- ``video.mp4`` (``video=true``): RS input | corrected, side by side;
- ``export=euroc``: ``euroc/mav0/cam0/data/<ns>.png`` + ``data.csv`` + ``sensor.yaml``,
  ``euroc/mav0/imu0/data.csv`` (the recording's IMU, stamps moved to the camera clock,
  ``t_cam = t_imu - timeshift_cam_imu``) and ``euroc/camchain-imucam.yaml`` (= ``camera.yaml``):
  ready for VINS-Mono / ORB-SLAM3 / OKVIS;
- ``export=dso``: ``dso/images``, ``dso/times.txt``, ``dso/camera.txt``
  (``src.odometry.dso_export``).
"""

from __future__ import annotations

import os
from collections.abc import Sequence
from dataclasses import replace
from pathlib import Path

import cv2
import numpy as np

from src.data.undistort import Undistortion
from src.formats.euroc import images_csv_text, imu_csv_text, sensor_yaml_text
from src.formats.kalibr import camchain_block, kalibr_camchain_text
from src.formats.recording import Recording, RsCamera
from src.formats.textio import format_time
from src.inference.file_exports import FILE_EXPORTS
from src.inference.outdir import frame_path
from src.inference.stream import FrameResult
from src.odometry.dso_export import export_dso_sequence
from src.utils.io import atomic_write, link_or_copy, temp_path

__all__ = [
    "EXPORTS",
    "SideBySideVideo",
    "export_dso",
    "export_euroc",
    "output_camera",
    "write_camera_yaml",
    "write_times",
]

EXPORTS = ("euroc", "dso", *FILE_EXPORTS)


def output_camera(rec: Recording, undist: Undistortion) -> RsCamera:
    """The corrected frames' camera: pinhole, no distortion, a global shutter, on the camera's
    clock (``timeshift 0``: the exports put the IMU on that clock)."""
    return replace(
        rec.camera,
        intrinsics=np.asarray(undist.intrinsics, dtype=np.float64),
        distortion_model="none",
        distortion=np.zeros(0),
        resolution=tuple(undist.size),
        timeshift_cam_imu_s=0.0,
        row_delay_s=None,
    )


def write_camera_yaml(path: Path, camera: RsCamera) -> None:
    """``camera.yaml``: a Kalibr camchain with the one block ``cam0``."""
    atomic_write(path, kalibr_camchain_text({"cam0": camchain_block(camera)}))


def write_times(path: Path, out_ns: Sequence[int]) -> None:
    """``times.txt``: ``<ns> <seconds>`` per corrected frame."""
    lines = ["# timestamp[ns] timestamp[s] (capture time of the reference row, camera clock)"]
    lines += [f"{int(t)} {format_time(int(t), 's')}" for t in out_ns]
    atomic_write(path, "\n".join(lines) + "\n")


class SideBySideVideo:
    """An MP4 (``mp4v``) of RS input | corrected, written under a temporary name (opened at the
    first frame, after the run has swept stray temporary files) and renamed by :meth:`close`;
    a run that ends with an error calls :meth:`abort`, which deletes it: no half-written video
    is left, under either name."""

    def __init__(self, path: Path, size: tuple[int, int], fps: float) -> None:
        self.path = Path(path)
        self.tmp = temp_path(self.path, keep_suffix=True)  # OpenCV picks the format by suffix
        self.size, self.fps = size, float(fps)
        self.writer: cv2.VideoWriter | None = None
        self.frames = 0

    def __call__(self, frame: FrameResult) -> None:
        if self.writer is None:
            w, h = self.size
            fourcc = cv2.VideoWriter_fourcc(*"mp4v")
            self.writer = cv2.VideoWriter(str(self.tmp), fourcc, self.fps, (2 * w, h))
            if not self.writer.isOpened():
                raise RuntimeError(f"{self.tmp}: OpenCV cannot write MP4 (mp4v) here")
        pair = np.concatenate([frame.rs, frame.corrected], axis=1)
        self.writer.write(pair if pair.ndim == 3 else cv2.cvtColor(pair, cv2.COLOR_GRAY2BGR))
        self.frames += 1

    def close(self) -> Path | None:
        """Finish the file; None when no frame came."""
        if self.writer is None:
            return None
        self.writer.release()
        self.writer = None
        os.replace(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        """Drop the unfinished video (its temporary file); a finished ``video.mp4`` of an
        earlier run stays."""
        if self.writer is not None:
            self.writer.release()
            self.writer = None
        self.tmp.unlink(missing_ok=True)


def export_dso(out_dir: Path, out_ns: Sequence[int], undist: Undistortion) -> Path:
    """The corrected frames in DSO's layout under ``out_dir/dso``."""
    stamps = (np.asarray(out_ns, dtype=np.int64) - int(out_ns[0])).astype(np.float64) * 1e-9
    stamps += int(out_ns[0]) * 1e-9
    frames = [frame_path(out_dir, t) for t in out_ns]  # linked, not re-encoded
    return export_dso_sequence(out_dir / "dso", frames, stamps, undist.intrinsics, undist.size)


def export_euroc(
    out_dir: Path, out_ns: Sequence[int], rec: Recording, camera: RsCamera, fps: float
) -> Path:
    """The corrected frames, the IMU (on the camera clock) and the calibration in the EuRoC /
    ASL layout under ``out_dir/euroc`` (module docstring). Frames are hard links of
    ``frames/<ns>.png`` where the file system allows, else copies."""
    root = out_dir / "euroc"
    cam_dir = root / "mav0" / "cam0"
    data = cam_dir / "data"
    data.mkdir(parents=True, exist_ok=True)
    for t in out_ns:
        # data.csv names each image by its stamp (src.formats.euroc.images_csv_text)
        src, dst = frame_path(out_dir, t), data / f"{int(t)}.png"
        if not dst.is_file():
            link_or_copy(src, dst)
    atomic_write(cam_dir / "data.csv", images_csv_text(np.asarray(out_ns, dtype=np.int64)))
    atomic_write(
        cam_dir / "sensor.yaml",
        sensor_yaml_text(camera, fps, "rolling-shutter frames corrected by src.correct"),
    )
    if rec.imu is not None:
        shift_ns = round(rec.camera.timeshift_cam_imu_s * 1e9)
        imu_dir = root / "mav0" / "imu0"
        imu_dir.mkdir(parents=True, exist_ok=True)
        atomic_write(
            imu_dir / "data.csv", imu_csv_text(rec.imu.ns - shift_ns, rec.imu.gyro, rec.imu.acc)
        )
    write_camera_yaml(root / "camchain-imucam.yaml", camera)
    return root
