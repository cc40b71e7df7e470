"""Paper tables from finished runs: ``python -m src.report <multirun folder> [options]``.

The command line only: the ablation table (a multirun folder), the data-verification table
(``--verify``, with ``--eval`` / ``--odometry``) and the simulated Table 2 (``--table2``, with
``--curve`` / ``--realistic``) are made by :mod:`src.evaluation.report`, whose docstring says what
each holds. Everything is read from files; nothing is recomputed.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from src.evaluation.labels import ReportError
from src.evaluation.report import write_report, write_table2
from src.utils.errors import report_user_errors

__all__ = ["main"]


@report_user_errors
def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    """CLI of ``python -m src.report``."""
    p = argparse.ArgumentParser(prog="python -m src.report", description=__doc__.split("\n\n")[0])
    p.add_argument("multirun", nargs="?", help="multirun folder (e.g. logs/train/multiruns/<time>)")
    p.add_argument("--out", help="output folder (default: the multirun folder)")
    p.add_argument("--verify", help="verify report JSON of python -m src.prepare")
    p.add_argument("--eval", dest="eval_run", help="eval run folder (or its metrics.json)")
    p.add_argument("--odometry", help="odometry.json of an eval run")
    p.add_argument("--seq", type=int, default=None, help="sequence of the verification table")
    p.add_argument(
        "--table2",
        action="store_true",
        help="the simulated Table 2 (sim_table2.md/csv/png) of a sweep=sim_table2 multirun",
    )
    p.add_argument("--curve", help="with --table2: multirun of a data.train_frames learning curve")
    p.add_argument(
        "--realistic", help="with --table2: multirun of the gyro prior on IMU calibration errors"
    )
    args = p.parse_args(argv)
    if args.table2:
        if args.multirun is None:
            raise ReportError("--table2 needs the sweep folder")
        command = shlex.join(
            ["python", "-m", "src.report", *(sys.argv[1:] if argv is None else argv)]
        )
        written = write_table2(args.multirun, args.out, args.curve, args.realistic, command)
    else:
        written = write_report(
            args.multirun, args.out, args.verify, args.eval_run, args.odometry, args.seq
        )
    for name, path in written.items():
        print(f"{name}: {path}")
    for name in ("ablation.md", "verification.md", "sim_table2.md"):
        if name in written:
            print(written[name].read_text())
    return written


if __name__ == "__main__":
    main()
