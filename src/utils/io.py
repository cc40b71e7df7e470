"""Atomic file writing: the one helper every writer of the project uses.

A file is written under a temporary name in its final folder, ``.<name>.tmp-<pid>``
(:func:`temp_path`: hidden, and without the file's suffix, so that no reader listing ``*.png`` or
``*.npy`` picks it up; writers that choose the format by extension must be told the format), and
renamed into place with ``os.replace``. An interrupted job therefore never leaves a half-written
file under the final name, and a resumable job deletes what an interrupted one left with
:func:`remove_stray_temps` (it knows this rule, and nothing else in the project writes such
names). That sweep is only safe while no other process writes into the folder: a job that may
meet another one in its folder holds a :class:`FolderLock` first.
"""

from __future__ import annotations

import errno
import fcntl
import hashlib
import json
import logging
import os
import socket
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = [
    "TMP_MARK",
    "FolderLock",
    "FolderLockedError",
    "atomic_path",
    "atomic_write",
    "link_or_copy",
    "remove_stray_temps",
    "save_json_atomic",
    "save_npy_atomic",
    "save_png_atomic",
    "save_text_atomic",
    "temp_path",
]

TMP_MARK = ".tmp-"
_TMP_GLOB = f".*{TMP_MARK}*"


def temp_path(path: str | Path, keep_suffix: bool = False) -> Path:
    """The temporary sibling ``path`` is written under: ``.<name>.tmp-<pid>``, or with
    ``keep_suffix`` ``.<stem>.tmp-<pid><suffix>`` (for writers that pick the format by suffix,
    e.g. OpenCV's VideoWriter); :func:`remove_stray_temps` finds both."""
    path = Path(path)
    if keep_suffix:
        return path.with_name(f".{path.stem}{TMP_MARK}{os.getpid()}{path.suffix}")
    return path.with_name(f".{path.name}{TMP_MARK}{os.getpid()}")


@contextmanager
def atomic_path(path: str | Path) -> Iterator[Path]:
    """Yield the temporary path to write ``path`` under; rename it into place on success.

    On an exception the temporary file is deleted and the exception propagates; an existing
    ``path`` is left untouched either way until the rename.
    """
    path = Path(path)
    tmp = temp_path(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def atomic_write(path: str | Path, data: bytes | str | Callable[[IO[bytes]], None]) -> Path:
    """Write ``data`` (bytes, UTF-8 text, or a function writing to a binary file) atomically.

    Returns:
        ``path``.
    """
    path = Path(path)
    with atomic_path(path) as tmp, open(tmp, "wb") as f:
        if callable(data):
            data(f)
        else:
            f.write(data.encode("utf-8") if isinstance(data, str) else data)
    return path


def save_text_atomic(path: str | Path, text: str) -> Path:
    """Write UTF-8 text atomically."""
    return atomic_write(path, text)


def save_json_atomic(path: str | Path, obj: Any, **dumps: Any) -> Path:
    """``json.dumps(obj, **dumps)`` plus a newline, written atomically (``indent=2`` default)."""
    dumps.setdefault("indent", 2)
    return atomic_write(path, json.dumps(obj, **dumps) + "\n")


def save_npy_atomic(path: str | Path, array: np.ndarray) -> Path:
    """``np.save`` to ``path`` atomically (the name is kept as given, no ``.npy`` appended)."""
    return atomic_write(path, lambda f: np.save(f, np.ascontiguousarray(array), allow_pickle=False))


def save_png_atomic(path: str | Path, image: np.ndarray) -> Path:
    """Encode ``image`` ((H, W) or (H, W, 3) uint8 / uint16) as PNG with OpenCV, atomically."""
    import cv2

    try:
        ok, buf = cv2.imencode(".png", image)
    except cv2.error:
        ok = False
    if not ok:
        raise ValueError(f"{path}: OpenCV could not encode an image of shape {image.shape}")
    return atomic_write(path, buf.tobytes())


def link_or_copy(src: str | Path, dst: str | Path) -> Path:
    """``dst`` as a hard link of ``src`` where the file system allows, else a copy (written under
    a temporary name and renamed, as every writer here); the bytes are never decoded."""
    import shutil

    dst = Path(dst)
    with atomic_path(dst) as tmp:
        try:
            os.link(src, tmp)
        except OSError:
            shutil.copyfile(src, tmp)
    return dst


def remove_stray_temps(folder: str | Path, recursive: bool = True) -> int:
    """Delete the temporary files an interrupted writer left under ``folder``.

    Args:
        folder: where to look (nothing happens if it does not exist).
        recursive: also in its subfolders.

    Returns:
        How many files were deleted.
    """
    folder = Path(folder)
    if not folder.is_dir():
        return 0
    n = 0
    for p in folder.rglob(_TMP_GLOB) if recursive else folder.glob(_TMP_GLOB):
        if p.is_file():
            p.unlink(missing_ok=True)
            n += 1
    return n


class FolderLockedError(UserError):
    """Another process holds the folder's :class:`FolderLock`; the message names its pid."""


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


class FolderLock:
    """An exclusive lock on a folder: one writing process at a time (a context manager).

    The lock is the operating system's advisory ``flock`` on ``<folder>/<name>``, which the
    kernel drops when its holder dies, however it dies. The holder writes its pid, host and start
    time into the file (read into the refusal of a second process) and empties it on release; the
    file itself stays (deleting it would let a third process lock a file the second one no longer
    sees), so a pid found there by a new holder is a stale lock, reported and taken over. Local
    file systems (``flock`` over NFS is not reliable).

    Args:
        folder: the folder (it must exist). name: the lock file's name in it.
        label: how the folder is named in messages (``out_dir``). holder: what the other process
            is called in messages (``another src.correct run``).
        error: the :class:`FolderLockedError` subclass raised when the folder is taken.
    """

    def __init__(
        self,
        folder: str | Path,
        name: str = ".lock",
        label: str = "folder",
        holder: str = "another process",
        error: type[UserError] = FolderLockedError,
    ) -> None:
        self.folder = Path(folder)
        self.path = self.folder / name
        self.label, self.holder, self.error = label, holder, error
        self.fd: int | None = None

    def _record(self) -> dict[str, Any]:
        try:
            text = self.path.read_text(encoding="utf-8").strip()
            return json.loads(text) if text else {}
        except (OSError, ValueError):
            return {}

    def acquire(self) -> FolderLock:
        fd = os.open(self.path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError as err:
            os.close(fd)
            if err.errno not in (errno.EAGAIN, errno.EACCES, errno.EWOULDBLOCK):
                raise
            h = self._record()
            who = f"pid {h['pid']}" if "pid" in h else "a process that has not written its pid"
            if "host" in h and h["host"] != socket.gethostname():
                who += f" on {h['host']}"
            since = f", started {h['started']}" if "started" in h else ""
            raise self.error(
                f"{self.label}={self.folder} is in use by {self.holder} ({who}{since}; lock "
                f"{self.path}); wait for it to end or give another {self.label}"
            ) from None
        old = self._record()
        if old.get("pid") and old["pid"] != os.getpid():
            gone = "" if _pid_alive(int(old["pid"])) else ", no longer running"
            log.warning(
                f"{self.path}: a stale lock of pid {old['pid']} (a process that ended without "
                f"releasing it{gone}); taken over"
            )
        record = {
            "pid": os.getpid(),
            "host": socket.gethostname(),
            "started": time.strftime("%Y-%m-%d %H:%M:%S"),
        }
        os.ftruncate(fd, 0)
        os.pwrite(fd, (json.dumps(record) + "\n").encode(), 0)
        self.fd = fd
        return self

    def release(self) -> None:
        if self.fd is None:
            return
        try:
            os.ftruncate(self.fd, 0)  # no pid left behind: the next holder sees no stale lock
        finally:
            fcntl.flock(self.fd, fcntl.LOCK_UN)
            os.close(self.fd)
            self.fd = None

    def __enter__(self) -> FolderLock:
        return self.acquire()

    def __exit__(self, *exc: object) -> None:
        self.release()


def file_sha256(path: str | Path) -> str:
    """sha256 of a file's content (hex)."""
    with open(path, "rb") as f:
        return hashlib.file_digest(f, "sha256").hexdigest()
