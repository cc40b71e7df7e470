"""The one table renderer (src.utils.tables)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from src.utils.tables import csv_table, fmt, fmt_pct, markdown_table, rich_table


def test_markdown_and_csv_of_the_same_cells():
    header = ["seq", "n", "epe", "ratio"]
    rows = [["02", 5, 1.23456, fmt_pct(0.9314)], ["07", 3, math.nan, fmt_pct(None)]]
    md = markdown_table(header, rows, bold=[(0, 2)]).splitlines()
    assert md == [
        "| seq | n | epe | ratio |",
        "|---|---|---|---|",
        "| 02 | 5 | **1.235** | 93.1% |",
        "| 07 | 3 | - | - |",
    ]
    assert csv_table(header, [["02", 5, np.float32(1.25), ""], ["07", 3, math.nan, "x"]]) == (
        "seq,n,epe,ratio\n02,5,1.25,\n07,3,,x\n"
    )
    assert markdown_table(["a", ""], [["", "x"]]).splitlines()[::2] == ["| a | |", "| | x |"]
    with pytest.raises(ValueError, match="row 0 has 1 cells, header 4"):
        markdown_table(header, [["only one"]])


def test_number_formats():
    assert fmt(2.0) == "2.000" and fmt(2.0, 1) == "2.0" and fmt(7) == "7"
    assert fmt(None) == fmt(math.inf) == fmt_pct(math.nan) == "-"
    assert fmt("text") == "text" and fmt_pct(1) == "100.0%"
    table = rich_table(["a", "b"], [["x", 0.5]], title="t", left=[0])
    assert [c.justify for c in table.columns] == ["left", "right"]
    assert table.columns[1]._cells == ["0.500"]
