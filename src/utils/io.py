"""Atomic file writing: the one helper every writer of the project uses.

A file is written under a temporary name in its final folder, ``.<name>.tmp-<pid>``
(:func:`temp_path`: hidden, and without the file's suffix, so that no reader listing ``*.png`` or
``*.npy`` picks it up; writers that choose the format by extension must be told the format), and
renamed into place with ``os.replace``. An interrupted job therefore never leaves a half-written
file under the final name, and a resumable job deletes what an interrupted one left with
:func:`remove_stray_temps` (it knows this rule, and nothing else in the project writes such
names).
"""

from __future__ import annotations

import json
import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import IO, Any

import numpy as np

__all__ = [
    "TMP_MARK",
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
