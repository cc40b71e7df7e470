"""Benchmark entry point: ``python -m src.bench target=<name> [target.<option>=...]``.

Each target is ``conf/target/<name>.yaml`` (its options, with ``name: <name>``) and
``src/benchmarks/<name>.py``, whose ``run(cfg) -> dict`` measures and returns its numbers,
baselines included, so that every speed claim is a ratio measured in one run. The results print as
a table and are written to ``bench.json`` in the run folder.

conf/bench.yaml composes the shared input config (``input_options``,
``src.data.readers.options``) as src.correct and src.calibrate do: ``input=<recording>`` with
its input keys (``lens=``, ``imu_orientation=``, ...) is handed to a target whose config has an
``input:`` key (:func:`target_config`), so that a key means the same in every command.
"""

from __future__ import annotations

import importlib
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import hydra
from omegaconf import DictConfig, OmegaConf, open_dict
from rich.console import Console

from src.data.readers.options import input_defaults, input_options, store_input_config
from src.utils import RankedLogger, set_project_root
from src.utils.cli import checked_command_line
from src.utils.errors import UserError, report_user_errors
from src.utils.io import save_json_atomic
from src.utils.tables import rich_table
from src.utils.utils import machine_info

set_project_root()
store_input_config()  # the input keys of src.correct and src.calibrate (conf/bench.yaml)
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


def _targets() -> list[Path]:
    return sorted((Path(__file__).parents[1] / "conf" / "target").glob("*.yaml"))


def target_config(cfg: DictConfig) -> DictConfig:
    """``cfg.target``, given the recording of ``input=`` and its input keys (those set to other
    than their defaults) as its ``input`` and ``open``.

    Raises:
        UserError: input keys without ``input=`` (they would be ignored), or ``input=`` for a
            target that measures only its own recordings (the targets that read one named).
    """
    keys = input_options(cfg)
    defaults = input_defaults()
    given = {k: v for k, v in keys.items() if v != defaults[k]}
    target = cfg.target
    if cfg.get("input") is None:
        if given:
            raise UserError(
                f"{', '.join(f'{k}=' for k in sorted(given))}: input keys are read with "
                "input=<recording> (python -m src.bench target=calibrate input=<recording> ...)"
            )
        return target
    if "input" not in target:
        readers = [p.stem for p in _targets() if "input" in OmegaConf.load(p)]
        raise UserError(
            f"input={cfg.input}: target={target.get('name')} measures its own recordings; "
            f"input= is read by target={'|'.join(readers)}"
        )
    with open_dict(target):  # in place: the target's interpolations still resolve
        target.input = str(cfg.input)
        target.open = given
    return target


def run_benchmark(cfg: DictConfig) -> dict[str, Any]:
    """Run the target of ``cfg.target`` and return ``{"target", "machine", "results"}``."""
    if cfg.get("target") is None:
        targets = [p.stem for p in _targets()]
        raise UserError(f"give target=<name>, one of {targets} (python -m src.bench --help)")
    name = cfg.target.get("name")
    if not name:
        raise UserError("conf/target/<name>.yaml must set `name: <name>`")
    target = target_config(cfg)  # before the target's (heavy) imports
    try:
        module = importlib.import_module(f"src.benchmarks.{name}")
    except ModuleNotFoundError as err:
        raise UserError(f"no benchmark module src/benchmarks/{name}.py for target={name}") from err
    log.info(f"Running benchmark '{name}'")
    results = module.run(target)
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
