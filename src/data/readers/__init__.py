"""The reader registry: one small reader per recording layout, listed in :data:`READERS`.

A reader is a module of this package holding ``READER = Reader(...)``: its name (the
``format=`` value), a typed options dataclass (its keys of the shared input config,
:mod:`src.data.readers.options`), ``looks_for`` (what ``detect`` checks, for the message of an
unknown layout), ``detect(path, options)`` (the path to read when ``path`` is of its layout, else
None; cheap: it reads a few bytes, never the data) and ``open(path, options)`` (the
:class:`src.formats.recording.Recording`). ``format=auto`` asks each reader's ``detect`` in table
order. Adding a layout is one module and one row of :data:`READERS`; its options then reach
``src.correct`` and ``src.calibrate`` at once (they compose the node built from every reader's
options, :func:`src.data.readers.options.store_input_config`).

The registry only imports a reader when asked, so that an input error is reported before the
readers' heavy libraries (PyAV, rosbags, telemetry-parser) are loaded.
"""

from __future__ import annotations

import importlib
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

__all__ = ["READERS", "Reader", "get_reader", "readers"]


@dataclass(frozen=True)
class Reader:
    """One layout's reader (module docstring)."""

    name: str
    options: type
    looks_for: str
    detect: Callable[[Path, Any], Path | None]
    open: Callable[[Path, Any], Any]


READERS: dict[str, str] = {
    "tumrs": "src.data.readers.tumrs",
    "euroc": "src.data.readers.euroc",
    "whu": "src.data.readers.whu",
    "rosbag1": "src.data.readers.rosbag1",
    "rosbag2": "src.data.readers.rosbag2",
    "mcap": "src.data.readers.mcap",
    "gcsv": "src.data.readers.gcsv",
    "video": "src.data.readers.video",
    "description": "src.data.readers.description",
}
"""``format=`` name -> the module holding its ``READER``, in the order ``format=auto`` asks."""


def get_reader(name: str) -> Reader:
    """The reader of ``format=<name>``; a KeyError for a name not in :data:`READERS`."""
    reader = importlib.import_module(READERS[name]).READER
    assert reader.name == name, f"{READERS[name]}.READER is named {reader.name!r}, not {name!r}"
    return reader


def readers() -> list[Reader]:
    """Every reader, in :data:`READERS` order."""
    return [get_reader(name) for name in READERS]
