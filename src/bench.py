"""Benchmark entry point: ``python -m src.bench target=<name> [target.<option>=...]``.

Each target is ``conf/target/<name>.yaml`` (its options, with ``name: <name>``) and
``src/benchmarks/<name>.py``, whose ``run(cfg) -> dict`` measures and returns its numbers,
baselines included, so that every speed claim is a ratio measured in one run. The results print as
a table and are written to ``bench.json`` in the run folder.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf
from rich.console import Console

from src.utils import RankedLogger, set_project_root
from src.utils.cli import checked_command_line
from src.utils.errors import UserError, report_user_errors
from src.utils.io import save_json_atomic
from src.utils.tables import rich_table
from src.utils.utils import machine_info

set_project_root()
log = RankedLogger(__name__)


def flatten(results: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    """Nested dict -> ``{"a/b/c": value}``."""
    flat: dict[str, Any] = {}
    for key, value in results.items():
        name = f"{prefix}{key}"
        if isinstance(value, Mapping):
            flat.update(flatten(value, prefix=f"{name}/"))
        else:
            flat[name] = value
    return flat


def run_benchmark(cfg: DictConfig) -> dict[str, Any]:
    """Run the target of ``cfg.target`` and return ``{"target", "machine", "results"}``."""
    if cfg.get("target") is None:
        targets = sorted(
            p.stem for p in (Path(__file__).parents[1] / "conf" / "target").glob("*.yaml")
        )
        raise UserError(f"give target=<name>, one of {targets} (python -m src.bench --help)")
    name = cfg.target.get("name")
    if not name:
        raise UserError("conf/target/<name>.yaml must set `name: <name>`")
    try:
        module = importlib.import_module(f"src.benchmarks.{name}")
    except ModuleNotFoundError as err:
        raise UserError(f"no benchmark module src/benchmarks/{name}.py for target={name}") from err
    log.info(f"Running benchmark '{name}'")
    results = module.run(cfg.target)
    return {"target": name, "machine": machine_info(), "results": results}


@checked_command_line("bench")
@hydra.main(version_base="1.3", config_path="../conf", config_name="bench")
@report_user_errors
def main(cfg: DictConfig) -> None:
    """Hydra app of ``python -m src.bench``."""
    report = run_benchmark(cfg)
    report["config"] = OmegaConf.to_container(cfg.target, resolve=True)
    rows = [
        [key, f"{value:.4g}" if isinstance(value, float) else str(value)]
        for key, value in flatten(report["results"]).items()
    ]
    Console().print(
        rich_table(["measurement", "value"], rows, title=f"benchmark: {report['target']}", left=[0])
    )
    out = Path(cfg.paths.output_dir) / "bench.json"
    save_json_atomic(out, report, default=str)
    log.info(f"Results written to {out}")


if __name__ == "__main__":
    main()
