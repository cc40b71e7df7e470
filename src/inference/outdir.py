"""The ``out_dir`` of ``python -m src.correct``: one run at a time, and a resume that never keeps a
stale frame.

- **Lock**: a run holds an exclusive lock on ``out_dir/.correct.lock`` (:class:`OutDirLock`, a
  ``src.utils.io.FolderLock``: the operating system's advisory ``flock``, which the kernel drops
  when the holder dies, however it dies); a second run into the same folder is refused with the
  holder's pid. The lock file stays behind, emptied; the pid left in it by a killed run is
  reported as a stale lock and taken over.
- **Resume key** (``settings.json``, :func:`resume_key`): everything that changes an output
  frame: the method and its options, the networks' content (sha256 of each file, the backend,
  device and autocast), the output camera, the calibration as read (intrinsics, distortion,
  resolution, ``T_cam_imu``, time shift, row delay), a digest of the IMU samples and of the frame
  stamps, and the identity of every file the frames are read from (:func:`input_files`). Batch
  size, threads, ``max_frames`` and the progress bar change no frame and are not part of it.
- **Input files** are identified by their size and modification time in nanoseconds, not by
  their content (reading every image of a long recording before the first frame would cost as
  much as correcting it): the images of a folder layout one by one, a recording held in one
  container file (a video, a bag) by that file. Rewriting or touching a file counts as a change;
  a copy that does not keep the times (``cp`` without ``-p``) does too; rewriting a file with
  the same size inside the file system's time resolution would go unnoticed.
- A rerun whose key differs is refused with the names of what changed; a changed input file
  only matters for the frames already corrected from it (the message names them).
  ``overwrite=true`` deletes what an earlier run wrote (:data:`RUN_OUTPUTS`) and starts afresh.
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from collections.abc import Iterable
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from src.utils.errors import UserError
from src.utils.io import TMP_MARK, FolderLock, file_sha256, save_json_atomic

if TYPE_CHECKING:  # light at run time: src/correct.py checks out_dir before heavy imports
    from src.data.undistort import Undistortion
    from src.formats.recording import Recording

__all__ = [
    "INPUT_RULE",
    "LOCK_FILE",
    "RUN_OUTPUTS",
    "SETTINGS_FILE",
    "SETTINGS_VERSION",
    "VIDEO_NAME",
    "OutDirError",
    "OutDirLock",
    "check_ours",
    "check_out_dir",
    "check_resume",
    "clear_outputs",
    "frame_path",
    "input_files",
    "prepare_out_dir",
    "resume_key",
]

SETTINGS_FILE = "settings.json"
SETTINGS_VERSION = 2
LOCK_FILE = ".correct.lock"
VIDEO_NAME = "corrected.mp4"  # export=video (src.inference.video_export)
# frames/<stamp>.png: the stamp in nanoseconds, zero-padded to EuRoC's 19 digits, so that name
# order is time order
FRAME_DIGITS = 19
INPUT_RULE = "size+mtime_ns"
# what a run writes into out_dir (deleted by overwrite=true); a new writer adds its name here
RUN_OUTPUTS = (
    "frames",
    SETTINGS_FILE,
    "summary.json",
    "times.txt",
    "camera.yaml",
    "video.mp4",
    "euroc",
    "dso",
    "rosbag",  # export=rosbag|rosbag1|rosbag2|mcap (src.inference.bag_export)
    VIDEO_NAME,  # export=video
)


class OutDirError(UserError):
    """``out_dir`` cannot be used (a file, locked by another run, holding other settings)."""


# ---------------------------------------------------------------------------------- the folder
def prepare_out_dir(path: str | Path) -> Path:
    """``path`` as a folder for the run (created with its parents).

    Raises:
        OutDirError: it (or a parent) is a file, or it cannot be created.
    """
    out = Path(path).expanduser()
    if out.exists() and not out.is_dir():
        raise OutDirError(f"out_dir={out} is a file; give a folder for the corrected frames")
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise OutDirError(f"out_dir={out}: cannot create the folder ({err.strerror})") from None
    return out


def check_out_dir(path: str | Path) -> Path:
    """Refuse an ``out_dir`` that cannot become a folder, before any work (nothing created);
    :func:`check_ours` checks what it holds."""
    out = Path(path).expanduser()
    for p in (out, *out.parents):
        if p.exists():
            if not p.is_dir():
                what = "is a file" if p == out else f"lies under the file {p}"
                raise OutDirError(f"out_dir={out} {what}; give a folder for the corrected frames")
            break
    return out


def check_ours(out: Path, overwrite: bool = False) -> None:
    """Refuse an existing ``out`` that is not ours, just before the run creates anything in it
    (after the input's own checks, so that a bad input is named first).

    Not ours: it holds files but no ``settings.json`` of an earlier run (only the lock file,
    temporary files and an empty ``frames/`` are left by a refused or killed run), unless
    ``overwrite``; an output name of :data:`RUN_OUTPUTS` that is a symbolic link or resolves
    outside ``out`` is refused always (a run would write through it).

    Raises:
        OutDirError: naming the path and what to do.
    """
    if not out.is_dir():
        return
    root = out.resolve()
    for name in RUN_OUTPUTS:
        p = out / name
        if p.is_symlink() or (p.exists() and not p.resolve().is_relative_to(root)):
            raise OutDirError(
                f"out_dir={out}: {p} is a symbolic link (to {os.readlink(p)}); a run writes "
                "only inside out_dir: remove the link or give another out_dir"
                if p.is_symlink()
                else f"out_dir={out}: {p} leads outside out_dir; give another out_dir"
            )
    if not overwrite and not _ours(out / SETTINGS_FILE):
        foreign = sorted(p.name for p in out.iterdir() if not _left_by_a_run(p))
        if foreign:
            shown = ", ".join(foreign[:4]) + (f" and {len(foreign) - 4} more" if len(foreign) > 4
                                              else "")  # fmt: skip
            raise OutDirError(
                f"out_dir={out} holds files no src.correct run wrote ({shown}; no "
                f"{SETTINGS_FILE} of an earlier run): give a new or empty folder, or "
                "overwrite=true to replace the run's outputs among them"
            )


def _ours(path: Path) -> bool:
    """``path`` is the ``settings.json`` of an earlier run (a JSON object; its version is
    :func:`check_resume`'s to check)."""
    try:
        return isinstance(json.loads(path.read_text(encoding="utf-8")), dict)
    except (OSError, ValueError, TypeError):
        return False


def _left_by_a_run(path: Path) -> bool:
    """What a refused or killed run may leave without ``settings.json``: its lock, temporary
    files, a ``frames/`` holding only temporary files."""
    if path.name == LOCK_FILE or TMP_MARK in path.name:
        return True
    if path.name == "frames" and path.is_dir() and not path.is_symlink():
        return all(TMP_MARK in f.name for f in path.iterdir())
    return False


def frame_path(out_dir: Path, ns: int) -> Path:
    """``out_dir/frames/<ns>.png`` of the corrected frame stamped ``ns`` (nanoseconds, padded to
    :data:`FRAME_DIGITS`)."""
    return out_dir / "frames" / f"{int(ns):0{FRAME_DIGITS}d}.png"


# ------------------------------------------------------------------------------------ the lock
class OutDirLock(FolderLock):
    """The exclusive lock of a run on ``out_dir`` (``out_dir/.correct.lock``, module docstring;
    ``src.utils.io.FolderLock``); a context manager.

    Raises (on enter):
        OutDirError: another process holds it; the message names its pid and start time.
    """

    def __init__(self, out_dir: str | Path) -> None:
        super().__init__(out_dir, LOCK_FILE, "out_dir", "another src.correct run", OutDirError)


def clear_outputs(out: Path) -> list[str]:
    """Delete what an earlier run wrote into ``out`` (:data:`RUN_OUTPUTS`); returns the names
    deleted. Only these names are touched; ``frames/`` loses only its ``<ns>.png`` files and
    temporary files (and goes when that empties it)."""
    gone = []
    for name in RUN_OUTPUTS:
        p = out / name
        if name == "frames" and p.is_dir():
            for f in p.iterdir():
                ours = (f.suffix == ".png" and f.stem.isdigit()) or TMP_MARK in f.name
                if f.is_file() and ours:
                    f.unlink()
            if not any(p.iterdir()):
                p.rmdir()
            gone.append(name)
        elif p.is_dir() and name in ("euroc", "dso"):
            shutil.rmtree(p)
            gone.append(name)
        elif p.is_file():
            p.unlink()
            gone.append(name)
    return gone


# ------------------------------------------------------------------------------ the resume key
def _array_sha256(*arrays: np.ndarray) -> str:
    h = hashlib.sha256()
    for a in arrays:
        a = np.ascontiguousarray(a)
        h.update(f"{a.dtype.str}{a.shape}".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _floats(x: Iterable[float] | None) -> list[float] | None:
    return None if x is None else [float(v) for v in np.asarray(x, dtype=np.float64).reshape(-1)]


def input_files(rec: Recording) -> list[Path]:
    """The files the frames of ``rec`` are read from, frame by frame (one image per frame for the
    folder layouts; a recording held in one container, a video or a bag file or a ROS 2 bag
    folder, lists that container for every frame)."""
    if rec.images:
        return [Path(p) for p in rec.images]
    return [Path(rec.frames_source)] * len(rec)


def _file_id(path: Path) -> list[int] | None:
    """``[size, mtime_ns]`` of a file; of a folder (a ROS 2 bag), the summed size and the latest
    modification of the files in it."""
    try:
        if path.is_dir():
            stats = [p.stat() for p in sorted(path.rglob("*")) if p.is_file()]
            return [
                sum(int(st.st_size) for st in stats),
                max((int(st.st_mtime_ns) for st in stats), default=0),
            ]
        st = path.stat()
    except OSError:
        return None
    return [int(st.st_size), int(st.st_mtime_ns)]


def _rel(path: Path, root: Path) -> str:
    try:
        return str(path.resolve().relative_to(root.resolve()))
    except ValueError:
        return str(path.resolve())


def resume_key(
    rec: Recording,
    undist: Undistortion,
    opts: Any,
    stamp_row: str,
    networks: dict[str, Any],
    needs_imu: bool,
    channels: int = 1,
) -> dict[str, Any]:
    """What decides the output frames (module docstring): a JSON-ready dict.

    Args:
        rec: the recording. undist: the resampling to the output camera.
        opts: the run's ``CorrectOptions``. stamp_row: the stamp convention the plan used.
        networks: ``{"pose": Network | None, "depth": Network | None}``.
        needs_imu: the method reads the IMU (else the IMU is not part of the key).
        channels: 1 grey output frames, 3 colour.
    """
    cam = rec.camera
    nets = {
        kind: None
        if n is None
        else {
            "sha256": file_sha256(n.path),
            "backend": n.backend,
            "autocast": n.autocast if n.backend == "torch" else None,
        }
        for kind, n in networks.items()
    }
    imu = None
    if needs_imu and rec.imu is not None:
        digest = _array_sha256(rec.imu.ns, rec.imu.gyro, rec.imu.acc)
        imu = {"samples": len(rec.imu.ns), "sha256": digest}
    return {
        "method": opts.method,
        "options": {
            "stamp_row": stamp_row,
            "ref_row": opts.ref_row,
            "iters": int(opts.iters),
            "max_imu_gap_s": float(opts.max_imu_gap_s),
            "exposure_ms": None if opts.exposure_ms is None else float(opts.exposure_ms),
            "device": str(opts.device),
            **({"channels": 3} if channels == 3 else {}),  # a grey run's key as before
        },
        "networks": nets,
        "output_camera": {"size": list(undist.size), "intrinsics": _floats(undist.intrinsics)},
        "calibration": {
            "intrinsics": _floats(cam.intrinsics),
            "distortion_model": cam.distortion_model,
            "distortion": _floats(cam.distortion),
            "resolution": [int(x) for x in cam.resolution],
            "T_cam_imu": None if cam.T_cam_imu is None else _floats(cam.T_cam_imu),
            "timeshift_cam_imu_s": float(cam.timeshift_cam_imu_s),
            "row_delay_s": None if cam.row_delay_s is None else float(cam.row_delay_s),
            "readout_direction": cam.readout_direction,
        },
        "imu": imu,
        "frame_stamps": _array_sha256(np.asarray(rec.frame_ns, dtype=np.int64)),
    }


_WHAT = {
    "method": "the method",
    "options": "an option",
    "networks": "a network",
    "output_camera": "the output camera",
    "calibration": "the calibration",
    "imu": "the IMU samples",
    "frame_stamps": "the frame stamps",
}


def _diff(old: Any, new: Any, prefix: str = "") -> list[str]:
    if isinstance(old, dict) and isinstance(new, dict):
        out = []
        for k in sorted(set(old) | set(new)):
            out += _diff(old.get(k), new.get(k), f"{prefix}{k}.")
        return out
    return [] if old == new else [prefix.rstrip(".")]


def check_resume(
    out: Path,
    key: dict[str, Any],
    files: list[Path],
    done: Iterable[int],
    root: Path,
    info: dict[str, Any] | None = None,
) -> None:
    """Refuse to resume into ``out`` unless its ``settings.json`` matches ``key`` and the input
    files of the frames already there (``done``: their frame indices) are unchanged; then
    (re)write ``settings.json`` with the identities of all input files.

    Args:
        out: the run folder. key: :func:`resume_key`. files: :func:`input_files` (per frame).
        done: frames whose output exists. root: the recording's folder (input files are named
            relative to it). info: written beside the key, not compared (paths, for people).

    Raises:
        OutDirError: naming what changed and how to redo (``overwrite=true``).
    """
    done = set(done)
    path = out / SETTINGS_FILE
    redo = "use overwrite=true to correct them again, or another out_dir"
    ids = {_rel(p, root): _file_id(p) for p in dict.fromkeys(files)}
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except ValueError:
            old = {}
        if old.get("version") != SETTINGS_VERSION:
            raise OutDirError(
                f"{out} holds frames of an earlier src.correct ({path} has no settings version "
                f"{SETTINGS_VERSION}: what made them cannot be checked); {redo}"
            )
        changed = _diff(old.get("key"), json.loads(json.dumps(key)))
        if changed:
            what = sorted({_WHAT.get(c.split(".")[0], c) for c in changed})
            raise OutDirError(
                f"{out} holds frames corrected with other settings: {', '.join(what)} changed "
                f"({', '.join(changed)}; see {path}); {redo}"
            )
        old_ids = (old.get("inputs") or {}).get("files") or {}
        stale = []
        for i in sorted(done):
            name = _rel(files[i], root)
            if name in old_ids and old_ids[name] != ids.get(name):
                stale.append(name)
        if stale:
            names = ", ".join(stale[:3]) + (f" and {len(stale) - 3} more" if len(stale) > 3 else "")
            raise OutDirError(
                f"{out}: {len(stale)} input file(s) changed since their frames were corrected "
                f"({names}: other size or modification time); {redo}"
            )
        ids = {**old_ids, **ids}
    elif done:
        raise OutDirError(
            f"{out}/frames holds {len(done)} corrected frame(s) but no {SETTINGS_FILE}: what made "
            f"them cannot be checked; {redo}"
        )
    doc = {
        "version": SETTINGS_VERSION,
        "key": key,
        "inputs": {"rule": INPUT_RULE, "files": ids},
        "info": info or {},
    }
    save_json_atomic(path, doc, indent=1, sort_keys=True)
