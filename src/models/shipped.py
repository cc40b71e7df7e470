"""The pretrained networks that ship with the project (``src/models/weights/``, docs/model-card.md).

Three checkpoints, trained on the simulated rigs of ``conf/data/sim_rigs.yaml`` for any camera:

- ``shipped:depth``: FastDepthNet with a canonical-camera output (``canonical_focal_px``);
- ``shipped:pose``: ImuWindowPoseNet, the IMU from 0.5 s before to 0.5 s after each frame
  (offline);
- ``shipped:pose_causal``: ImuWindowPoseNet, the 0.5 s before each frame only (streaming,
  ``export=rosbag`` while recording).

Every option that takes a checkpoint (``pose_ckpt=``, ``depth_ckpt=``, ``ckpt=``) takes these
names; ``python -m src.correct method=network`` with neither checkpoint given uses
``shipped:pose`` and ``shipped:depth`` and says so. ``weights/shipped.json`` records how each file
was made (command, commit, machine, data, metrics) and its SHA-256, checked on load so that a
truncated or replaced file is refused by name. ``python -m src.bench target=shipped`` trains them,
writes them here and measures them on held-out rigs (docs/results/shipped.md).
"""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

from src.utils.errors import UserError
from src.utils.io import file_sha256

__all__ = ["PREFIX", "SHIPPED", "WEIGHTS_DIR", "is_shipped", "manifest", "shipped_path"]

WEIGHTS_DIR = Path(__file__).parent / "weights"
PREFIX = "shipped:"
# name -> (file, kind, what it is)
SHIPPED: dict[str, tuple[str, str, str]] = {
    "depth": ("depth.ckpt", "depth", "FastDepthNet for any camera (canonical focal length)"),
    "pose": ("pose.ckpt", "pose", "ImuWindowPoseNet, IMU +-0.5 s around the frame (offline)"),
    "pose_causal": ("pose_causal.ckpt", "pose", "ImuWindowPoseNet, the past 0.5 s (causal)"),
}
MANIFEST = "shipped.json"


def is_shipped(value: Any) -> bool:
    """``value`` names a shipped network (``shipped:<name>``)."""
    return isinstance(value, str) and value.startswith(PREFIX)


def manifest() -> dict[str, Any]:
    """``weights/shipped.json``: per name its file, SHA-256 and provenance ({} when absent)."""
    path = WEIGHTS_DIR / MANIFEST
    if not path.is_file():
        return {}
    return json.loads(path.read_text())


def shipped_path(value: str, arg: str, kind: str | None = None) -> Path:
    """The file of ``shipped:<name>``, checked against the manifest.

    Args:
        value: ``shipped:depth``, ``shipped:pose`` or ``shipped:pose_causal``.
        arg: the option it came from (``pose_ckpt``), for messages.
        kind: ``"pose"`` / ``"depth"`` when the option needs one.

    Raises:
        UserError: an unknown name, a name of the wrong kind, a missing file or one whose
            SHA-256 is not the manifest's (truncated, replaced).
    """
    name = value[len(PREFIX) :]
    if name not in SHIPPED:
        raise UserError(f"{arg}={value}: no such shipped network (known: "
                        f"{', '.join(PREFIX + n for n in SHIPPED)})")  # fmt: skip
    file, net_kind, what = SHIPPED[name]
    if kind is not None and net_kind != kind:
        raise UserError(f"{arg}={value} is a {net_kind} network ({what}); {arg} needs a "
                        f"{kind} network")  # fmt: skip
    path = WEIGHTS_DIR / file
    entry = manifest().get(name)
    if not path.is_file() or entry is None:
        raise UserError(
            f"{arg}={value}: {path} or its entry in {WEIGHTS_DIR / MANIFEST} is missing (a "
            "checkout without the shipped weights; python -m src.bench target=shipped makes them)"
        )
    if file_sha256(path) != entry["sha256"]:
        raise UserError(
            f"{arg}={value}: {path} is not the file {WEIGHTS_DIR / MANIFEST} lists (SHA-256 "
            f"differs: truncated or replaced); restore it (git checkout -- {path.name}) or "
            "retrain (python -m src.bench target=shipped)"
        )
    return path
