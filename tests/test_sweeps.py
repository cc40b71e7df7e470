"""Every sweep definition stays valid: each value it sweeps composes into a runnable config."""

from __future__ import annotations

import itertools
from pathlib import Path

import pytest
import yaml
from hydra.core.override_parser.overrides_parser import OverridesParser
from omegaconf import OmegaConf

from tests.conftest import ROOT, compose_config

HYDRA_SWEEPS = sorted((ROOT / "sweeps" / "sweep").glob("*.yaml"))
WANDB_SWEEPS = sorted((ROOT / "sweeps" / "wandb").glob("*.yaml"))
PARSER = OverridesParser.create()


def sweep_values(key: str, spec: str) -> list[str]:
    """The values a Hydra sweep expression (``a,b``, ``range(..)``, ``interval(..)``) takes.

    Choice and range sweeps give every value; an Optuna interval gives its two ends.
    """
    override = PARSER.parse_override(f"{key}={spec}")
    if override.is_sweep_override():
        if override.is_interval_sweep():
            interval = override.value()
            return [str(interval.start), str(interval.end)]
        return [str(v) for v in override.sweep_string_iterator()]
    return [override.get_value_element_as_str()]


def combinations(params: dict[str, list[str]], limit: int = 8) -> list[list[str]]:
    keys = sorted(params)
    grid = itertools.product(*(params[k] for k in keys))
    return [
        [f"{k}={v}" for k, v in zip(keys, values, strict=True)]
        for values in itertools.islice(grid, limit)
    ]


def hydra_sweep_params(path: Path) -> dict[str, list[str]]:
    cfg = OmegaConf.load(path)
    params = OmegaConf.to_container(cfg.hydra.sweeper.params)
    return {key: sweep_values(key, str(spec)) for key, spec in params.items()}


def test_sweep_files_exist():
    names = {p.stem for p in HYDRA_SWEEPS}
    assert {"imu_ablation", "smarsc_comparison", "seed_study"} <= names
    assert {"imu_ablation", "seed_study", "lr_search"} <= {p.stem for p in WANDB_SWEEPS}


def test_sweep_values_parser():
    assert sweep_values("seed", "1,2,3") == ["1", "2", "3"]
    assert sweep_values("x", "range(2, 5)") == ["2", "3", "4"]
    assert sweep_values("lr", "tag(log, interval(1e-4, 3e-3))") == ["0.0001", "0.003"]


@pytest.mark.parametrize("path", HYDRA_SWEEPS, ids=lambda p: p.stem)
def test_hydra_sweep_composes(path, tmp_path):
    params = hydra_sweep_params(path)
    assert params, f"{path} sweeps nothing"
    for overrides in combinations(params):
        cfg = compose_config("train", [f"sweep={path.stem}", *overrides], output_dir=tmp_path)
        for item in overrides:
            key, value = item.split("=", 1)
            if key in cfg.hydra.runtime.choices:  # a group (experiment=..., data=...)
                assert cfg.hydra.runtime.choices[key] == value
            else:
                assert str(OmegaConf.select(cfg, key)) == value
        # the sweep's own parameters reach Hydra's sweeper
        assert set(cfg.hydra.sweeper.params) == set(params)


def wandb_values(spec: dict) -> list:
    if "values" in spec:
        return list(spec["values"])
    if "value" in spec:
        return [spec["value"]]
    if "min" in spec and "max" in spec:
        return [spec["min"], spec["max"]]
    raise AssertionError(f"unknown W&B parameter spec {spec}")


@pytest.mark.parametrize("path", WANDB_SWEEPS, ids=lambda p: p.stem)
def test_wandb_sweep_composes(path, tmp_path):
    spec = yaml.safe_load(path.read_text())
    assert spec["command"][-1] == "${args_no_hyphens}"
    assert spec["command"][2:4] == ["-m", "src.train"]
    assert spec["metric"]["name"] == "val/epe"
    params = {
        k: [str(v).lower() if isinstance(v, bool) else str(v) for v in wandb_values(s)]
        for k, s in spec["parameters"].items()
    }
    for overrides in combinations(params):
        cfg = compose_config("train", overrides, output_dir=tmp_path)
        for item in overrides:
            key, value = item.split("=", 1)
            if key in cfg.hydra.runtime.choices:  # a group (experiment=..., data=...)
                assert cfg.hydra.runtime.choices[key] == value
            else:
                assert str(OmegaConf.select(cfg, key)).lower() == value.lower()


def test_optuna_search_composes(tmp_path):
    cfg = compose_config("train", ["hparams_search=rsposenet_optuna"], output_dir=tmp_path)
    sweeper = cfg.hydra.sweeper
    assert sweeper._target_.endswith("OptunaSweeper")
    assert sweeper.direction == "minimize"
    assert cfg.optimized_metric == "val/epe"
    # a failing trial must not end the study
    assert sweeper.max_failure_rate == 1.0
    for key, spec in sweeper.params.items():
        for value in sweep_values(key, str(spec)):
            trial = compose_config(
                "train", ["hparams_search=rsposenet_optuna", f"{key}={value}"], output_dir=tmp_path
            )
            assert float(OmegaConf.select(trial, key)) == pytest.approx(float(value))


def test_slurm_launcher_composes(tmp_path):
    cfg = compose_config(
        "train",
        ["hydra/launcher=submitit_slurm", "hydra.launcher.partition=gpu", "trainer=ddp"],
        output_dir=tmp_path,
    )
    assert cfg.hydra.launcher._target_.endswith("SlurmLauncher")
    assert cfg.hydra.launcher.partition == "gpu"
    assert cfg.trainer.strategy == "ddp"
