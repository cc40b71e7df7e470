"""Paper tables from finished runs: ``python -m src.report <multirun folder> [options]``.

- **Ablation table** (paper Table 2b, IMU ablation; SMARSC and the references as extra columns when
  present): every job folder below the multirun folder that holds ``metrics.json`` and
  ``.hydra/config.yaml`` is one column, named by its model (VelocityNet = SMARSC, RsPoseNet by
  ``model.sensors``: none / acc / gyr / full -> None / Acc. / Gyr. / Full). Rows: EPE and Ratio
  per test sequence (keys ``test/seqNN/epe``, ``test/seqNN/ratio``, ``test/seqNN/epe_input``),
  and the input EPE as its own column. Jobs of the same column (e.g. seeds) are averaged.
  Written as ``ablation.md``, ``ablation.csv`` and ``ablation.png`` (bar chart of the EPE).
- **Data-verification table** (paper Table 1), with ``--verify <verify report JSON>`` (written by
  ``python -m src.prepare verify=true`` as ``verify_report.json`` in the processed folder): EPE
  of RS (input), GS1 (0 by definition), constant velocity and the prediction (``--eval <eval run
  folder>``: its ``metrics.json``), and the ATE of the downstream VO per input when
  ``--odometry <odometry.json>`` is given.

- **Simulated Table 2** (``--table2``; sweep: ``python -m src.train --multirun sweep=sim_table2``):
  per test sequence the mean and spread over seeds of EPE and Ratio of every method (SMARSC, None,
  Acc., Gyr., Full, the gyro-prior RsPoseNet), of gyro integration (logged by every pose job's
  test on the same frames) and of the oracle (ground-truth poses with the predicted depth, logged
  by the RsDepthNet job's test); the wall time, commit and machine of every job (its
  ``run_info.json``); the sweep's command. Written as ``sim_table2.md``, ``sim_table2.csv`` (one
  row per method, sequence and seed, with the job's exact overrides quoted for a shell:
  ``python -m src.train <overrides>`` reproduces the row) and ``sim_table2.png``.
  ``--curve <multirun>`` adds the EPE of jobs that differ in ``data.train_frames`` (a learning
  curve), ``--realistic <multirun>`` the gyro prior against gyro integration on a recording with
  IMU calibration errors.

Everything is read from files; nothing is recomputed. The tables are made by
:mod:`src.evaluation.report`; this module is the command line only.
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
