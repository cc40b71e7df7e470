"""What every results file of a benchmark names: the command that made it, the commit of the
code it ran (marked when the checkout had uncommitted changes) and the machine."""

from __future__ import annotations

import sys
from typing import Any

from src.utils.utils import code_version, machine_info

__all__ = ["provenance"]


def provenance() -> dict[str, Any]:
    """``{"command", "commit", "machine"}`` of this ``python -m src.bench`` process."""
    v = code_version()
    commit = f"{v['git_commit']}" + (" (with uncommitted changes)" if v["git_dirty"] else "")
    return {
        "command": "python -m src.bench " + " ".join(sys.argv[1:]),
        "commit": commit,
        "machine": machine_info(),
    }
