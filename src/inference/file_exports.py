"""The hooks of ``src.correct`` for camera files: the exports that write files of those kinds
(:func:`export_files`: ``export=rosbag|rosbag1|rosbag2|mcap``, ``src.inference.bag_export``,
after the stream; ``export=video`` is encoded during it, by
``src.inference.video_export.CorrectedVideo``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Any

from src.formats.recording import Recording, RsCamera
from src.inference.bag_export import BAG_EXPORTS, export_rosbag

__all__ = ["FILE_EXPORTS", "export_files"]

FILE_EXPORTS = (*BAG_EXPORTS, "video")


def export_files(
    exports: list[str],
    out: Path,
    result: dict[str, Any],
    rec: Recording,
    camera: RsCamera,
) -> dict[str, str]:
    """Write the bag exports asked for; returns ``{export: path}``. The time each takes goes
    into ``result["seconds"]["bag_write"]`` and its frames/s into ``result["fps"]``."""
    written: dict[str, str] = {}
    out_ns = result["out_ns"]
    if not out_ns:
        return written
    for name in exports:
        if name not in BAG_EXPORTS:
            continue
        t0 = time.perf_counter()
        path = export_rosbag(out, out_ns, rec, camera, name)
        seconds = time.perf_counter() - t0
        written[name] = str(path)
        result["seconds"]["bag_write"] = result["seconds"].get("bag_write", 0.0) + seconds
        result["fps"]["bag_write"] = len(out_ns) / result["seconds"]["bag_write"]
    return written
