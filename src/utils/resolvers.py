"""OmegaConf resolvers the configs use; registered when ``src.utils`` is imported."""

from __future__ import annotations

from omegaconf import ListConfig, OmegaConf


def concat(*lists) -> ListConfig:
    """``${concat:${tags},[a,b]}`` -> one list with the items of every argument, in order (a
    ``ListConfig``: a plain list cannot be stored back by ``OmegaConf.resolve``, which
    ``--cfg job --resolve`` runs)."""
    out = []
    for items in lists:
        if items is None:
            continue
        is_list = isinstance(items, list | tuple) or OmegaConf.is_list(items)
        out.extend(items if is_list else [items])
    return OmegaConf.create(out)


def phase_epochs(phases, default=None):
    """``${phase_epochs:${oc.select:model.phases,null},10}`` -> the epochs of all training phases
    (so that ``trainer.max_epochs`` is derived from ``model.phases``, never typed twice), or
    ``default`` for a model without phases."""
    if phases is None:
        return default
    return sum(int(p["epochs"]) for p in phases)


def sweep_values(values) -> str:
    """``${sweep_values:${sweep.methods}}`` -> ``none,full``: a list of a sweep config as the
    values a sweeper's ``params`` entry sweeps (sweeps/sweep/imu_ablation.yaml)."""
    items = values if isinstance(values, list | tuple) or OmegaConf.is_list(values) else [values]
    return ",".join(str(v) for v in items)


def job_subdir(num, overrides: str = "") -> str:
    """``${job_subdir:${hydra.job.num},${hydra.job.override_dirname}}`` -> ``0_model.sensors-none``:
    a multirun job's folder, its number and the overrides that differ between the jobs (the fixed
    ones are left out of ``override_dirname`` by src/utils/cli.py); the number alone when none."""
    name = str(overrides).replace("/", "_")
    return f"{num}_{name}" if name else str(num)


def app_config_groups() -> str:
    """``${app_config_groups:}`` (help template): the groups of the running app and their options
    (:func:`src.utils.app_help.app_config_groups`)."""
    from src.utils.app_help import app_config_groups as groups

    return groups()


def register_resolvers() -> None:
    """Register the project's resolvers (idempotent)."""
    if not OmegaConf.has_resolver("concat"):
        OmegaConf.register_new_resolver("concat", concat)
    if not OmegaConf.has_resolver("phase_epochs"):
        OmegaConf.register_new_resolver("phase_epochs", phase_epochs)
    if not OmegaConf.has_resolver("sweep_values"):
        OmegaConf.register_new_resolver("sweep_values", sweep_values)
    if not OmegaConf.has_resolver("job_subdir"):
        OmegaConf.register_new_resolver("job_subdir", job_subdir)
    if not OmegaConf.has_resolver("app_config_groups"):
        OmegaConf.register_new_resolver("app_config_groups", app_config_groups)
