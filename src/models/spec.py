"""What a checkpoint needs to rebuild its model on its own: the model spec.

A LightningModule's checkpoint holds its weights and its own hyper-parameters, but the network is
passed to it already built (Hydra instantiates ``model.net``), so the network's settings and the
camera its training images came from would otherwise live only in the run's ``.hydra`` folder.
The model spec closes that gap; the LightningModules write it into
``checkpoint["hyper_parameters"]["model_spec"]`` whenever Lightning saves a checkpoint:

```
model_spec:
  version: 1
  module: src.models.pose_module.RsPoseLitModule    # the LightningModule class
  net: {_target_: src.models.components.rsposenet.RsPoseNet, backbone: resnet18, ...}
  input:                                             # the network's input camera, or null
    width: 160
    height: 128
    intrinsics: [fx, fy, cx, cy]                     # pinhole, pixels, of the training images
    row_delay_s: 0.000237                            # seconds between two processed rows, or null
```

``net`` holds every argument its constructor was called with (:func:`recorded_init` records them),
so ``hydra.utils.instantiate(spec["net"])`` rebuilds the same architecture.
"""

from __future__ import annotations

import functools
import inspect
import logging
import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np

log = logging.getLogger(__name__)

__all__ = [
    "SPEC_KEY",
    "SPEC_VERSION",
    "add_model_spec",
    "input_camera_of",
    "model_spec",
    "plain",
    "recorded_init",
]

SPEC_KEY = "model_spec"
SPEC_VERSION = 1
# pairs of training sequences whose different cameras were already warned about
_WARNED: set[tuple[str, str]] = set()


def plain(value: Any) -> Any:
    """``value`` as plain Python (dict, list, str, int, float, bool, None) for a checkpoint.

    Tuples become lists, numpy scalars and arrays their Python values, OmegaConf containers dicts
    and lists. Anything else raises ``TypeError`` (a spec must load with ``weights_only=True``).
    """
    from omegaconf import OmegaConf

    if OmegaConf.is_config(value):
        value = OmegaConf.to_container(value, resolve=True)
    if value is None or isinstance(value, bool | int | float | str):
        return value
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [plain(v) for v in value]
    raise TypeError(f"cannot store {type(value).__name__} {value!r} in a model spec")


def recorded_init(cls: type) -> type:
    """Class decorator: every instance keeps its constructor arguments in ``init_args``.

    ``init_args`` is ``{"_target_": "<module>.<Class>", <every argument, defaults included>}``,
    plain Python (:func:`plain`), so ``hydra.utils.instantiate(net.init_args)`` builds the same
    network again (with fresh weights).
    """
    init = cls.__init__
    signature = inspect.signature(init)
    target = f"{cls.__module__}.{cls.__qualname__}"

    @functools.wraps(init)
    def __init__(self, *args: Any, **kwargs: Any) -> None:
        init(self, *args, **kwargs)
        bound = signature.bind(self, *args, **kwargs)
        bound.apply_defaults()
        arguments = dict(bound.arguments)
        arguments.pop(next(iter(signature.parameters)))  # self
        self.init_args = {"_target_": target, **plain(arguments)}

    cls.__init__ = __init__
    return cls


def input_camera_of(sequences: Iterable[Any]) -> dict[str, Any] | None:
    """The input camera of a network's training sequences, or None when there is none.

    Args:
        sequences: ``src.data.processed.ProcessedSequence`` objects (``width``, ``height``,
            ``intrinsics`` and, where known, ``row_delay_s``), e.g. a DataModule's
            ``sequences.values()``.

    Sequences of different sizes or intrinsics (beyond 1e-6 relative) give None, with a warning
    (once per process): the network then has no single input camera.
    """
    seqs = list(sequences)
    if not seqs:
        return None
    first = seqs[0]
    k0 = np.asarray(first.intrinsics, dtype=np.float64)
    for seq in seqs[1:]:
        k = np.asarray(seq.intrinsics, dtype=np.float64)
        if (seq.width, seq.height) != (first.width, first.height) or not np.allclose(
            k, k0, rtol=1e-6, atol=0.0
        ):
            pair = (str(first.root), str(seq.root))
            if pair not in _WARNED:  # once per process: every checkpoint save asks again
                _WARNED.add(pair)
                log.warning(
                    f"training sequences {first.root} and {seq.root} have different cameras; "
                    "the checkpoint records no input camera"
                )
            return None
    try:
        row_delay = getattr(first, "row_delay_s", None)
    except (ValueError, OSError) as err:  # an unreadable prepare_meta.json: not recorded
        log.warning(f"{first.root}: no row delay for the checkpoint ({err})")
        row_delay = None
    row_delay = float(row_delay) if isinstance(row_delay, int | float) else None
    if row_delay is not None and not (math.isfinite(row_delay) and row_delay > 0):
        row_delay = None
    return {
        "width": int(first.width),
        "height": int(first.height),
        "intrinsics": [float(x) for x in k0],
        "row_delay_s": row_delay,
    }


def model_spec(module: Any, camera: Mapping[str, Any] | None = None) -> dict[str, Any]:
    """The spec of a LightningModule (see the module docstring).

    Args:
        module: an ``RsPoseLitModule`` or ``RsDepthLitModule`` whose ``net`` was built by a
            :func:`recorded_init` class.
        camera: the input camera; default :func:`input_camera_of` the module's trainer's
            DataModule (None when there is none).

    Raises:
        TypeError: the network does not record its constructor arguments.
    """
    net = module.net
    if not hasattr(net, "init_args"):
        raise TypeError(
            f"{type(net).__name__} does not record its constructor arguments "
            "(decorate it with src.models.spec.recorded_init)"
        )
    if camera is None:
        trainer = getattr(module, "_trainer", None)
        datamodule = getattr(trainer, "datamodule", None) if trainer is not None else None
        seqs = getattr(datamodule, "sequences", None) or {}
        camera = input_camera_of(seqs.values())
    cls = type(module)
    return {
        "version": SPEC_VERSION,
        "module": f"{cls.__module__}.{cls.__qualname__}",
        "net": dict(net.init_args),
        "input": plain(dict(camera)) if camera is not None else None,
    }


def add_model_spec(module: Any, checkpoint: dict[str, Any]) -> None:
    """Write ``module``'s spec into a checkpoint being saved (its ``on_save_checkpoint``)."""
    hparams = dict(checkpoint.get("hyper_parameters") or {})  # a copy: never the module's own
    hparams[SPEC_KEY] = model_spec(module)
    checkpoint["hyper_parameters"] = hparams
