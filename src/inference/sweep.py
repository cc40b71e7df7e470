"""Many recordings, one command: ``python -m src.correct --multirun input=<a>,<b>,<c>
out_dir=<folder>`` (Hydra's multirun; each recording one job).

- Each job corrects one recording into ``<out_dir>/<recording name>`` (:func:`job_out_dir`: the
  input's name without a container suffix), with its own ``summary.json``, lock and resume.
- Any launcher runs the jobs: Hydra's basic one (one after another), ``hydra/launcher=
  submitit_local`` (local processes in parallel) or ``hydra/launcher=submitit_slurm
  hydra.launcher.partition=<p>`` (a SLURM cluster), both from hydra-submitit-launcher.
- ``--multirun input='<glob>'`` (quoted, so that Hydra sees it): :func:`expand_input_glob`
  turns it into the comma list of the matching paths (name order) before Hydra parses the
  command line, one job each.
- :class:`SweepSummary` (a Hydra callback, conf/correct.yaml ``hydra.callbacks``) records each
  job's outcome beside its Hydra run folder (``job.json``: input, out_dir, status, error) and,
  when the sweep ends, lists every recording's status in ``<sweep dir>/sweep_summary.json`` and
  ``<out_dir>/sweep_summary.json`` and on the console. A job refused with a user error (exit 2
  in a single run) is a failed job of the sweep; the others go on.
"""

from __future__ import annotations

import functools
import glob
import json
import logging
import re
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

from hydra.core.hydra_config import HydraConfig
from hydra.experimental.callback import Callback
from hydra.types import RunMode

from src.utils.io import save_json_atomic

log = logging.getLogger(__name__)

__all__ = [
    "JOB_FILE",
    "SWEEP_FILE",
    "SweepSummary",
    "expand_input_glob",
    "in_multirun",
    "job_out_dir",
    "multirun_inputs",
]
F = TypeVar("F", bound=Callable[..., Any])
# characters a path may hold and stay one plain value of Hydra's override grammar
_PLAIN_PATH = re.compile(r"[\w./+@%-]+")

JOB_FILE = "job.json"
SWEEP_FILE = "sweep_summary.json"
_CONTAINERS = (".bag", ".db3", ".mcap", ".mp4", ".mov", ".gcsv")


def multirun_inputs(argv: list[str]) -> list[str]:
    """``argv`` with the ``input=<glob>`` of a ``--multirun`` replaced by the comma list of the
    paths it matches (sorted); unchanged outside a multirun, for a list, for a glob that
    matches nothing or a path Hydra's grammar would not read as a plain value (the job then
    refuses it with the command to run)."""
    if not {"-m", "--multirun"} & set(argv):
        return argv
    out = []
    for arg in argv:
        key, sep, value = arg.partition("=")
        if sep and key == "input" and glob.has_magic(value) and "," not in value:
            found = sorted(glob.glob(str(Path(value).expanduser())))
            if found and all(_PLAIN_PATH.fullmatch(f) for f in found):
                arg = "input=" + ",".join(found)
        out.append(arg)
    return out


def expand_input_glob(func: F) -> F:
    """Decorator above an entry point's ``@checked_command_line``: :func:`multirun_inputs` on
    ``sys.argv`` before the command line is read."""

    @functools.wraps(func)
    def wrap(*args: Any, **kwargs: Any) -> Any:
        sys.argv[:] = multirun_inputs(sys.argv)
        return func(*args, **kwargs)

    return wrap  # type: ignore[return-value]


def in_multirun() -> bool:
    """This process runs a job of a Hydra multirun."""
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def job_out_dir(cfg: Any) -> str | None:
    """The job's ``out_dir``: in a multirun ``<out_dir>/<recording name>`` (the input's last
    path part, a container suffix such as ``.mp4`` or ``.bag`` dropped), else ``out_dir``."""
    if not cfg.get("out_dir") or not cfg.get("input") or not isinstance(cfg.input, str):
        return cfg.get("out_dir")
    if not in_multirun():
        return cfg.out_dir
    name = Path(str(cfg.input).rstrip("/")).name
    stem = Path(name).stem if Path(name).suffix.lower() in _CONTAINERS else name
    return str(Path(str(cfg.out_dir)).expanduser() / stem)


def _status(out_dir: str | None) -> tuple[str | None, str | None]:
    """The status and error of the run's ``summary.json`` (None when there is none)."""
    try:
        doc = json.loads((Path(out_dir) / "summary.json").read_text(encoding="utf-8"))
    except (OSError, TypeError, ValueError):
        return None, None
    return doc.get("status"), doc.get("error")


class SweepSummary(Callback):
    """Hydra callback of ``src.correct``'s multiruns (module docstring)."""

    def on_job_end(self, config: Any, job_return: Any, **kwargs: Any) -> None:
        if not in_multirun():
            return
        out_dir = job_out_dir(config)
        status, error = _status(out_dir)
        ok = job_return.status.name == "COMPLETED"
        if not ok:
            error = str(job_return._return_value)  # the job's exception (Hydra keeps it there)
            status = status if status not in (None, "complete") else "refused"
        record = {
            "job": int(HydraConfig.get().job.num),
            "input": str(config.get("input")),
            "out_dir": out_dir,
            "status": status or "complete",
            "error": error,
        }
        job_dir = Path(HydraConfig.get().runtime.output_dir)  # <sweep dir>/<job number>
        save_json_atomic(job_dir / JOB_FILE, record)
        # after its own record: the job that ends last sees every record (Hydra's sweeper
        # skips on_multirun_end when a job failed)
        _write_sweep(job_dir.parent, config.get("out_dir"), quiet=True)

    def on_multirun_end(self, config: Any, **kwargs: Any) -> None:
        _write_sweep(Path(str(config.hydra.sweep.dir)), config.get("out_dir"))


def _write_sweep(sweep: Path, out_dir: str | None, quiet: bool = False) -> None:
    """Gather the jobs' records into the sweep summary (module docstring); log it unless
    ``quiet``."""
    jobs = []
    for path in sweep.glob(f"*/{JOB_FILE}"):
        try:
            jobs.append(json.loads(path.read_text(encoding="utf-8")))
        except (OSError, ValueError):
            continue
    jobs.sort(key=lambda j: j["job"])
    counts: dict[str, int] = {}
    for j in jobs:
        counts[j["status"]] = counts.get(j["status"], 0) + 1
    doc = {"sweep_dir": str(sweep), "recordings": len(jobs), "counts": counts, "jobs": jobs}
    targets = [sweep / SWEEP_FILE]
    if out_dir and Path(str(out_dir)).expanduser().is_dir():
        targets.append(Path(str(out_dir)).expanduser() / SWEEP_FILE)
    for target in targets:
        save_json_atomic(target, doc, indent=1)
    lines = [f"  {j['status']:<11} {j['input']} -> {j['out_dir']}" +
             (f": {j['error']}" if j["error"] else "") for j in jobs]  # fmt: skip
    text = ", ".join(f"{n} {s}" for s, n in sorted(counts.items()))
    if not quiet:
        log.info(f"sweep of {len(jobs)} recordings: {text} ({targets[-1]})\n" + "\n".join(lines))
