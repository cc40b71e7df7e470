"""Lightning DDP under Hydra, multirun included.

Lightning's ``ddp`` strategy starts ranks 1..N-1 by re-running the original command line with
``hydra.run.dir`` pinned to the run folder (``_hydra_subprocess_cmd``). Inside a Hydra *multirun*
that command line still holds ``--multirun`` and the whole sweep (``experiment=a,b,c``), so every
extra rank would run the complete sweep again, each job in new output folders. This module replaces
that command with one that starts the *current job only*: the job's own overrides
(``hydra.overrides.task``), single-run mode, the job's own output folder, no second ``.hydra/``.

A multirun also runs its jobs one after another in one process, and Lightning's launcher leaves
``LOCAL_RANK``, ``MASTER_PORT``, ... in the environment, which makes the next job believe an
external launcher started it (it then waits forever for ranks nobody starts). :func:`job_scope`
gives each job a fresh start: after the job, its process group is destroyed and those variables
are put back as they were before it (a value the user or the cluster set is kept).

``_hydra_subprocess_cmd`` is private to Lightning: :func:`install` patches it only where it has
the signature this module was written against (``(local_rank)``, Lightning
:data:`TESTED_LIGHTNING`), and otherwise says once, loudly, that DDP inside a multirun is not
supported with the installed Lightning (a single run, DDP included, is unaffected).
"""

from __future__ import annotations

import inspect
import logging
import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager
from types import ModuleType

import lightning
import torch.distributed
from lightning.fabric.strategies.launchers import subprocess_script as fabric_launcher
from lightning.pytorch.strategies.launchers import subprocess_script as trainer_launcher
from packaging.version import Version

log = logging.getLogger(__name__)

TESTED_LIGHTNING = ("2.2", "2.7")
"""Lightning versions ``[lo, hi)`` whose ``_hydra_subprocess_cmd`` this patch was checked on."""
_ORIGINAL = getattr(fabric_launcher, "_hydra_subprocess_cmd", None)
_WARNED: set[str] = set()
# what Lightning's subprocess launcher writes into the launching process's environment
_LAUNCHER_VARS = ("MASTER_ADDR", "MASTER_PORT", "NODE_RANK", "LOCAL_RANK", "WORLD_SIZE")


def hydra_job_command(local_rank: int) -> tuple[Sequence[str], str]:
    """The command (and working directory) that starts rank ``local_rank`` of this Hydra job.

    Same contract as Lightning's ``_hydra_subprocess_cmd``; used for ``--multirun`` jobs, where
    the original command line would start the whole sweep again.
    """
    from hydra.core.hydra_config import HydraConfig
    from hydra.types import RunMode
    from hydra.utils import get_original_cwd, to_absolute_path

    import __main__

    hydra_cfg = HydraConfig.get()
    if hydra_cfg.mode != RunMode.MULTIRUN:
        return _ORIGINAL(local_rank=local_rank)
    if __main__.__spec__ is None:
        command = [sys.executable, to_absolute_path(sys.argv[0])]
    else:
        command = [sys.executable, "-m", __main__.__spec__.name]
    command += list(hydra_cfg.overrides.task)
    command += [
        f"hydra.run.dir={hydra_cfg.runtime.output_dir}",
        f"hydra.job.name={hydra_cfg.job.name}_ddp_process_{local_rank}",
        "hydra.output_subdir=null",
    ]
    return command, get_original_cwd()


def patchable(module: ModuleType) -> str | None:
    """Why ``module._hydra_subprocess_cmd`` cannot be replaced (None: it can)."""
    fn = getattr(module, "_hydra_subprocess_cmd", None)
    if fn is hydra_job_command:
        return None
    if not callable(fn):
        return f"{module.__name__} has no _hydra_subprocess_cmd"
    params = list(inspect.signature(fn).parameters)
    if params != ["local_rank"]:
        return f"{module.__name__}._hydra_subprocess_cmd takes {params}, not ['local_rank']"
    return None


def install(modules: Sequence[ModuleType] = (fabric_launcher, trainer_launcher)) -> bool:
    """Make Lightning's DDP launchers (Trainer and Fabric) start only the current job's ranks.

    Idempotent. Returns False (and warns once) when the installed Lightning's private function
    is not the one this patch was written against; nothing is patched then.
    """
    problems = [why for why in map(patchable, modules) if why]
    version = Version(lightning.__version__)
    lo, hi = (Version(v) for v in TESTED_LIGHTNING)
    if problems:
        msg = (
            f"lightning {version}: {'; '.join(problems)}. DDP inside a Hydra multirun is not "
            "supported with this version (every rank would start the whole sweep); single runs "
            f"are unaffected. Tested: lightning >= {lo}, < {hi} (src/utils/hydra_ddp.py)"
        )
        if msg not in _WARNED:
            _WARNED.add(msg)
            log.warning(msg)
        return False
    if not lo <= version < hi and "untested" not in _WARNED:
        _WARNED.add("untested")
        log.warning(
            f"lightning {version} is outside the versions src/utils/hydra_ddp.py was tested with "
            f"(>= {lo}, < {hi}); its DDP launcher patch applies (same signature)"
        )
    for module in modules:
        module._hydra_subprocess_cmd = hydra_job_command
    return True


@contextmanager
def job_scope() -> Iterator[None]:
    """Run one Hydra job with a DDP rendezvous of its own (see the module docstring)."""
    before = {name: os.environ.get(name) for name in _LAUNCHER_VARS}
    try:
        yield
    finally:
        if torch.distributed.is_available() and torch.distributed.is_initialized():
            torch.distributed.destroy_process_group()
        for name, value in before.items():
            if value is None:
                os.environ.pop(name, None)
            else:
                os.environ[name] = value
