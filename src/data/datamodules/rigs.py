"""Simulated sequences of many rigs in one training set (``data=sim_rigs``): models for any camera.

:class:`SimRigsDataModule` records and processes every rig of a list (or of a seeded random draw,
:func:`random_rigs`) into one raw folder and one processed folder, each rig under sequence numbers
of its own (``dataset-seq<N>`` / ``seq<NN>``), so the processed set reads like any other
(:class:`~src.data.datamodules.processed.ProcessedDataModule`) while its sequences differ in image
size, intrinsics, readout, IMU rate and noise and motion. Frames of different sizes never share a
batch (:class:`~src.data.datamodules.processed.SizeBatchSampler`).

A rig (one entry of ``rigs``)::

    {seqs: [3, 4], sim: {raw_resolution: [448, 256], fov_deg: 95, readout_s: 0.021,
                         imu: {rate_hz: 400}, preset: fast}, prepare: {resolution: [224, 128]}}

``sim`` holds :class:`src.sim.config.SimConfig` fields on top of the data module's common ``sim``
settings, ``prepare`` :func:`src.data.prepare.prepare_dataset` keywords on top of its common
``prepare``. Rigs are recorded top-to-bottom (the processing's readout); a network whose rows
carry signed times (an IMU-window pose network) serves bottom-to-top cameras too.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from omegaconf import OmegaConf

from src.data.datamodules.processed import SimTumRsDataModule, _plain
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = ["SimRigsDataModule", "random_rigs"]

# processed sizes of the random rigs (multiples of 32, the networks' input rule), aspect 1 to 1.75
_SIZES = ((128, 96), (160, 128), (192, 128), (224, 128), (160, 160), (256, 192), (224, 160))
_RANDOM_KEYS = {"count", "seqs_per_rig", "first_seq", "seed", "sizes", "fov_deg", "readout_ms",
                "imu_rate_hz", "noise_scale", "presets", "raw_scale"}  # fmt: skip


def random_rigs(
    count: int,
    seqs_per_rig: int = 2,
    first_seq: int = 1,
    seed: int = 0,
    sizes: Sequence[Sequence[int]] = _SIZES,
    fov_deg: Sequence[float] | None = (70.0, 120.0),
    readout_ms: Sequence[float] = (8.0, 40.0),
    imu_rate_hz: Sequence[float] = (100.0, 1000.0),
    noise_scale: Sequence[float] = (0.5, 2.0),
    presets: Sequence[str] = ("handheld", "handheld", "slow", "fast", "pan"),
    raw_scale: int = 2,
) -> list[dict[str, Any]]:
    """``count`` rigs drawn from ``seed`` (the same list on every machine).

    Each rig: a processed size from ``sizes`` (raw = ``raw_scale`` times it, same aspect), a
    horizontal field of view uniform in ``fov_deg`` (None: the TUM rig's lens), a readout
    uniform in ``readout_ms``, an IMU rate log-uniform in ``imu_rate_hz``, the BMI160 noise
    densities times a factor log-uniform in ``noise_scale``, a motion preset from ``presets``;
    sequences ``first_seq + seqs_per_rig * i`` onwards, each its own scene
    (:class:`src.sim.config.SimConfig` seeds scenes by sequence).
    """
    from src.sim.config import ImuConfig

    if int(count) < 1 or int(seqs_per_rig) < 1:
        raise UserError(f"random_rigs: count and seqs_per_rig must be >= 1, got {count}, "
                        f"{seqs_per_rig}")  # fmt: skip
    rng = np.random.default_rng(int(seed))
    base = ImuConfig()
    rigs = []
    for i in range(int(count)):
        w, h = (int(x) for x in sizes[int(rng.integers(len(sizes)))])
        scale = float(np.exp(rng.uniform(*np.log(noise_scale))))
        rate = float(np.exp(rng.uniform(*np.log(imu_rate_hz))))
        start = int(first_seq) + int(seqs_per_rig) * i
        rigs.append(
            {
                "seqs": list(range(start, start + int(seqs_per_rig))),
                "sim": {
                    "raw_resolution": [raw_scale * w, raw_scale * h],
                    "readout_s": round(float(rng.uniform(*readout_ms)) * 1e-3, 5),
                    "preset": str(presets[int(rng.integers(len(presets)))]),
                    "imu": {
                        "rate_hz": round(rate, 1),
                        "gyro_noise_density": base.gyro_noise_density * scale,
                        "acc_noise_density": base.acc_noise_density * scale,
                    },
                },
                "prepare": {"resolution": [w, h]},
            }
        )
        # drawn either way, so that the other draws stay the same with fov_deg=None
        fov = float(rng.uniform(*(fov_deg or (0.0, 1.0))))
        if fov_deg is not None:
            rigs[-1]["sim"]["fov_deg"] = round(fov, 2)
    return rigs


def _merged(common: Mapping[str, Any], own: Mapping[str, Any]) -> dict[str, Any]:
    """``own`` on top of ``common``, nested mappings (``imu``, ``motion``) merged key by key."""
    out = dict(common)
    for k, v in own.items():
        out[k] = _merged(out[k], v) if isinstance(v, Mapping) and isinstance(out.get(k), Mapping) \
            else v  # fmt: skip
    return out


class SimRigsDataModule(SimTumRsDataModule):
    """Simulated sequences of many rigs (module docstring), recorded and processed when absent.

    Args:
        raw_dir: where the raw recordings of every rig go (``dataset-seq<N>``).
        rigs: the rigs (module docstring); None = ``random`` only.
        random: keywords of :func:`random_rigs` (``count`` rigs drawn from ``seed``), appended
            to ``rigs``; None = none.
        sim: settings every rig shares (``frames``, ``seed``, ``progress``...).
        prepare: processing settings every rig shares (``correction_iters``...).
        **kwargs: those of :class:`SimTumRsDataModule` (``root``, ``test_seqs``, ``sim_dir``...).
    """

    def __init__(
        self,
        raw_dir: str | os.PathLike,
        rigs: Sequence[Mapping[str, Any]] | None = None,
        random: Mapping[str, Any] | None = None,
        sim: dict[str, Any] | None = None,
        prepare: dict[str, Any] | None = None,
        **kwargs: Any,
    ) -> None:
        # plain (checkpointed) hyper-parameters: Lightning reads them from this frame too
        rigs, random, sim, prepare = (
            OmegaConf.to_container(v, resolve=True) if OmegaConf.is_config(v) else v
            for v in (rigs, random, sim, prepare)
        )
        kwargs = {
            k: OmegaConf.to_container(v) if OmegaConf.is_config(v) else v for k, v in kwargs.items()
        }
        listed = [dict(r) for r in rigs or []]
        if random:
            unknown = sorted(set(random) - _RANDOM_KEYS)
            if unknown:
                raise UserError(f"data.random: unknown keys {unknown} (known: "
                                f"{sorted(_RANDOM_KEYS)})")  # fmt: skip
            listed += random_rigs(**random)
        if not listed:
            raise UserError("data=sim_rigs needs data.rigs=[...] or data.random={count: N, ...}")
        seen: dict[int, int] = {}
        for i, rig in enumerate(listed):
            unknown = sorted(set(rig) - {"seqs", "sim", "prepare"})
            if unknown or not rig.get("seqs"):
                raise UserError(f"data.rigs[{i}]: a rig holds seqs (required), sim and prepare; "
                                f"got keys {sorted(rig)}")  # fmt: skip
            for s in rig["seqs"]:
                if int(s) in seen:
                    raise UserError(f"data.rigs[{i}]: sequence {s} is also rig {seen[int(s)]}'s "
                                    "(each rig needs sequence numbers of its own)")  # fmt: skip
                seen[int(s)] = i
        super().__init__(raw_dir=raw_dir, sim=sim, prepare=prepare, **kwargs)
        self.rigs = [
            {
                "seqs": [int(s) for s in rig["seqs"]],
                "sim": _merged(self.sim, _plain(rig.get("sim"))),
                "prepare": _merged(self.prepare, _plain(rig.get("prepare"))),
            }
            for rig in listed
        ]

    @property
    def required_seqs(self) -> list[int]:
        return sorted(s for rig in self.rigs for s in rig["seqs"])

    def make(self) -> None:
        """Record and process every rig's sequences (both steps resume)."""
        from src.data.prepare import prepare_dataset
        from src.sim import record_dataset

        for i, rig in enumerate(self.rigs):
            log.info(
                f"rig {i + 1}/{len(self.rigs)} (sequences {rig['seqs']}): "
                + ", ".join(f"{k}={v}" for k, v in rig["sim"].items() if k != "progress")
            )
            record_dataset(self.raw_dir, **{**rig["sim"], "seqs": rig["seqs"]})
            prepare_dataset(self.raw_dir, self.root, **{**rig["prepare"], "seqs": rig["seqs"]})
