"""Every sweep definition stays valid: each value it sweeps composes into a runnable config."""

from __future__ import annotations

import itertools
import json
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


def hydra_sweep_params(path: Path, tmp_path: Path, overrides=()) -> dict[str, list[str]]:
    """The values each key of a sweep definition sweeps, as the composed config resolves them
    (``${sweep_values:${sweep.methods}}``)."""
    cfg = compose_config("train", [f"sweep={path.stem}", *overrides], output_dir=tmp_path)
    params = OmegaConf.to_container(cfg.hydra.sweeper.params, resolve=True)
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
    params = hydra_sweep_params(path, tmp_path)
    assert params, f"{path} sweeps nothing"
    for overrides in combinations(params):
        cfg = compose_config("train", [f"sweep={path.stem}", *overrides], output_dir=tmp_path)
        for item in overrides:
            key, value = item.split("=", 1)
            if key in cfg.hydra.runtime.choices:  # a config group (experiment, data, ...)
                assert cfg.hydra.runtime.choices[key] == value
            else:
                assert str(OmegaConf.select(cfg, key)) == value
        # the sweep's own parameters reach Hydra's sweeper
        assert set(cfg.hydra.sweeper.params) == set(params)


@pytest.mark.parametrize("name", ["imu_ablation", "quick_imu_ablation"])
def test_ablation_sweeps_take_a_subset_of_methods(name, tmp_path):
    path = ROOT / "sweeps" / "sweep" / f"{name}.yaml"
    assert hydra_sweep_params(path, tmp_path) == {"model.sensors": ["none", "acc", "gyr", "full"]}
    subset = hydra_sweep_params(path, tmp_path, ["sweep.methods=[none,full]"])
    assert subset == {"model.sensors": ["none", "full"]}
    # with the tiny preset and the user's data: the shrunk model, the user's folder
    cfg = compose_config(
        "train",
        [f"sweep={name}", "debug=tiny", "data.root=/my/data", "model.sensors=none"],
        output_dir=tmp_path,
    )
    assert cfg.data.root == "/my/data" and cfg.model.backbone == "resnet18"
    assert cfg.trainer.max_epochs == 5 and cfg.model.backbone_weights == "random"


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
            if key in cfg.hydra.runtime.choices:  # a config group (experiment, data, ...)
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


@pytest.mark.slow
def test_optuna_search_runs_the_sampled_values(tmp_path):
    """Two real Optuna trials on tiny data with the tiny preset: each trial's saved config holds
    the values Optuna sampled for it, the trials differ, optimization_results.yaml's best
    parameters are those of the trial with the lowest val/epe, and a second invocation on the
    same SQLite storage continues the study (a resumed search)."""
    import optuna

    from tests.models.tiny_data import write_tiny
    from tests.tiny_runs import job_dirs, run_train

    root = write_tiny(tmp_path / "data", seqs=(1, 2), n_frames=8)
    storage = f"sqlite:///{tmp_path / 'optuna.db'}"
    args = [
        "hparams_search=rsposenet_optuna",
        "debug=tiny",
        "data=tumrs",
        f"data.root={root}",
        "model.phases.1.epochs=1",
        "model.phases.0.epochs=range(1,3)",  # the search space of one key, narrowed
        f"hydra.sweeper.storage={storage}",
        "hydra.sweeper.study_name=tiny",
        "extras.print_config=false",
        "callbacks.rich_progress_bar=null",
        "callbacks.model_summary=null",
    ]
    sweep = tmp_path / "search"
    out = run_train([*args, "hydra.sweeper.n_trials=2", f"hydra.sweep.dir={sweep}"])
    assert "setup plugin alembic" not in out.stdout + out.stderr  # the storage's chatter
    study = optuna.load_study(study_name="tiny", storage=storage)
    trials = {t.number: t for t in study.trials}
    assert len(trials) == 2
    ran, val_epe = {}, {}
    for job in job_dirs(sweep):
        number = int(job.name.split("_", 1)[0])
        cfg = yaml.safe_load((job / ".hydra" / "config.yaml").read_text())
        phases = cfg["model"]["phases"]
        params = trials[number].params
        # the values Optuna sampled are the ones the trial ran (and the job folder names them)
        assert phases[0]["lr"] == pytest.approx(params["model.phases.0.lr"])
        assert phases[1]["lr"] == pytest.approx(params["model.phases.1.lr"])
        assert phases[0]["epochs"] == params["model.phases.0.epochs"]
        max_epochs = OmegaConf.select(
            OmegaConf.load(job / ".hydra" / "config.yaml"), "trainer.max_epochs"
        )
        assert phases[1]["epochs"] == 1 and max_epochs == phases[0]["epochs"] + 1
        assert f"model.phases.0.epochs-{phases[0]['epochs']}" in job.name
        ran[number] = (phases[0]["lr"], phases[1]["lr"])
        val_epe[number] = json.loads((job / "metrics.json").read_text())["val/epe"]
        assert trials[number].value == pytest.approx(val_epe[number])
    assert len(ran) == 2 and ran[0] != ran[1]
    best = min(val_epe, key=val_epe.get)
    results = yaml.safe_load((sweep / "optimization_results.yaml").read_text())
    assert results["best_params"] == trials[best].params
    assert results["best_value"] == pytest.approx(val_epe[best])
    # an interrupted search resumes from its storage: the third trial joins the same study
    run_train([*args, "hydra.sweeper.n_trials=1", f"hydra.sweep.dir={tmp_path / 'resumed'}"])
    assert len(optuna.load_study(study_name="tiny", storage=storage).trials) == 3


@pytest.mark.slow
def test_tiny_ablation_on_your_data_in_one_command(tmp_path):
    """`sweep=imu_ablation sweep.methods=[none,full] debug=tiny data.root=<folder>`: two real
    jobs at the tiny size, folders named by what differs, read by src.report unchanged."""
    from src.report import main as report
    from tests.models.tiny_data import write_tiny
    from tests.tiny_runs import job_dirs, run_train

    root = write_tiny(tmp_path / "data", seqs=(1, 2), n_frames=8)
    sweep = tmp_path / "ablation"
    run_train(["--multirun", "sweep=imu_ablation", "sweep.methods=[none,full]", "debug=tiny",
               f"data.root={root}", f"hydra.sweep.dir={sweep}", "extras.print_config=false",
               "callbacks.rich_progress_bar=null"])  # fmt: skip
    jobs = job_dirs(sweep)
    assert [j.name for j in jobs] == ["0_model.sensors-none", "1_model.sensors-full"]
    for job, sensors in zip(jobs, ("none", "full"), strict=True):
        cfg = OmegaConf.load(job / ".hydra" / "config.yaml")
        assert cfg.model.sensors == sensors and cfg.data.root == str(root)
        assert cfg.model.backbone == "resnet18" and OmegaConf.select(cfg, "trainer.max_epochs") == 5
        assert (job / "checkpoints" / "best.ckpt").is_file()
        assert not (job / "checkpoints" / "last.ckpt").exists()  # the tiny preset keeps one
    written = report([str(sweep)])
    header = written["ablation.md"].read_text().splitlines()[0]
    assert header == "| Seq. | | Input | None | Full |"
    page = written["dashboard.html"].read_text()
    for job in jobs:
        val = json.loads((job / "metrics.json").read_text())["val/epe"]
        assert f"<td>{job.name}</td>" in page and f"<td>{val:.4g}</td>" in page
    assert "No CSV log" not in page  # debug=tiny logs to CSV: every job has its curves


@pytest.mark.parametrize("path", HYDRA_SWEEPS, ids=lambda p: p.stem)
def test_every_sweep_takes_your_data_and_the_tiny_preset(path, tmp_path):
    """The command-line check lets `data.root=` and `debug=tiny` through on every sweep, also
    where the sweep names the data group with one value (data: sim_table2_realistic: a fixed
    choice, not a varied one); a fixed override of a key the sweep does vary is refused, with a
    hint that fits the key."""
    from src.utils.cli import check_overrides
    from src.utils.errors import UserError

    args = [f"sweep={path.stem}", "debug=tiny", "data.root=/my/data"]
    fixed = check_overrides("train", args, multirun=True)
    assert "data.root" in fixed  # a fixed override: the job folders leave it out
    params = hydra_sweep_params(path, tmp_path)
    varied = [k for k, v in params.items() if len(v) > 1 and k not in ("data", "experiment")]
    if varied:
        with pytest.raises(UserError, match=rf"replaces {varied[0]}, which the sweep varies") as e:
            check_overrides("train", [*args, f"{varied[0]}={params[varied[0]][0]}"], True)
        assert "epochs" not in str(e.value)  # the model.phases example only for model.phases
