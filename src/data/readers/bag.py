"""What the three bag readers share (``rosbag1``, ``rosbag2``, ``mcap``, each read by
``src.data.rosbag.reader``): their options, the detection by content (a file's magic bytes, a
ROS 2 bag folder, or a folder holding exactly one bag, as ``python -m src.simulate
format=rosbag1|rosbag2|mcap`` writes it)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import yaml

from src.data.readers import Reader
from src.formats.recording import RecordingError

__all__ = ["BagOptions", "bag_reader", "bags_in"]


@dataclass(frozen=True)
class BagOptions:
    """The topics (null: the only one of its kind); ``calib``: a Kalibr camchain (default the one
    beside the bag, else the CameraInfo), whose block is the one whose ``rostopic`` is the image
    topic."""

    image_topic: str | None = None
    imu_topic: str | None = None
    camera_info_topic: str | None = None
    calib: str | None = None


def bags_in(folder: Path) -> list[Path]:
    """The bags directly in ``folder`` (hidden entries and the simulator's ``sim/`` skipped)."""
    from src.formats.rosbag import bag_kind

    return [
        p
        for p in sorted(folder.iterdir())
        if not p.name.startswith(".") and p.name != "sim" and bag_kind(p) is not None
    ]


def _missing_storage(folder: Path) -> str | None:
    """What a ROS 2 bag folder (``metadata.yaml``) lacks, or None."""
    meta = folder / "metadata.yaml"
    if not meta.is_file():
        return None
    try:
        info = (yaml.safe_load(meta.read_text(encoding="utf-8")) or {}).get(
            "rosbag2_bagfile_information", {}
        )
    except (yaml.YAMLError, AttributeError, UnicodeDecodeError):
        return f"{meta} is not a ROS 2 bag's metadata (unparsable)"
    files = list(info.get("relative_file_paths") or [])
    missing = [f for f in files if not (folder / str(f)).is_file()]
    storage = info.get("storage_identifier", "?")
    if missing or not files:
        return (
            f"a ROS 2 bag folder ({storage} storage) whose metadata.yaml lists "
            f"{files or 'no data file'}; missing: {missing or files}"
        )
    return f"a ROS 2 bag folder whose data files ({files}) are neither sqlite3 nor MCAP"


def _detect(kind: str, path: Path) -> Path | None:
    from src.formats.rosbag import bag_kind  # rosbags' type store: loaded when asked

    found = bag_kind(path)
    if found is not None or not path.is_dir():
        return path if found == kind else None
    if (why := _missing_storage(path)) is not None:
        raise RecordingError(f"input={path}: {why}")
    bags = bags_in(path)
    if not bags:  # a ROS 2 bag folder inside, without its data file
        for sub in sorted(p for p in path.iterdir() if p.is_dir()):
            if (why := _missing_storage(sub)) is not None:
                raise RecordingError(f"input={path}: {sub.name}/ is {why}")
    if len(bags) > 1:
        raise RecordingError(
            f"input={path}: {len(bags)} bags in the folder ({', '.join(b.name for b in bags)}); "
            "give one as input="
        )
    return bags[0] if bags and bag_kind(bags[0]) == kind else None


def _open(path: Path, options: BagOptions):
    from src.data.rosbag.reader import read_bag_recording

    return read_bag_recording(
        path,
        image_topic=options.image_topic,
        imu_topic=options.imu_topic,
        camera_info_topic=options.camera_info_topic,
        calib=options.calib,
    )


def bag_reader(kind: str, looks_for: str) -> Reader:
    """The reader of bags of ``kind`` (its ``open`` refuses a bag of another kind)."""

    def open_kind(path: Path, options: BagOptions):
        rec = _open(path, options)
        if rec.format != kind:
            rec.close()
            raise RecordingError(f"input={path}: format={kind}, but the file is a {rec.format}")
        return rec

    return Reader(kind, BagOptions, looks_for, lambda p, o: _detect(kind, p), open_kind)
