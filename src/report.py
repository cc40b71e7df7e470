"""Paper tables from finished runs: ``python -m src.report <multirun folder> [options]``.

The command line only: the ablation table (a multirun folder), the data-verification table
(``--verify``, with ``--eval`` / ``--odometry``), the simulated Table 2 (``--table2``, with
``--curve`` / ``--realistic``) and its realistic-IMU row with the timing estimated from the
recording (``--estimated-timing``) are made by :mod:`src.studies.report`, whose docstring says
what each holds; the tables beyond gyro integration (``--beyond-gyro``, ``--error-budget``:
``beyond_gyro.md/csv``, ``error_budget.md/csv``) by :mod:`src.studies.beyond_gyro`, which also
evaluates the sweeps' checkpoints (the RsDepthNet column, fresh sequences, the error budget); why
image-only learns nothing here (``--image-only`` on a ``sweep=image_only_curve`` multirun, with
``--prior`` / ``--cue-rich`` / ``--fit``: ``image_only.md/csv/png``) by
:mod:`src.studies.image_only`. Everything else is read from files; nothing is
recomputed.
"""

from __future__ import annotations

import argparse
import re
import shlex
import sys
from collections.abc import Sequence
from pathlib import Path

from src.models.labels import ReportError
from src.studies.report import find_jobs, write_estimated_timing, write_report, write_table2
from src.utils.cli import closest
from src.utils.errors import UserError, report_user_errors

__all__ = ["main"]


class _Parser(argparse.ArgumentParser):
    """argparse whose errors are the project's one ``error:`` line (exit 2), an unknown option
    with the closest known one."""

    def error(self, message: str):
        unknown = re.match(r"unrecognized arguments: (\S+)", message)
        if unknown:
            option = unknown.group(1).split("=", 1)[0]
            close = closest(option, self._option_string_actions)
            hint = f"; did you mean '{close[0]}'?" if close else " (--help lists the options)"
            raise UserError(f"unknown option '{option}'{hint}")
        raise UserError(message)


@report_user_errors
def main(argv: Sequence[str] | None = None) -> dict[str, Path]:
    """CLI of ``python -m src.report``."""
    p = _Parser(prog="python -m src.report", description=__doc__.split("\n\n")[0])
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
        "--realistic",
        help="with --table2 / --beyond-gyro: multirun of the same models on IMU calibration errors",
    )
    p.add_argument(
        "--beyond-gyro",
        action="store_true",
        help="beyond_gyro.md/csv of a sweep=beyond_gyro multirun (with --refs, --fresh, "
        "--realistic)",
    )
    p.add_argument(
        "--refs", help="with --beyond-gyro / --error-budget: multirun of sweep=beyond_gyro_refs"
    )
    p.add_argument(
        "--fresh", help="with --beyond-gyro: data config (conf/data/) of freshly recorded sequences"
    )
    p.add_argument(
        "--error-budget", action="store_true", help="error_budget.md/csv (needs an RsDepthNet job)"
    )
    p.add_argument(
        "--image-only",
        action="store_true",
        help="image_only.md/csv/png of a sweep=image_only_curve multirun (with --prior, "
        "--cue-rich, --fit)",
    )
    p.add_argument("--prior", help="with --image-only: multirun of sweep=motion_prior")
    p.add_argument("--cue-rich", help="with --image-only: multirun of sweep=cue_rich")
    p.add_argument("--fit", help="with --image-only: multirun of sweep=image_only_fit")
    p.add_argument(
        "--estimated-timing",
        help="estimated_timing.md/csv: the realistic-IMU gyro prior and gyro integration of a "
        "sweep=sim_table2_realistic multirun against this sweep=sim_table2_realistic_calibrated "
        "multirun",
    )
    args = p.parse_args(argv)
    if args.estimated_timing:
        if args.multirun is None:
            raise ReportError("--estimated-timing needs the stated-timing sweep folder first")
        command = shlex.join(
            ["python", "-m", "src.report", *(sys.argv[1:] if argv is None else argv)]
        )
        written = write_estimated_timing(
            args.multirun, args.estimated_timing, args.out or args.multirun, command
        )
        for name, path in written.items():
            print(f"{name}: {path}")
        return written
    if args.beyond_gyro or args.error_budget or args.image_only:
        from src.studies import beyond_gyro as bg

        if args.multirun is None:
            raise ReportError("--beyond-gyro / --error-budget / --image-only need a sweep folder")
        command = shlex.join(
            ["python", "-m", "src.report", *(sys.argv[1:] if argv is None else argv)]
        )
        jobs = find_jobs(args.multirun)
        refs = find_jobs(args.refs) if args.refs else []
        out = args.out or args.multirun
        written = {}
        if args.error_budget:
            folder = args.refs or args.multirun
            written |= bg.write_error_budget(folder, refs or jobs, out, command)
        if args.beyond_gyro:
            written |= bg.write_beyond_gyro(
                args.multirun, jobs, out, command, refs=refs,
                fresh=bg.data_config(args.fresh) if args.fresh else None,
                realistic=(Path(args.realistic), find_jobs(args.realistic))
                if args.realistic else None,
                committed_table2=Path(__file__).resolve().parents[1]
                / "docs" / "results" / "sim_table2.csv",
            )  # fmt: skip
        if args.image_only:
            from src.studies.image_only import write_image_only

            extra = {
                name: (Path(folder), find_jobs(folder))
                for name, folder in (
                    ("prior", args.prior), ("cue_rich", args.cue_rich), ("fit", args.fit)
                )
                if folder
            }  # fmt: skip
            written |= write_image_only(args.multirun, jobs, out, command, **extra)
        for name, path in written.items():
            print(f"{name}: {path}")
        return written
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
