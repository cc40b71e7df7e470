"""The command line of every Hydra entry point, checked before the app starts.

Hydra answers a misspelt key with "Could not override 'model.backbon'. To append to your config
use +model.backbon=..." (advice that runs the typo silently ignored), a misspelt group option
with the whole list of options, and runs a sweep whose fixed override replaces what the sweeper
varies (``model.phases=[...]`` beside a sampled ``model.phases.0.lr``: every trial runs the
list). :func:`checked_command_line` goes above ``@hydra.main`` of each entry point::

    @checked_command_line("train")
    @hydra.main(version_base="1.3", config_path="../conf", config_name="train")
    @report_user_errors
    def main(cfg): ...

and, before Hydra runs the app, composes the app's config from the command line's overrides (the
first value of a sweep) with Hydra's own composition and refuses, with one ``error:`` line and
exit code 2 (:data:`src.utils.errors.USER_ERROR_EXIT`):

- an unknown key or group name: ``unknown option 'model.backbon'; did you mean
  'model.backbone'?`` (the closest keys of the composed config and group names);
- an unknown group option: the three closest options of that group;
- a ``+key=value`` that no code reads: one whose parent is neither an object built from the
  config (a node with ``_target_``, whose constructor checks its arguments) nor an open mapping
  meant for extra keys (an empty ``{}`` in the composed config, e.g. ``calibration: {}`` of
  conf/correct.yaml, ``compare: {}`` of conf/eval.yaml) nor Hydra's own settings;
- in a multirun, a fixed override that replaces what the sweeper varies, or a part of it
  (``model.phases=[...]`` against ``model.phases.0.lr``; the same key twice under the basic
  sweeper, which would run the fixed value in every job).

It works from the composed config, not from a list of keys, so it follows every config group and
ConfigStore node the apps compose. In a multirun it also names each job folder by what differs
between the jobs: the fixed overrides go to ``hydra.job.config.override_dirname.exclude_keys``,
and ``hydra.sweep.subdir`` (conf/hydra/default.yaml) is ``<job number>_<swept overrides>``
(``0_model.sensors-none``).

Only Hydra and OmegaConf are imported here: the check costs a fraction of ``import torch``.
"""

from __future__ import annotations

import difflib
import functools
import os
import sys
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from src.utils.errors import USER_ERROR_EXIT, UserError

__all__ = [
    "CONF_DIR",
    "PROJECT_ROOT",
    "check_overrides",
    "checked_command_line",
    "closest",
    "set_project_root",
]

PROJECT_ROOT = Path(__file__).resolve().parents[2]
CONF_DIR = PROJECT_ROOT / "conf"
F = TypeVar("F", bound=Callable[..., Any])
# where a ``+key=`` is Hydra's business (hydra.job.env_set, launcher fields, ...)
_HYDRA_PREFIX = "hydra."
# the sweeper settings that hold the searched keys: their children are keys of the app
_SWEEP_PARAMS = "hydra.sweeper.params."


def set_project_root() -> Path:
    """Point ``PROJECT_ROOT`` (used by ``conf/paths``) at the repository root unless already set."""
    os.environ.setdefault("PROJECT_ROOT", str(PROJECT_ROOT))
    return Path(os.environ["PROJECT_ROOT"])


def closest(word: str, candidates: Iterable[str], n: int = 1) -> list[str]:
    """The ``n`` candidates closest to ``word`` (difflib's ratio >= 0.6), closest first."""
    return difflib.get_close_matches(word, sorted(set(candidates)), n=n, cutoff=0.6)


def _dotted_keys(node: Any, prefix: str = "") -> list[str]:
    """Every dotted key of a composed config (mappings only; lists count as leaves)."""
    from omegaconf import DictConfig

    keys = []
    if isinstance(node, DictConfig):
        for key in node:
            path = f"{prefix}{key}"
            keys.append(path)
            try:
                child = node._get_node(key)
            except Exception:  # pragma: no cover - a node OmegaConf cannot hand out
                continue
            if isinstance(child, DictConfig):
                keys += _dotted_keys(child, path + ".")
    return keys


class _App:
    """The config of one app, composed with Hydra's compose API (the app's search path)."""

    def __init__(self, config_name: str, conf_dir: Path) -> None:
        from hydra import initialize_config_dir
        from hydra.core.global_hydra import GlobalHydra

        self.name = config_name
        GlobalHydra.instance().clear()
        self._init = initialize_config_dir(str(conf_dir), version_base="1.3")
        self._init.__enter__()
        self.loader = GlobalHydra.instance().config_loader()

    def close(self) -> None:
        self._init.__exit__(None, None, None)

    def compose(self, overrides: Sequence[str]) -> Any:
        from hydra import compose

        return compose(self.name, overrides=list(overrides), return_hydra_config=True)

    def groups(self) -> list[str]:
        """Every config group on the app's search path (``model``, ``hydra/launcher``, ...)."""
        out: list[str] = []

        def walk(parent: str) -> None:
            for group in self.loader.list_groups(parent):
                path = f"{parent}/{group}" if parent else group
                out.append(path)
                walk(path)

        walk("")
        return out

    def options(self, group: str) -> list[str]:
        return list(self.loader.get_group_options(group, config_name=self.name))


# options renamed by issue 30's "one name per quantity" (docs/conventions.md, "Names"): the old
# name's refusal says the new one
RENAMED_OPTIONS = {
    "row_dt": "row_delay_s",  # old name (src.eval)
    "line_delay_steps": "row_delay_steps",  # old name (src.calibrate)
    "estimate_line_delay": "estimate_row_delay",  # old name (src.calibrate)
    "max_line_delay_rel_sigma": "max_row_delay_rel_sigma",  # old name (src.calibrate)
}


def _unknown(key: str, app: _App, cfg: Any) -> UserError:
    """``unknown option 'key'; did you mean ...?`` from the config's keys and the group names
    (an option renamed since, :data:`RENAMED_OPTIONS`: its new name)."""
    parent, _, leaf = key.rpartition(".")
    if leaf in RENAMED_OPTIONS:
        new = f"{parent}.{RENAMED_OPTIONS[leaf]}" if parent else RENAMED_OPTIONS[leaf]
        return UserError(f"unknown option '{key}': it was renamed '{new}' (docs/conventions.md)")
    known = _dotted_keys(cfg) if cfg is not None else []
    if not key.startswith(_HYDRA_PREFIX):
        known = [k for k in known if not k.startswith(_HYDRA_PREFIX) and k != "hydra"]
    groups = [g.replace("/", ".") if "." in key else g for g in app.groups()]
    parent, _, _ = key.rpartition(".")
    siblings = [k for k in known if k.rpartition(".")[0] == parent] if parent else []
    close = closest(key, siblings) or closest(key, [*known, *groups])
    hint = (
        f"; did you mean '{close[0]}'?"
        if close
        else f" (python -m src.{app.name} --help lists them)"
    )
    return UserError(f"unknown option '{key}'{hint}")


def _single_value(override: Any) -> str | None:
    """The override as a single-run override (a sweep's first value); None: not one value."""
    if not override.is_sweep_override():
        return override.input_line
    if override.is_discrete_sweep():
        first = next(iter(override.sweep_string_iterator()), None)
        return None if first is None else f"{override.get_key_element()}={first}"
    return None  # an interval (Optuna's tag(log, interval(...))): no value to compose with


def _group_error(err: Exception, app: _App) -> UserError | None:
    """A missing group option -> the three closest options of its group."""
    from hydra.errors import MissingConfigException

    if not isinstance(err, MissingConfigException) or not err.missing_cfg_file:
        return None
    group, _, option = str(err.missing_cfg_file).rpartition("/")
    if not group:
        return None
    options = list(err.options or app.options(group))
    if not options:
        return _unknown(group.replace("/", "."), app, None)
    close = closest(option, options, n=3) or sorted(options)[:3]
    return UserError(
        f"unknown option {group}={option}; the closest of the {len(options)} options: "
        + ", ".join(close)
    )


def _key_of(message: str) -> str | None:
    import re

    for pattern in (
        r"Could not override '([^']+)'",
        r"Could not delete from config\. '([^']+)' does not exist",
        r"Key '([^']+)' is not in struct",
    ):
        found = re.search(pattern, message)
        if found:
            return found.group(1)
    return None


_ABSENT = object()


def _has(cfg: Any, key: str) -> bool:
    """``key`` (dotted) is in the composed config (a null or ``???`` value counts)."""
    from omegaconf import OmegaConf

    return OmegaConf.select(cfg, key, default=_ABSENT, throw_on_missing=False) is not _ABSENT


def _is_open(parent: Any) -> bool:
    """A mapping a ``+key`` may extend: an object's arguments (``_target_``) or an empty dict."""
    from omegaconf import DictConfig

    return isinstance(parent, DictConfig) and ("_target_" in parent or len(parent) == 0)


def _sampled_keys(cfg: Any, overrides: Sequence[Any], varied_only: bool = False) -> list[str]:
    """The keys of ``hydra.sweeper.params`` and the swept command-line overrides.
    ``varied_only``: leave out a param with one value (``data: sim_table2_realistic``: every job
    runs it, so a command-line override of a part of it, ``data.root=``, varies nothing)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from omegaconf import OmegaConf

    params = OmegaConf.select(cfg, "hydra.sweeper.params", default=None)
    keys = [str(k) for k in params] if params is not None else []
    if varied_only and keys:
        parser = OverridesParser.create()
        values = OmegaConf.to_container(params, resolve=True)

        def varied(key: str) -> bool:
            try:
                return parser.parse_override(f"{key}={values[key]}").is_sweep_override()
            except Exception:  # not one plain value: taken as varied (the strict side)
                return True

        keys = [k for k in keys if varied(k)]
    return keys + [o.key_or_group for o in overrides if o.is_sweep_override()]


def _sweep_conflicts(cfg: Any, overrides: Sequence[Any]) -> None:
    """Refuse a fixed override that replaces what the sweeper varies (or a part of it)."""
    from omegaconf import OmegaConf

    sampled = _sampled_keys(cfg, overrides, varied_only=True)
    optuna = "optuna" in str(OmegaConf.select(cfg, "hydra.sweeper._target_", default=""))
    for fixed in overrides:
        if fixed.is_sweep_override() or fixed.is_hydra_override() or fixed.is_delete():
            continue
        key = fixed.key_or_group
        for swept in sampled:
            if key == swept and optuna:
                continue  # Optuna takes a fixed value out of its search space (its documented way)
            if key == swept or swept.startswith(key + ".") or key.startswith(swept + "."):
                example = " (e.g. model.phases.1.epochs=1)" if key == "model.phases" else ""
                raise UserError(
                    f"{fixed.input_line} replaces {swept}, which the sweep varies: every job "
                    f"would run the fixed value. Override the parts the sweep does not vary "
                    f"one by one{example}, or drop {key}= from the command line"
                )


def check_overrides(
    config_name: str, args: Sequence[str], multirun: bool = False, conf_dir: Path = CONF_DIR
) -> list[str]:
    """Check the overrides ``args`` of ``python -m src.<config_name>`` (see the module docstring).

    Args:
        config_name: the app's entry config (``conf/<config_name>.yaml``).
        args: the overrides of its command line.
        multirun: ``--multirun`` is on the command line (a config may also ask for it:
            ``hydra.mode: MULTIRUN`` of conf/hparams_search/).

    Returns:
        In a multirun, the keys of the fixed (not swept) overrides (the job folders' names leave
        them out); else nothing.

    Raises:
        UserError: an unknown key, group or group option, a ``+key`` no code reads, a fixed
            override that replaces a swept key.
    """
    from hydra.core.override_parser.overrides_parser import OverridesParser
    from hydra.errors import ConfigCompositionException, OverrideParseException
    from omegaconf import OmegaConf
    from omegaconf.errors import OmegaConfBaseException

    try:
        overrides = OverridesParser.create().parse_overrides(list(args))
    except OverrideParseException:
        return []  # Hydra's own message names the malformed override
    app = _App(config_name, conf_dir)
    try:
        groups = set(app.groups())
        single = [s for s in (_single_value(o) for o in overrides) if s is not None]
        try:
            cfg = app.compose(single)
        except (ConfigCompositionException, OmegaConfBaseException) as err:
            user = _group_error(err, app)
            if user is not None:
                raise user from None
            key = _key_of(str(err))
            if key is None:
                return []  # not a key or group error: Hydra's message stands
            if key.startswith(_SWEEP_PARAMS):  # a dotted key cannot be addressed inside params
                name = key[len(_SWEEP_PARAMS) :]
                raise UserError(
                    f"{key}: give a searched key's values as {name}=<sweep> instead (e.g. "
                    f"{name}=range(1,3), or {name}='tag(log, interval(1e-4, 1e-3))')"
                ) from None
            # the config the rest composes to, for the closest keys
            rest = [s for s, o in zip(single, overrides, strict=False) if o.key_or_group != key]
            try:
                base = app.compose([s for s in rest if "=" in s and s.split("=")[0] in groups])
            except (ConfigCompositionException, OmegaConfBaseException):
                base = None
            raise _unknown(key, app, base) from None
        # a "+key=" that no code reads (the composed config without the additions)
        adds = [o for o in overrides if (o.is_add() or o.is_force_add())]
        if adds:
            plain = [_single_value(o) for o in overrides if o not in adds]
            base = app.compose([s for s in plain if s is not None])
            for o in adds:
                key = o.key_or_group
                if key in groups or key.startswith(_HYDRA_PREFIX):
                    continue
                if _has(base, key):
                    continue
                parent_key = key.rpartition(".")[0]
                parent = OmegaConf.select(base, parent_key, default=None) if parent_key else base
                if parent_key and _is_open(parent):
                    continue
                raise _unknown(key, app, base)
        multirun = multirun or str(OmegaConf.select(cfg, "hydra.mode")) == "RunMode.MULTIRUN"
        if multirun:
            _sweep_conflicts(cfg, overrides)
        # the keys a sweep samples, named in hydra.sweeper.params, are keys of the app
        for key in _sampled_keys(cfg, []):
            if key not in groups and not _has(cfg, key):
                raise UserError(f"hydra.sweeper.params: {_unknown(key, app, cfg)}")
        fixed = [o.key_or_group for o in overrides if not o.is_sweep_override()]
        return [k for k in fixed if not k.startswith("hydra")] if multirun else []
    finally:
        app.close()


def _command_line_overrides(argv: Sequence[str]) -> tuple[list[str], bool, bool]:
    """(overrides, whether the app runs, whether it is a multirun) of Hydra's command line."""
    from hydra._internal.utils import get_args_parser

    args, _ = get_args_parser().parse_known_args(list(argv))
    runs = not (
        args.help
        or args.hydra_help
        or args.info
        or args.shell_completion
        or args.config_name
        or args.config_path
        or args.config_dir
        or args.experimental_rerun
    )
    return list(args.overrides), runs, bool(args.multirun)


def checked_command_line(config_name: str) -> Callable[[F], F]:
    """Decorate an entry point's ``@hydra.main`` function: check ``sys.argv`` before it runs."""

    def decorate(hydra_main: F) -> F:
        @functools.wraps(hydra_main)
        def wrap(*args: Any, **kwargs: Any) -> Any:
            if args or kwargs:  # called with a config (tests): Hydra's own path
                return hydra_main(*args, **kwargs)
            set_project_root()
            overrides, runs, multirun = _command_line_overrides(sys.argv[1:])
            if runs:
                try:
                    fixed = check_overrides(config_name, overrides, multirun)
                except UserError as err:
                    print(f"error: {err}", file=sys.stderr, flush=True)
                    raise SystemExit(USER_ERROR_EXIT) from None
                if fixed and not any("override_dirname.exclude_keys" in o for o in overrides):
                    # a multirun's job folders are named by the swept overrides only
                    keys = ",".join(f"'{k}'" for k in dict.fromkeys(fixed))
                    at = sys.argv.index(
                        overrides[0], 1
                    )  # among the overrides: argparse reads one run
                    sys.argv.insert(at, f"hydra.job.config.override_dirname.exclude_keys=[{keys}]")
            return hydra_main()

        return wrap  # type: ignore[return-value]

    return decorate
