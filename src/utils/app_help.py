"""The config groups each entry point's ``--help`` lists: only the groups its own config uses.

Every entry config (``conf/<app>.yaml``) shares the ``conf/`` folder, so Hydra's stock help
(``$APP_CONFIG_GROUPS``) lists every group of every app: ``model`` and ``trainer`` under
``src.simulate``, and never the groups that only a config's search path adds (``sweep``, from
``sweeps/sweep/``). ``conf/hydra/default.yaml`` puts ``${app_config_groups:}`` in the help
template instead, which lists:

- the groups of the app's defaults list, with the options found on the app's search path;
- for ``experiment``: the training experiments under ``src.train`` and the evaluation-only ones
  (``eval_only: true``, e.g. ``generalization_whu``) under ``src.eval``;
- ``hydra/launcher`` and ``hydra/sweeper`` (``--multirun`` on a SLURM cluster, Optuna).
"""

from __future__ import annotations

from pathlib import Path

import yaml

__all__ = ["app_config_groups", "defaults_groups"]

CONF_DIR = Path(__file__).resolve().parents[2] / "conf"
HYDRA_GROUPS = ("hydra/launcher", "hydra/sweeper")
# the apps that run evaluation experiments (the others run training ones)
EVAL_APPS = ("eval",)


def defaults_groups(config_name: str, conf_dir: Path = CONF_DIR) -> list[str]:
    """The config groups named in the defaults list of ``conf/<config_name>.yaml``, in order."""
    data = yaml.safe_load((conf_dir / f"{config_name}.yaml").read_text()) or {}
    groups = []
    for entry in data.get("defaults") or []:
        if not isinstance(entry, dict):
            continue
        for key, option in entry.items():
            group = str(key).replace("optional ", "").replace("override ", "").strip()
            # a group whose option follows others (``debug/model: ${debug}_${model}``) is no choice
            if group != "hydra" and not group.startswith("/") and "${" not in str(option):
                groups.append(group)
    return groups


def _eval_only(option: str, conf_dir: Path) -> bool:
    path = conf_dir / "experiment" / f"{option}.yaml"
    if not path.is_file():
        return False
    return bool((yaml.safe_load(path.read_text()) or {}).get("eval_only"))


def app_config_groups() -> str:
    """``group: option, option`` lines of the running app (a resolver of the help template)."""
    from hydra.core.global_hydra import GlobalHydra
    from hydra.core.hydra_config import HydraConfig

    name = HydraConfig.get().job.config_name
    loader = GlobalHydra.instance().config_loader()
    lines = []
    for group in [*defaults_groups(name), *HYDRA_GROUPS]:
        options = sorted(loader.get_group_options(group, config_name=name))
        if group == "experiment":
            options = [o for o in options if _eval_only(o, CONF_DIR) == (name in EVAL_APPS)]
        if group == "local":
            lines.append("local: your own paths, git-ignored (conf/local/default.yaml)")
            continue
        if options:
            lines.append(f"{group}: {', '.join(options)}")
    return "\n".join(lines)
