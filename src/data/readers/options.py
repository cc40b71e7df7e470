"""The shared input config: every key that says how to open a recording, one meaning everywhere.

:class:`CommonOptions` apply to every layout (the calibration's overrides); each reader adds its
own typed options dataclass (``src.data.readers.<layout>``). :func:`input_defaults` is the union
(one default per key, checked), stored by :func:`store_input_config` as the Hydra ConfigStore
node ``input_options`` that conf/correct.yaml and conf/calibrate.yaml compose, so the keys stay
top-level (``input=... lens=...``) and a new reader's options reach both commands at once.
:func:`input_options` turns a composed config into checked plain values (``readout_s=abc`` is
an error naming the key, never a traceback), and :func:`reader_options` hands a reader its own,
refusing a key set for a layout that does not read it (never ignored in silence).
"""

from __future__ import annotations

import typing
from dataclasses import MISSING, dataclass, fields
from typing import Any

from src.formats.recording import RecordingError

__all__ = [
    "INPUT_NODE",
    "CommonOptions",
    "NoOptions",
    "common_options",
    "input_defaults",
    "input_options",
    "reader_options",
    "store_input_config",
]

INPUT_NODE = "input_options"
"""The ConfigStore name of the shared input config."""


@dataclass(frozen=True)
class CommonOptions:
    """Options of every layout.

    Attributes:
        format: ``auto`` (each reader's ``detect``) or a name of ``src.data.readers.READERS``.
        calib: a Kalibr camchain replacing the layout's calibration (EuRoC, bags: default the
            one ``*camchain*.yaml`` beside the data); ``camera`` names its block (a bag: the
            block whose ``rostopic`` is the image topic).
        camera: the camchain block (EuRoC: also the ``mav0/<camera>`` folder).
        row_delay_s, readout_s: the readout (s between two rows, or first row to last)
            replacing the calibration's.
        timeshift_cam_imu: Kalibr's camera-IMU offset (s, ``t_imu = t_cam + shift``).
        readout_direction: ``top_to_bottom`` | ``bottom_to_top``.
        T_cam_imu: a 4 x 4 (or 3 x 3) camera-IMU transform replacing the calibration's, or
            ``estimate``: the stated one dropped, left to ``python -m src.calibrate`` (as a
            description file's ``T_cam_imu: estimate``).
    """

    format: str = "auto"
    calib: str | None = None
    camera: str = "cam0"
    row_delay_s: float | None = None
    readout_s: float | None = None
    timeshift_cam_imu: float | None = None
    readout_direction: str | None = None
    T_cam_imu: Any = None


@dataclass(frozen=True)
class NoOptions:
    """A layout with no options of its own."""


def _option_classes() -> list[type]:
    from src.data.readers import readers

    return [CommonOptions, *(r.options for r in readers())]


def input_defaults() -> dict[str, Any]:
    """Every input key with its default (the union of :class:`CommonOptions` and each reader's
    options). A key two readers declare must have one default (asserted)."""
    out: dict[str, Any] = {}
    for cls in _option_classes():
        for f in fields(cls):
            default = None if f.default is MISSING else f.default
            assert out.get(f.name, default) == default, f"{cls.__name__}.{f.name}: two defaults"
            out[f.name] = default
    return out


def store_input_config() -> None:
    """Store :func:`input_defaults` as the ConfigStore node :data:`INPUT_NODE` (the entry points
    call it before Hydra composes their config)."""
    from hydra.core.config_store import ConfigStore

    ConfigStore.instance().store(name=INPUT_NODE, node=input_defaults())


def _types() -> dict[str, Any]:
    out: dict[str, Any] = {}
    for cls in _option_classes():
        out.update(typing.get_type_hints(cls))
    return out


def _coerce(key: str, value: Any, kind: Any) -> Any:
    if value is None or kind is Any:
        return value
    if kind is bool:
        if isinstance(value, bool):
            return value
        if isinstance(value, str) and value.lower() in ("true", "false"):
            return value.lower() == "true"
        raise RecordingError(f"{key}={value!r}: must be true or false")
    if float in typing.get_args(kind):
        if isinstance(value, bool):
            raise RecordingError(f"{key}={value!r}: must be a number")
        try:
            return float(value)
        except (TypeError, ValueError):
            raise RecordingError(f"{key}={value!r}: must be a number") from None
    if isinstance(value, dict | list):
        raise RecordingError(f"{key}={value!r}: must be a single value, not a list or mapping")
    return str(value)


def input_options(cfg: Any) -> dict[str, Any]:
    """The input keys of a composed config (``cfg.input`` excluded) as checked plain values;
    a key absent from ``cfg`` takes its default.

    Raises:
        RecordingError: a value of the wrong type (the key named).
    """
    from omegaconf import OmegaConf

    types = _types()
    out = {}
    for key, default in input_defaults().items():
        value = cfg.get(key, default) if hasattr(cfg, "get") else getattr(cfg, key, default)
        if OmegaConf.is_config(value):
            value = OmegaConf.to_container(value, resolve=True)
        out[key] = _coerce(key, value, types[key])
    return out


def reader_options(reader: Any, keys: dict[str, Any], where: str) -> Any:
    """``reader.options`` built from ``keys`` (the input keys given); a key of another reader
    set to a value other than its default is refused (``where`` names the input).

    Raises:
        RecordingError: such a key (naming the reader's own keys), a value of the wrong type.
    """
    own = {f.name for f in fields(reader.options)}
    common = {f.name for f in fields(CommonOptions)}
    defaults = input_defaults()
    types = _types()
    stray = sorted(
        k
        for k, v in keys.items()
        if k not in own and k not in common and v is not None and v != defaults.get(k)
    )
    if stray:
        raise RecordingError(
            f"{where} is read by the {reader.name} reader, which has no option "
            f"{', '.join(f'{k}=' for k in stray)} (its own: {sorted(own) or 'none'}; every layout: "
            f"{sorted(common - {'format'})}; docs/formats.md)"
        )
    return reader.options(**{k: _coerce(k, keys[k], types[k]) for k in own if k in keys})


def common_options(keys: dict[str, Any]) -> CommonOptions:
    """The :class:`CommonOptions` of ``keys`` (checked types)."""
    types = _types()
    return CommonOptions(
        **{
            f.name: _coerce(f.name, keys[f.name], types[f.name])
            for f in fields(CommonOptions)
            if f.name in keys
        }
    )
