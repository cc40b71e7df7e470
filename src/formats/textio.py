"""Strict line-by-line parsing of the small text tables of raw recordings (IMU, poses, frame lists).

Every error names the file and the 1-based line number. Shared by the TUM-RS and the WHU-style
readers (``src.data.tumrs.reader``, ``src.data.whu.reader``) and the simulator's writers
(:func:`format_time` is the exact inverse of :func:`time_parser`).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass
from decimal import Decimal, InvalidOperation
from pathlib import Path
from typing import Any

import numpy as np
import yaml

from src.utils.errors import InputNotFoundError, UserError

__all__ = [
    "RawFormatError",
    "Table",
    "format_time",
    "numeric_array",
    "parse_int_ns",
    "read_table",
    "rigid_transform",
    "time_parser",
]


class RawFormatError(UserError):
    """A raw recording is malformed; the message names the file (and line) and what is wrong."""


@dataclass(frozen=True)
class Table:
    """Parsed numeric table.

    Attributes:
        ns: ``(M,)`` int64 timestamps in nanoseconds (first column).
        values: ``(M, C)`` float64, the other columns in file order.
        lines: ``(M,)`` int64 1-based line number of each row in the file.
    """

    ns: np.ndarray
    values: np.ndarray
    lines: np.ndarray


_UNIT_NS = {"ns": 1, "us": 1_000, "ms": 1_000_000, "s": 1_000_000_000}


def parse_int_ns(token: str) -> int:
    """An integer nanosecond timestamp (``"1520530308199447626"``); ValueError otherwise."""
    if not token.lstrip("+-").isdigit():
        raise ValueError(f"{token!r} is not an integer")
    return int(token)


def time_parser(unit: str) -> Callable[[str], int]:
    """Parser of a decimal timestamp in ``unit`` (ns, us, ms, s) to integer ns, exactly.

    ``time_parser("s")("1.000000001") == 1000000001``; no float rounding is involved.
    """
    if unit not in _UNIT_NS:
        raise ValueError(f"time unit must be one of {sorted(_UNIT_NS)}, got {unit!r}")
    scale = _UNIT_NS[unit]
    if scale == 1:
        return parse_int_ns

    def parse(token: str) -> int:
        try:
            value = Decimal(token) * scale
        except InvalidOperation:
            raise ValueError(f"{token!r} is not a number") from None
        if not value.is_finite():
            raise ValueError(f"{token!r} is not finite")
        return int(value.to_integral_value())

    return parse


def _is_header(tokens: list[str]) -> bool:
    """A first line whose first token is not a number (e.g. ``timestamp,tx,...``) is a header."""
    try:
        float(tokens[0])
    except ValueError:
        return True
    return False


def read_table(
    path: Path,
    n_cols: int,
    *,
    delimiter: str | None = None,
    comment: str = "#",
    header: str = "optional",
    parse_time: Callable[[str], int] = parse_int_ns,
    error_cls: type[ValueError] = RawFormatError,
    increasing: bool = True,
    ignore: tuple[int, ...] = (),
) -> Table:
    """Parse a table whose first column is a timestamp and the others floats.

    Args:
        path: the text file.
        n_cols: number of columns of every data line (timestamp included).
        delimiter: ``None`` = any whitespace, else the separator (e.g. ``","``); tokens are
            stripped.
        comment: lines starting with it are skipped anywhere (blank lines too).
        header: ``"optional"``: a first non-comment line whose first token is not a number is a
            header (it must have ``n_cols`` tokens) and is skipped;
            ``"none"``: every non-comment line is data.
        parse_time: token -> int ns (default: integer nanoseconds).
        error_cls: exception class raised (message ``"<path>:<line>: <what>"``).
        increasing: require strictly increasing timestamps.
        ignore: 0-based indices of columns that are not parsed (their values are 0).

    Raises:
        FileNotFoundError: ``path`` does not exist.
        error_cls: wrong column count, unparsable number, non-finite value, non-increasing time.
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(f"{path}: file not found")
    ns: list[int] = []
    rows: list[list[float]] = []
    lines: list[int] = []
    first = True
    with path.open("r", encoding="utf-8") as f:
        for lineno, raw in enumerate(f, start=1):
            line = raw.strip()
            if not line or line.startswith(comment):
                continue
            tokens = [t.strip() for t in line.split(delimiter)]
            if first and header == "optional" and _is_header(tokens):
                first = False
                if len(tokens) != n_cols:
                    raise error_cls(
                        f"{path}:{lineno}: unparsable header line (expected {n_cols} column "
                        f"names or a line starting with {comment!r}): {line!r}"
                    )
                continue
            first = False
            if len(tokens) != n_cols:
                raise error_cls(
                    f"{path}:{lineno}: expected {n_cols} columns, got {len(tokens)}: {line!r}"
                )
            try:
                t = parse_time(tokens[0])
            except ValueError as e:
                raise error_cls(f"{path}:{lineno}: bad timestamp: {e}") from None
            for i in ignore:
                tokens[i] = "0"
            try:
                vals = [float(tok) for tok in tokens[1:]]
            except ValueError as e:
                raise error_cls(f"{path}:{lineno}: unparsable number: {e}") from None
            for col, v in enumerate(vals, start=2):
                if not math.isfinite(v):
                    raise error_cls(f"{path}:{lineno}: column {col} is not finite ({v})")
            if increasing and ns and t <= ns[-1]:
                raise error_cls(
                    f"{path}:{lineno}: timestamp {t} ns is not after the previous one "
                    f"({ns[-1]} ns, line {lines[-1]}): timestamps must be strictly increasing"
                )
            ns.append(t)
            rows.append(vals)
            lines.append(lineno)
    if not ns:
        raise error_cls(f"{path}: no data lines")
    return Table(
        ns=np.asarray(ns, dtype=np.int64),
        values=np.asarray(rows, dtype=np.float64).reshape(len(rows), n_cols - 1),
        lines=np.asarray(lines, dtype=np.int64),
    )


def format_time(ns: int, unit: str) -> str:
    """Exact decimal text of ``ns`` nanoseconds in ``unit`` (inverse of ``time_parser(unit)``)."""
    if unit not in _UNIT_NS:
        raise ValueError(f"time unit must be one of {sorted(_UNIT_NS)}, got {unit!r}")
    scale = _UNIT_NS[unit]
    ns = int(ns)
    if scale == 1:
        return str(ns)
    digits = len(str(scale)) - 1
    sign = "-" if ns < 0 else ""
    whole, frac = divmod(abs(ns), scale)
    return f"{sign}{whole}.{frac:0{digits}d}"


def load_yaml(path: Path, error: type[ValueError] = RawFormatError) -> Any:
    """Parse a YAML file; a syntax error raises ``error`` naming the file and line.

    Raises:
        FileNotFoundError: no such file.
    """
    path = Path(path)
    if not path.is_file():
        raise InputNotFoundError(f"{path}: file not found")
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f":{mark.line + 1}" if mark is not None else ""
        raise error(f"{path}{where}: unparsable YAML: {e}") from None


def numeric_array(
    path: Path,
    key: str,
    value: Any,
    shape: tuple[int, ...],
    error: type[ValueError] = RawFormatError,
) -> np.ndarray:
    """``value`` (a parsed YAML entry ``key`` of ``path``) as a finite float64 array of ``shape``;
    ``error`` naming the file and key otherwise."""
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError):
        raise error(f"{path}: {key} is not numeric: {value!r}") from None
    if arr.shape != shape:
        raise error(f"{path}: {key} must have shape {shape}, got {arr.shape}")
    if not np.isfinite(arr).all():
        raise error(f"{path}: {key} has non-finite values")
    return arr


def rigid_transform(
    path: Path, key: str, value: Any, error: type[ValueError] = RawFormatError
) -> np.ndarray:
    """``value`` (entry ``key`` of ``path``) as a rigid 4 x 4 transform: an orthonormal rotation
    (to 1e-6) and the last row ``[0, 0, 0, 1]``; ``error`` naming the file and key otherwise."""
    T = numeric_array(path, key, value, (4, 4), error)
    if not np.allclose(T[3], [0, 0, 0, 1]) or not np.allclose(
        T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-6
    ):
        raise error(
            f"{path}: {key} must be a rigid transform (orthonormal rotation, last row [0, 0, 0, 1])"
        )
    return T
