"""The project's own commands run as a user runs them (``python -m src.<command> key=value ...``
in a subprocess from the repository root), for the results targets that chain them
(``src.benchmarks.replay``, ``src.benchmarks.real_clips``), and the header every results file
written by them starts with."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path
from typing import Any

from src.benchmarks.provenance import provenance
from src.utils.errors import UserError

__all__ = ["ROOT", "provenance_lines", "run_command", "summary_of"]

ROOT = Path(__file__).resolve().parents[2]


def run_command(module: str, args: list[str], log_path: Path, what: str) -> str:
    """Run ``python -m <module> <args>`` (its output to ``log_path``); returns the command line.

    Raises:
        UserError: the command failed; the message names ``what`` (the recording or source) and
            the command's own ``error:`` line (or its last output lines).
    """
    cmd = [sys.executable, "-m", module, *args, "extras.print_config=false"]
    log_path.parent.mkdir(parents=True, exist_ok=True)
    proc = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT)
    log_path.write_text(proc.stdout + proc.stderr)
    line = "python -m " + " ".join([module, *args])
    if proc.returncode != 0:
        errors = [x for x in proc.stderr.splitlines() if x.startswith("error:")]
        cause = errors[-1] if errors else " | ".join(proc.stderr.strip().splitlines()[-3:])
        raise UserError(f"{what}: `{line}` failed (exit {proc.returncode}): {cause}")
    return line


def summary_of(out_dir: Path, name: str = "summary.json") -> dict[str, Any]:
    """The JSON file a command wrote into its ``out_dir``."""
    return json.loads((Path(out_dir) / name).read_text(encoding="utf-8"))


def provenance_lines() -> list[str]:
    """The results file's header lines: command, commit, machine (``src.benchmarks.provenance``)."""
    p = provenance()
    m = p["machine"]
    return [
        f"Written by `{p['command']}` at commit `{p['commit']}` on {m.get('host')} "
        f"({m.get('cpu')}, {m.get('cores')} cores, torch {m.get('torch')}).",
        "",
    ]
