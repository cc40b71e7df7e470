"""A TUM-RS ``dso/`` export read as a recording to correct (no GS camera, no mocap needed).

Needs ``dso/camchain.yaml`` (its ``cam1`` block: the rolling-shutter camera) and
``dso/cam1/images/<ns>.png``; ``dso/imu.txt`` when the method uses the IMU. ``dso/cam0/times.txt``
(or ``dso/cam1/times.txt``), when present, must list exactly the cam1 images and gives their
exposure times; ``cam0/images`` and ``gt_imu.csv`` are not read. The parts are those of the
processing's reader (``src.data.tumrs.reader``), so both time a recording alike: the readout is
the camchain's ``line_delay`` / ``row_delay_s`` / ``readout_s`` when it has one, else the TUM-RS
sensor's (:func:`src.data.tumrs.reader.tumrs_camera`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from src.data.tumrs.reader import list_images, read_frame_list, tumrs_camera
from src.formats.kalibr import camera_from_camchain, read_camchain
from src.formats.recording import ImuSamples, Recording, RecordingError, split_root, truth_dir
from src.formats.textio import read_table

__all__ = ["dso_paths", "read_tumrs_recording"]


def dso_paths(path: str | Path) -> tuple[Path, Path]:
    """``(sequence folder, dso folder)`` of ``dataset-seqN`` or of its ``dso``."""
    return split_root(Path(path), "dso", "TUM-RS layout: dataset-seqN/dso/...")


def read_tumrs_recording(path: str | Path) -> Recording:
    """Read the RS camera stream of a TUM-RS ``dso/`` export (see the module docstring).

    Raises:
        RecordingError: missing folders or files, malformed content (file:line), a frame list
            that differs from the images.
    """
    seq, dso = dso_paths(path)
    calib = dso / "camchain.yaml"
    cam = tumrs_camera(camera_from_camchain(calib, read_camchain(calib), "cam1"))
    folder = dso / "cam1" / "images"
    try:
        images = list_images(folder, RecordingError)
    except FileNotFoundError as err:
        raise RecordingError(str(err)) from None
    if not images:
        raise RecordingError(f"{folder}: no <ns>.png image")
    frame_ns = np.array(sorted(images), dtype=np.int64)
    exposure = None
    frames_source = folder
    for times_path in (dso / "cam1" / "times.txt", dso / "cam0" / "times.txt"):
        if times_path.is_file():
            frame_ns, exposure = read_frame_list(times_path, images, "cam1 images", RecordingError)
            frames_source = times_path
            break
    imu_path = dso / "imu.txt"
    imu = None
    if imu_path.is_file():
        table = read_table(imu_path, 7, error_cls=RecordingError)
        imu = ImuSamples(table.ns, table.values[:, :3].copy(), table.values[:, 3:].copy(), imu_path)
    return Recording(
        root=seq,
        format="tumrs",
        camera=cam,
        camera_name="cam1",
        frame_ns=frame_ns,
        images=[images[int(t)] for t in frame_ns],
        imu=imu,
        exposure_ms=exposure,
        stamp_row="first",
        frames_source=frames_source,
        truth=truth_dir(seq),
    )
