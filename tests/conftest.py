"""Shared fixtures: compose the project's Hydra configs the way the entry points do."""

from __future__ import annotations

import importlib
import importlib.util
import os
from collections.abc import Callable, Sequence
from pathlib import Path

import pytest
from hydra import compose, initialize_config_dir
from hydra.core.global_hydra import GlobalHydra
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, open_dict

from src.utils import register_resolvers

ROOT = Path(__file__).resolve().parents[1]
CONF_DIR = ROOT / "conf"

# tests never talk to a wandb server, whatever the user's environment says
os.environ["WANDB_MODE"] = "offline"
os.environ.setdefault("WANDB_SILENT", "true")
os.environ.setdefault("PROJECT_ROOT", str(ROOT))
# the resolvers the configs use, as the entry points register them
register_resolvers()


def compose_config(
    config_name: str,
    overrides: Sequence[str] = (),
    output_dir: Path | None = None,
) -> DictConfig:
    """Compose ``conf/<config_name>.yaml`` with ``overrides`` as Hydra's command line would.

    With ``output_dir`` the run folder (``paths.output_dir``, ``paths.log_dir``) is redirected
    there and Hydra's runtime config is installed, so ``${hydra:...}`` interpolations resolve and
    the config can be passed straight to ``train(cfg)`` / ``evaluate(cfg)``.
    """
    GlobalHydra.instance().clear()
    # the entry point registers the defaults its config composes from (Hydra's ConfigStore)
    if importlib.util.find_spec(f"src.{config_name}") is not None:
        importlib.import_module(f"src.{config_name}")
    with initialize_config_dir(config_dir=str(CONF_DIR), version_base="1.3"):
        cfg = compose(config_name=config_name, overrides=list(overrides), return_hydra_config=True)
    if output_dir is not None:
        output_dir.mkdir(parents=True, exist_ok=True)
        with open_dict(cfg):
            cfg.hydra.runtime.output_dir = str(output_dir)
            cfg.hydra.runtime.cwd = str(ROOT)
            cfg.paths.output_dir = str(output_dir)
            cfg.paths.log_dir = str(output_dir / "logs")
        HydraConfig().set_config(cfg)
    return cfg


def correct_run(tmp_path: Path, overrides: Sequence[str]) -> dict:
    """``python -m src.correct <overrides>`` as a test runs it (no progress bar, no config
    print, the Hydra run folder under ``tmp_path``); returns the summary."""
    from src.correct import correct

    cfg = compose_config(
        "correct",
        ["progress=false", "extras.print_config=false", *overrides],
        output_dir=tmp_path / "hydra",
    )
    return correct(cfg)


def run_app(app: str, args: Sequence[str], monkeypatch: pytest.MonkeyPatch) -> int:
    """``python -m src.<app> <args>`` in this process, Hydra's command line included (``--help``,
    ``--cfg job``, overrides); returns the exit code (0 when ``main`` returns)."""
    import importlib
    import logging
    import sys

    module = importlib.import_module(f"src.{app}")
    # Hydra finds conf/ relative to the entry point's file, as under `python -m`
    monkeypatch.setenv("HYDRA_MAIN_MODULE", "__main__")
    monkeypatch.setattr(sys, "argv", [f"{app}.py", *args])
    GlobalHydra.instance().clear()
    # Hydra's job logging adds handlers on the test's (captured, later closed) stderr: removed
    # afterwards, so that a later test's log line does not hit a closed stream
    root = logging.getLogger()
    handlers, level = list(root.handlers), root.level
    try:
        module.main()
    except SystemExit as exit_:
        return exit_.code if isinstance(exit_.code, int) else int(exit_.code is not None)
    finally:
        GlobalHydra.instance().clear()
        for handler in [h for h in root.handlers if h not in handlers]:
            root.removeHandler(handler)
            handler.close()
        root.setLevel(level)
    return 0


@pytest.fixture(autouse=True, scope="session")
def _one_torch_thread():
    """One torch thread for the suite: its many small tensor ops run faster than with two
    threads on a 2-core machine (several times faster when the machine is busy)."""
    import torch

    threads = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(threads)


@pytest.fixture
def make_config(tmp_path: Path) -> Callable[..., DictConfig]:
    """Factory: ``make_config("train", ["trainer=cpu", ...])`` -> a composed, runnable config."""

    def factory(config_name: str = "train", overrides: Sequence[str] = ()) -> DictConfig:
        return compose_config(config_name, overrides, output_dir=tmp_path / "run")

    yield factory
    GlobalHydra.instance().clear()


@pytest.fixture(scope="session")
def tiny_multirun(tmp_path_factory) -> Path:
    """A real 2-job multirun (``model.sensors=none,full``, wandb offline) on tiny data, through
    ``python -m src.train``'s command line in this process (``run_app``: a fresh process would
    import torch and Lightning first; the DDP multirun of test_multirun.py runs the process)."""
    from tests.models.tiny_data import write_tiny
    from tests.tiny_runs import tiny_args

    root = write_tiny(tmp_path_factory.mktemp("tiny_multirun_data"), seqs=(1, 2), n_frames=8)
    sweep = tmp_path_factory.mktemp("tiny_multirun") / "sweep"
    args = ["--multirun", "model.sensors=none,full", "logger=wandb", *tiny_args(root, sweep)]
    with pytest.MonkeyPatch.context() as monkeypatch:
        assert run_app("train", args, monkeypatch) == 0
    return sweep


@pytest.fixture(scope="session")
def tiny_trained_runs(tmp_path_factory) -> dict[str, Path]:
    """One-step RsPoseNet (ResNet-18, gyroscope) and RsDepthNet runs on the tiny processed set
    (``tests.test_eval.trained_runs``), shared by the tests that read their checkpoints."""
    from tests.test_eval import trained_runs

    return trained_runs(tmp_path_factory.mktemp("tiny_trained_runs"))
