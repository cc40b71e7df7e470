"""Every config of every group composes; the trainer and loggers instantiate on CPU."""

from __future__ import annotations

import re
from pathlib import Path

import hydra
import pytest
from lightning import Trainer
from lightning.pytorch.loggers import CSVLogger, WandbLogger
from omegaconf import OmegaConf

from src.utils.app_help import defaults_groups as app_defaults_groups
from tests.conftest import CONF_DIR, ROOT, compose_config

ENTRY_CONFIGS = sorted(p.stem for p in CONF_DIR.glob("*.yaml"))


def defaults_groups(config_name: str) -> list[str]:
    """The config groups under conf/ named in the defaults list of ``conf/<config_name>.yaml``."""
    return [g for g in app_defaults_groups(config_name) if g != "local" and (CONF_DIR / g).is_dir()]


# every option of every group, with the entry configs that select from that group
GROUP_USERS: dict[str, list[str]] = {}
for _name in ENTRY_CONFIGS:
    for _group in defaults_groups(_name):
        GROUP_USERS.setdefault(_group, []).append(_name)
OPTIONS = [
    (group, f.stem)
    for group in sorted(GROUP_USERS)
    for f in sorted((CONF_DIR / group).glob("*.yaml"))
]
REQUIRED = {"eval": ["ckpt_path=x.ckpt"], "bench": ["target=train"]}
GROUPS = sorted(GROUP_USERS)


def resolve_all(cfg) -> dict:
    """Resolve every interpolation of the task's config (Hydra's own node aside)."""
    return {
        k: OmegaConf.to_container(cfg[k], resolve=True) if OmegaConf.is_config(cfg[k]) else cfg[k]
        for k in cfg
        if k != "hydra"
    }


def test_groups_found():
    for group in ("trainer", "logger", "callbacks", "paths", "extras", "debug"):
        assert "train" in GROUP_USERS[group]
    options = set(OPTIONS)
    assert {("trainer", o) for o in ("default", "cpu", "gpu", "ddp", "ddp_sim")} <= options
    assert {("logger", o) for o in ("wandb", "csv", "many_loggers")} <= options
    assert {("debug", o) for o in ("default", "fdr", "limit", "overfit")} <= options
    # every group folder is reachable from some entry config
    folders = {p.name for p in CONF_DIR.iterdir() if p.is_dir() and any(p.glob("*.yaml"))}
    assert folders - {"hydra"} <= set(GROUPS)


def _compose_option(name: str, group: str, option: str, tmp_path):
    overrides = [o for o in REQUIRED.get(name, []) if not o.startswith(f"{group}=")]
    cfg = compose_config(name, [*overrides, f"{group}={option}"], output_dir=tmp_path)
    resolve_all(cfg)  # every interpolation resolves
    assert cfg.hydra.runtime.choices[group] == option
    return cfg


@pytest.mark.parametrize(("group", "option"), OPTIONS, ids=[f"{g}={o}" for g, o in OPTIONS])
def test_every_option_composes(group, option, tmp_path):
    """Each option composes into every entry config using its group (experiments: into one)."""
    errors = {}
    for name in GROUP_USERS[group]:
        try:
            _compose_option(name, group, option, tmp_path)
        except Exception as err:
            errors[name] = err
    if group == "experiment":
        # an experiment is either a training or an evaluation experiment
        assert len(errors) < len(GROUP_USERS[group]), errors
    else:
        assert not errors, errors


@pytest.mark.parametrize("name", ["train", "eval"])
def test_entry_configs_compose(name, tmp_path):
    overrides = ["ckpt_path=x.ckpt"] if name == "eval" else []
    cfg = compose_config(name, overrides, output_dir=tmp_path)
    resolve_all(cfg)
    assert cfg.paths.output_dir == str(tmp_path)
    # logs/<task>/runs/<date>_<time> and logs/<task>/multiruns/<date>_<time>/<job number>
    stamp = r"\d{4}-\d{2}-\d{2}_\d{2}-\d{2}-\d{2}"
    log_dir = re.escape(str(tmp_path / "logs"))
    assert re.fullmatch(rf"{log_dir}/{name}/runs/{stamp}", cfg.hydra.run.dir), cfg.hydra.run.dir
    assert re.fullmatch(rf"{log_dir}/{name}/multiruns/{stamp}", cfg.hydra.sweep.dir)


def test_bench_needs_a_target():
    """The bench config composes without a target (its --help works); running it asks for one."""
    from src.bench import run_benchmark
    from src.utils.errors import UserError

    cfg = compose_config("bench")
    assert cfg.get("target") is None
    targets = sorted(p.stem for p in (ROOT / "conf" / "target").glob("*.yaml"))
    with pytest.raises(UserError, match=re.escape(f"give target=<name>, one of {targets}")):
        run_benchmark(cfg)


@pytest.mark.parametrize("trainer", ["default", "cpu", "ddp_sim"])
def test_trainer_instantiates_on_cpu(trainer, tmp_path):
    cfg = compose_config("train", [f"trainer={trainer}", "trainer.accelerator=cpu"], tmp_path)
    obj = hydra.utils.instantiate(cfg.trainer, logger=False, enable_progress_bar=False)
    assert isinstance(obj, Trainer)
    assert obj.max_epochs == cfg.trainer.max_epochs
    if trainer == "ddp_sim":
        assert obj.world_size == 2
        assert type(obj.strategy).__name__ == "DDPStrategy"
        assert obj.strategy._start_method == "spawn"


def test_loggers_instantiate(tmp_path):
    from src.utils import instantiate_loggers

    cfg = compose_config("train", ["logger=many_loggers"], output_dir=tmp_path)
    loggers = instantiate_loggers(cfg.logger)
    kinds = {type(lg) for lg in loggers}
    assert kinds == {CSVLogger, WandbLogger}
    wandb_logger = next(lg for lg in loggers if isinstance(lg, WandbLogger))
    # offline by default: the run lives under the run folder, no server involved
    assert cfg.logger.wandb.offline is True
    run = wandb_logger.experiment
    try:
        assert run.settings.mode in {"offline", "dryrun"}  # wandb's two names for offline
        assert Path(run.dir).resolve().is_relative_to(tmp_path.resolve())
    finally:
        import wandb

        wandb.finish()


def test_wandb_run_continues_under_a_given_id(tmp_path):
    """`logger.wandb.id=<id>` (resume=allow) reopens that run id instead of starting a new one."""
    import wandb

    from src.utils import instantiate_loggers

    ids = []
    for attempt in ("first", "resumed"):
        cfg = compose_config(
            "train", ["logger=wandb", "logger.wandb.id=crashed0run"], output_dir=tmp_path / attempt
        )
        (logger,) = instantiate_loggers(cfg.logger)
        try:
            ids.append(logger.experiment.id)
        finally:
            wandb.finish()
    assert ids == ["crashed0run", "crashed0run"]
