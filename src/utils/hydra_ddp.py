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
"""

from __future__ import annotations

import os
import sys
from collections.abc import Iterator, Sequence
from contextlib import contextmanager

import torch.distributed
from lightning.fabric.strategies.launchers import subprocess_script as fabric_launcher
from lightning.pytorch.strategies.launchers import subprocess_script as trainer_launcher

_ORIGINAL = fabric_launcher._hydra_subprocess_cmd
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


def install() -> None:
    """Make Lightning's DDP launchers (Trainer and Fabric) start only the current job's ranks.

    Idempotent.
    """
    fabric_launcher._hydra_subprocess_cmd = hydra_job_command
    trainer_launcher._hydra_subprocess_cmd = hydra_job_command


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
