"""A WHU-style sequence read as a recording to correct: only the RS images, the frame list, the
IMU and the calibration of its ``WhuLayout`` are read (GS images and ground truth may be absent).

The layout (``conf/data/whu.yaml`` key ``layout``) says where each item is; the calibration gives
the row delay (``row_delay``, in ``row_delay_unit``) and the equidistant lens. Every file is read
by the parts of the processing's reader (``src.data.whu.reader``), so both read a sequence alike.
"""

from __future__ import annotations

from pathlib import Path

from src.data.whu.reader import (
    check_frames_listed,
    imu_of,
    list_images,
    read_calib,
    read_layout_table,
)
from src.formats.recording import (
    ImuSamples,
    Recording,
    RecordingError,
    camera_from_calib,
    truth_dir,
)
from src.formats.whu import load_layout

__all__ = ["read_whu_recording"]


def read_whu_recording(path: str | Path, layout=None) -> Recording:
    """Read the RS stream of one WHU-style sequence folder.

    Raises:
        RecordingError: missing folders or files, malformed content (file:line), listed frames
            without an image.
    """
    lay = load_layout(layout)
    root = Path(path)
    calib_path = root / lay.calib_file
    try:
        camera, row_delay = read_calib(calib_path, lay, RecordingError)
        frames = read_layout_table(root, lay, "frames", RecordingError)
        images = list_images(root / lay.rs_images, lay, RecordingError)
        imu = None
        if (root / lay.imu_file).is_file():
            table = read_layout_table(root, lay, "imu", RecordingError)
            gyro, acc = imu_of(table, lay)
            imu = ImuSamples(ns=table.ns, gyro=gyro, acc=acc, source=root / lay.imu_file)
    except FileNotFoundError as err:
        raise RecordingError(str(err)) from None
    check_frames_listed(root, lay, frames, images, RecordingError, extra_ok=True)
    cam = camera_from_calib(
        camera, row_delay, calib_path, f"{lay.calib_key('row_delay')} in {lay.calib_file}"
    )
    return Recording(
        root=root,
        format="whu",
        camera=cam,
        camera_name="cam",
        frame_ns=frames.ns,
        images=[images[int(t)] for t in frames.ns],
        imu=imu,
        exposure_ms=None,
        stamp_row="first",
        frames_source=root / lay.frames_file,
        truth=truth_dir(root),
    )
