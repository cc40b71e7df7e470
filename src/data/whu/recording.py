"""A WHU-style sequence read as a recording to correct: only the RS images, the frame list, the
IMU and the calibration of its ``WhuLayout`` are read (GS images and ground truth may be absent).

The layout (``conf/data/whu.yaml`` key ``layout``) says where each item is; the calibration gives
the row delay (``row_delay``, in ``row_delay_unit``) and the equidistant lens.
"""

from __future__ import annotations

from pathlib import Path

from src.formats.recording import ImuSamples, Recording, RecordingError, camera_from_calib, truth_dir
from src.formats.textio import RawFormatError, read_table, time_parser
from src.formats.whu import load_layout
from src.data.whu.reader import _calib, _columns, _list_images

__all__ = ["read_whu_recording"]


def read_whu_recording(path: str | Path, layout=None) -> Recording:
    """Read the RS stream of one WHU-style sequence folder.

    Raises:
        RecordingError: missing folders or files, malformed content (file:line), frames and
            images that differ.
    """
    lay = load_layout(layout)
    root = Path(path)
    try:
        calib_path = root / lay.calib_file
        camera, row_delay = _calib(calib_path, lay)
        parse = time_parser(lay.time_unit)
        common = dict(
            delimiter=lay.split, comment=lay.comment, parse_time=parse, error_cls=RecordingError
        )
        frames_path = root / lay.frames_file
        skip = tuple(i for i, c in enumerate(lay.frames_columns) if c == "_")
        frames = read_table(frames_path, len(lay.frames_columns), ignore=skip, **common)
        images = _list_images(root / lay.rs_images, lay, parse)
        imu_path = root / lay.imu_file
        imu = None
        if imu_path.is_file():
            skip = tuple(i for i, c in enumerate(lay.imu_columns) if c == "_")
            table = read_table(imu_path, len(lay.imu_columns), ignore=skip, **common)
            imu = ImuSamples(
                ns=table.ns,
                gyro=_columns(table, lay.imu_columns, ("wx", "wy", "wz")) * lay.gyro_scale,
                acc=_columns(table, lay.imu_columns, ("ax", "ay", "az")) * lay.acc_scale,
                source=imu_path,
            )
    except (RawFormatError, FileNotFoundError) as err:
        raise RecordingError(str(err)) from None
    listed = set(frames.ns.tolist())
    missing = sorted(listed - images.keys())
    if missing:
        shown = ", ".join(str(t) for t in missing[:5])
        raise RecordingError(
            f"{frames_path}: {len(missing)} listed frames have no image in "
            f"{root / lay.rs_images} (ns: {shown})"
        )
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
        frames_source=frames_path,
        truth=truth_dir(root),
    )
