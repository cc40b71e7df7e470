"""The one table renderer: Markdown, CSV and rich console tables from a header and rows.

Every table the project writes (eval results, the per-sequence training table, the sweep report,
the data verification, odometry) is rendered here, so they share one look and one number format:
a missing or non-finite number prints as ``-`` (Markdown) or an empty cell (CSV).

Cells may be strings (printed as they are) or numbers (formatted by :func:`fmt` in Markdown and
the console, with full precision ``6g`` in CSV). ``bold`` marks cells as ``**...**`` in Markdown.
"""

from __future__ import annotations

import csv
import io
import math
from collections.abc import Iterable, Sequence
from typing import Any

__all__ = ["csv_table", "fmt", "fmt_pct", "markdown_table", "plain", "rich_table"]

Cell = Any


def _number(x: Cell) -> float | None:
    if isinstance(x, bool) or x is None:
        return None
    if isinstance(x, int | float):
        return float(x)
    try:  # numpy scalars, 0-d tensors
        return float(x)
    except (TypeError, ValueError):
        return None


def fmt(x: Cell, digits: int = 3) -> str:
    """A number with ``digits`` decimals (ints as they are), ``-`` if missing / not finite; a
    string unchanged."""
    if isinstance(x, str):
        return x
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x)
    v = _number(x)
    if v is None or not math.isfinite(v):
        return "-"
    return f"{v:.{digits}f}"


def fmt_pct(x: Cell, digits: int = 1) -> str:
    """A share in [0, 1] as a percentage (``0.931`` -> ``93.1%``), ``-`` if missing."""
    v = _number(x)
    if v is None or not math.isfinite(v):
        return "-"
    return f"{100 * v:.{digits}f}%"


def plain(x: Cell) -> str:
    """A CSV cell: numbers with ``6g`` precision, empty if missing / not finite."""
    if isinstance(x, str):
        return x
    if isinstance(x, int) and not isinstance(x, bool):
        return str(x)
    v = _number(x)
    return "" if v is None or not math.isfinite(v) else f"{v:.6g}"


def markdown_table(
    header: Sequence[str],
    rows: Iterable[Sequence[Cell]],
    bold: Iterable[tuple[int, int]] = (),
    digits: int = 3,
) -> str:
    """A GitHub Markdown table.

    Args:
        header: column names.
        rows: cells per row (as many as the header).
        bold: ``(row, column)`` cells printed bold.
        digits: decimals of number cells (strings are printed as they are).

    Returns:
        The table, ending with a newline.
    """
    header = list(header)
    strong = set(bold)

    def line(cells: Sequence[str]) -> str:
        return "|" + "|".join(f" {c} " if c else " " for c in cells) + "|"

    lines = [line(header), "|" + "---|" * len(header)]
    for i, row in enumerate(rows):
        row = list(row)
        if len(row) != len(header):
            raise ValueError(f"markdown_table: row {i} has {len(row)} cells, header {len(header)}")
        cells = [fmt(c, digits) for c in row]
        cells = [f"**{c}**" if (i, j) in strong and c != "-" else c for j, c in enumerate(cells)]
        lines.append(line(cells))
    return "\n".join(lines) + "\n"


def csv_table(header: Sequence[str], rows: Iterable[Sequence[Cell]]) -> str:
    """The same table as CSV (``plain`` numbers)."""
    buf = io.StringIO()
    writer = csv.writer(buf, lineterminator="\n")
    writer.writerow(list(header))
    for row in rows:
        writer.writerow([plain(c) for c in row])
    return buf.getvalue()


def rich_table(
    header: Sequence[str],
    rows: Iterable[Sequence[Cell]],
    title: str | None = None,
    digits: int = 3,
    left: Sequence[int] = (),
):
    """A :class:`rich.table.Table` of the same cells (columns right-aligned but ``left``)."""
    from rich.table import Table

    table = Table(title=title)
    for j, name in enumerate(header):
        table.add_column(name, justify="left" if j in left else "right")
    for row in rows:
        table.add_row(*(fmt(c, digits) for c in row))
    return table
