"""LightningDataModules on processed sequences (``docs/formats.md``).

- :class:`ProcessedDataModule` (``data=tumrs``): any processed folder, the paper's split by default
  (test sequences 2 and 7; of the other sequences the frames from 45% to 55% validate, the rest
  train).
- :class:`SimTumRsDataModule` (``data=sim_tumrs``, the quick start's): the same on simulated
  sequences, recorded (``src.sim.record_dataset``) and processed
  (``src.data.prepare.prepare_dataset``)
  into ``paths.data_dir`` when absent, then reused.

Every folder is validated in ``prepare_data`` / ``setup`` (main process), so a missing or incomplete
folder is one :class:`~src.data.processed.ProcessedFormatError` naming what is missing and the
command that makes it, never an error inside a worker. Per-frame files are packed once per
sequence into memory-mapped ``.npy`` arrays (:meth:`ProcessedSequence.pack`); a sample is a slice.

A sample (dict of tensors; batches add a leading ``B``):

=============  ==================  ==========================================================
key            shape / dtype       meaning
=============  ==================  ==========================================================
image          (1, H, W) float32   RS image in [0, 1]
imu            (H, C) float32      row IMU channels of ``sensors`` (C = 0, 3 or 6), gx..az order
gyro           (H, 3) float32      row gyroscope (rad/s), whatever ``sensors`` (references)
row_delay_s    () float32          seconds between processed rows (``seq.row_delay_s``)
row_poses      (H, 6) float32      ground-truth row poses (t, axis-angle), T_v: row v -> row 0
depth          (H, W) float32      z-depth, 0 where unknown
depth_mask     (H, W) bool         depth known
flow           (H, W, 2) float32   RS -> GS1 flow (du, dv), 0 where unknown
flow_mask      (H, W) bool         flow known
intrinsics     (4,) float32        fx, fy, cx, cy of the sequence
lut            (H, W) int16        scan line of each pixel (rows 0..H-1) of the sequence
seq_id         () int64            sequence number N
frame          () int64            frame index in the sequence
image_gs       (1, H, W) float32   GS1 image in [0, 1] (only with ``with_gs``)
imu_window     (K, 7) float32      the IMU around the frame (only with ``imu_window``;
                                   layout: :mod:`src.data.imu_window`)
=============  ==================  ==========================================================
"""

from __future__ import annotations

import logging
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

import lightning as L
import numpy as np
import torch
from omegaconf import OmegaConf
from torch.utils.data import DataLoader, Dataset, RandomSampler, Sampler

from src.data.processed import (
    PREPARE_HINT,
    PackedSequence,
    ProcessedFormatError,
    ProcessedSequence,
    find_processed_sequences,
    open_processed_sequence,
)
from src.formats.processed import SENSOR_CHANNELS, check_sensors
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = [
    "ProcessedDataModule",
    "ProcessedFrames",
    "SimTumRsDataModule",
    "SizeBatchSampler",
    "split_frames",
    "subsample_frames",
]


def split_frames(
    seq_ids: Sequence[int],
    n_frames: dict[int, int],
    test_seqs: Sequence[int],
    train_seqs: Sequence[int] | None,
    val_range: Sequence[float],
) -> dict[str, list[tuple[int, np.ndarray]]]:
    """The paper's split: ``{"train", "val", "test"} -> [(seq id, frame indices)]``.

    Test: every frame of ``test_seqs``. Of the other sequences (``train_seqs``, default all but the
    test ones) the frames ``floor(lo * n) <= i < floor(hi * n)`` with ``(lo, hi) = val_range``
    validate and the rest train.
    """
    lo, hi = (float(x) for x in val_range)
    if not 0.0 <= lo <= hi <= 1.0:
        raise UserError(f"val_range must be 0 <= lo <= hi <= 1, got {list(val_range)}")

    def present(name: str, seqs: Sequence[int]) -> list[int]:
        seqs = [int(s) for s in seqs]
        missing = [s for s in seqs if s not in seq_ids]
        if missing:
            raise UserError(
                f"{name} {missing} are not in the processed folder "
                f"(sequences found: {list(seq_ids)}); choose some of those with "
                f"data.{name}=[...] (the paper's split tests on 2 and 7)"
            )
        return seqs

    test = present("test_seqs", test_seqs)
    if train_seqs is None:
        train = [s for s in seq_ids if s not in test]
    else:
        train = present("train_seqs", train_seqs)
        both = sorted(set(train) & set(test))
        if both:
            raise UserError(f"sequences {both} are in both train_seqs and test_seqs")
    out: dict[str, list[tuple[int, np.ndarray]]] = {"train": [], "val": [], "test": []}
    for s in train:
        idx = np.arange(n_frames[s])
        a, b = int(np.floor(lo * n_frames[s])), int(np.floor(hi * n_frames[s]))
        out["val"].append((s, idx[a:b]))
        out["train"].append((s, np.concatenate([idx[:a], idx[b:]])))
    out["test"] = [(s, np.arange(n_frames[s])) for s in test]
    return out


def subsample_frames(
    parts: Sequence[tuple[int, np.ndarray]], n: int
) -> list[tuple[int, np.ndarray]]:
    """At most ``n`` of the frames of ``[(seq id, frame indices)]``, evenly spread over their
    concatenation (deterministic; the order of the parts is kept)."""
    sizes = [len(f) for _, f in parts]
    total = sum(sizes)
    if n >= total:
        return [(s, np.asarray(f)) for s, f in parts]
    keep = np.unique(np.linspace(0, total - 1, n).round().astype(np.int64))
    out, start = [], 0
    for (s, f), size in zip(parts, sizes, strict=True):
        mine = keep[(keep >= start) & (keep < start + size)] - start
        out.append((s, np.asarray(f)[mine]))
        start += size
    return out


class ProcessedFrames(Dataset):
    """Frames of processed sequences as training samples (keys: module docstring).

    Args:
        sequences: the opened sequences (of any sizes: :class:`SizeBatchSampler` batches frames
            of one size).
        packs: their pack files, same order.
        frames: per sequence, the frame indices to serve.
        sensors: IMU channels to serve (``"none"``, ``"acc"``, ``"gyr"``, ``"full"``).
        with_gs: also serve the GS1 image (read from its PNG).
        imu_windows: per sequence, its ``(n, K, 7)`` IMU windows (:mod:`src.data.imu_window`),
            served as ``imu_window``; None = none.
    """

    def __init__(
        self,
        sequences: Sequence[ProcessedSequence],
        packs: Sequence[PackedSequence],
        frames: Sequence[np.ndarray],
        sensors: str = "full",
        with_gs: bool = False,
        imu_windows: Sequence[np.ndarray] | None = None,
    ) -> None:
        check_sensors(sensors)
        self.sequences, self.packs, self.with_gs = list(sequences), list(packs), with_gs
        channels = list(SENSOR_CHANNELS[sensors])
        self.index = np.concatenate(
            [
                np.stack([np.full(len(f), k), np.asarray(f, dtype=np.int64)], 1)
                for k, f in enumerate(frames)
            ]
            or [np.zeros((0, 2), dtype=np.int64)]
        ).astype(np.int64)
        self.imu = [
            torch.from_numpy(s.row_imu[:, :, channels].astype(np.float32)) for s in sequences
        ]
        self.gyro = [torch.from_numpy(s.row_imu[:, :, :3].astype(np.float32)) for s in sequences]
        self.row_delay_s = [torch.tensor(s.row_delay_s, dtype=torch.float32) for s in sequences]
        self.poses = [torch.from_numpy(s.row_poses.astype(np.float32)) for s in sequences]
        self.intrinsics = [torch.from_numpy(s.intrinsics.astype(np.float32)) for s in sequences]
        self.luts = [torch.from_numpy(s.lut.astype(np.int16)) for s in sequences]
        self.windows = (
            None if imu_windows is None else [torch.from_numpy(np.asarray(w)) for w in imu_windows]
        )

    def __len__(self) -> int:
        return len(self.index)

    @property
    def sizes(self) -> np.ndarray:
        """``(N,)`` an id of each frame's image size (frames of one id can share a batch)."""
        shapes = [(s.height, s.width) for s in self.sequences]
        ids = {shape: i for i, shape in enumerate(dict.fromkeys(shapes))}
        return np.array([ids[shapes[k]] for k in self.index[:, 0]], dtype=np.int64)

    def __getitem__(self, i: int) -> dict[str, torch.Tensor]:
        k, f = (int(x) for x in self.index[i])
        pack = self.packs[k]
        image = torch.from_numpy(np.array(pack.images[f])).float().div_(255.0)[None]
        depth = torch.from_numpy(np.array(pack.depth[f]))
        flow = torch.from_numpy(np.array(pack.flow[f]))
        depth_mask = torch.isfinite(depth)
        flow_mask = torch.isfinite(flow).all(dim=-1)
        sample = {
            "image": image,
            "imu": self.imu[k][f],
            "gyro": self.gyro[k][f],
            "row_delay_s": self.row_delay_s[k],
            "row_poses": self.poses[k][f],
            "depth": depth.nan_to_num_(0.0, 0.0, 0.0),
            "depth_mask": depth_mask,
            "flow": flow.nan_to_num_(0.0, 0.0, 0.0),
            "flow_mask": flow_mask,
            "intrinsics": self.intrinsics[k],
            "lut": self.luts[k],
            "seq_id": torch.tensor(self.sequences[k].seq_id),
            "frame": torch.tensor(f),
        }
        if self.windows is not None:
            sample["imu_window"] = self.windows[k][f]
        if self.with_gs:
            sample["image_gs"] = (
                torch.from_numpy(self.sequences[k].image_gs(f)).float().div_(255.0)[None]
            )
        return sample


class SizeBatchSampler(Sampler[list[int]]):
    """Batches of ``batch_size`` frames of one image size (a set of several rigs' sequences).

    Each epoch the frames of every size are shuffled (``shuffle``) and cut into batches, and the
    batches of all sizes are shuffled together; without ``shuffle`` the frames keep their order
    (size by size).
    """

    def __init__(
        self, sizes: np.ndarray, batch_size: int, shuffle: bool, seed: int | None = None
    ) -> None:
        self.sizes, self.batch_size, self.shuffle = np.asarray(sizes), int(batch_size), shuffle
        # default: from torch's seed (``seed_everything`` sets it), so runs repeat per seed
        self.seed = int(torch.initial_seed() % 2**32) if seed is None else int(seed)
        self.epoch = 0

    def _batches(self) -> list[list[int]]:
        rng = np.random.default_rng(self.seed + self.epoch)
        batches = []
        for size in np.unique(self.sizes):
            idx = np.nonzero(self.sizes == size)[0]
            if self.shuffle:
                idx = rng.permutation(idx)
            batches += [idx[i : i + self.batch_size].tolist()
                        for i in range(0, len(idx), self.batch_size)]  # fmt: skip
        if self.shuffle:
            batches = [batches[i] for i in rng.permutation(len(batches))]
        return batches

    def __iter__(self):
        batches = self._batches()
        self.epoch += 1
        return iter(batches)

    def __len__(self) -> int:
        counts = np.unique(self.sizes, return_counts=True)[1]
        return sum(-(-int(n) // self.batch_size) for n in counts)


class ProcessedDataModule(L.LightningDataModule):
    """DataModule on a processed folder (``data=tumrs``).

    Args:
        root: the processed folder (holding ``seqN/cam1/...``).
        sensors: IMU channels in the samples (set from ``model.sensors``).
        test_seqs: test sequences (paper: 2 and 7).
        train_seqs: training/validation sequences; None = all the others.
        val_range: fraction range of each training sequence's frames that validates (paper: the
            middle 10%, 0.45 to 0.55).
        batch_size: per process.
        num_workers: DataLoader worker processes.
        pin_memory: pin batches (GPU training).
        cache_dir: where the per-sequence pack files go; None = inside each sequence folder
            (``seqN/cam1/packed/``). Give a writable folder for a read-only dataset.
        with_gs: serve the GS1 image in validation/test samples (for image logging).
        eval_batch_size: batch size of validation and test; None = ``batch_size``.
        train_frames: keep at most this many training frames, evenly spread over the training
            split (learning curves over the data size); None = all.
        val_on_train: validate on the training frames instead of the validation split (an
            overfit test: with ``train_frames=8``, whether a model can fit 8 frames).
        epoch_frames: draw this many training frames per epoch, shuffled (a set smaller than it
            is drawn in several fresh permutations, a larger one subsampled afresh every epoch:
            :class:`torch.utils.data.RandomSampler` with ``num_samples``), so that runs on
            training sets of different sizes take the same optimiser steps (the learning curve of
            ``sweeps/sweep/image_only_curve.yaml``); None = every training frame once per epoch.
        imu_window: serve each frame's IMU window (:mod:`src.data.imu_window`): a mapping with
            ``past_s``, ``future_s``, ``rate_hz`` and ``raw_dir`` (the raw ``dataset-seqN``
            folders the sequences were processed from; the simulated data module's own raw
            folder when null); None = no window.
    """

    def __init__(
        self,
        root: str | os.PathLike,
        sensors: str = "full",
        test_seqs: Sequence[int] = (2, 7),
        train_seqs: Sequence[int] | None = None,
        val_range: Sequence[float] = (0.45, 0.55),
        batch_size: int = 32,
        num_workers: int = 2,
        pin_memory: bool = False,
        cache_dir: str | os.PathLike | None = None,
        with_gs: bool = False,
        eval_batch_size: int | None = None,
        train_frames: int | None = None,
        val_on_train: bool = False,
        imu_window: dict[str, Any] | None = None,
        epoch_frames: int | None = None,
    ) -> None:
        super().__init__()
        train_frames = _positive_or_none(train_frames, "data.train_frames")
        epoch_frames = _positive_or_none(epoch_frames, "data.epoch_frames")
        # plain lists in the hyper-parameters (they go into checkpoints)
        test_seqs = [int(s) for s in test_seqs]
        train_seqs = None if train_seqs is None else [int(s) for s in train_seqs]
        val_range = [float(x) for x in val_range]
        root = str(root)
        cache_dir = None if cache_dir is None else str(cache_dir)
        check_sensors(sensors, "data.sensors")
        if imu_window is not None:
            from src.data.imu_window import check_window_options

            if OmegaConf.is_config(imu_window):
                imu_window = OmegaConf.to_container(imu_window, resolve=True)
            imu_window = check_window_options(imu_window)
            if imu_window["raw_dir"] is not None:
                imu_window["raw_dir"] = str(imu_window["raw_dir"])
        self.save_hyperparameters(logger=False)
        self.imu_window = imu_window  # checked, defaults filled in
        self.root = Path(root)
        self.splits: dict[str, ProcessedFrames] = {}
        self.sequences: dict[int, ProcessedSequence] = {}

    # ------------------------------------------------------------------------------ validation
    @property
    def required_seqs(self) -> list[int] | None:
        """Sequences the split needs (None: whatever the folder holds)."""
        if self.hparams.train_seqs is None:
            return None
        return sorted({*map(int, self.hparams.test_seqs), *map(int, self.hparams.train_seqs)})

    def open_sequences(self) -> dict[int, ProcessedSequence]:
        """Find and validate every sequence of the split (raises ProcessedFormatError)."""
        found = find_processed_sequences(self.root)
        needed = self.required_seqs or list(found)
        absent = [s for s in needed if s not in found]
        if absent:
            raise ProcessedFormatError(
                f"{self.root}: sequences {absent} missing (found {list(found)}) ({PREPARE_HINT})"
            )
        return {s: open_processed_sequence(found[s]) for s in needed}

    def prepare_data(self) -> None:
        """Validate the folder and write the pack files once (rank zero only)."""
        for seq in self.open_sequences().values():
            seq.pack(self.hparams.cache_dir)

    def setup(self, stage: str | None = None) -> None:
        if self.splits:
            return
        self.sequences = self.open_sequences()
        ids = list(self.sequences)
        split = split_frames(
            ids, {s: q.n_frames for s, q in self.sequences.items()}, self.hparams.test_seqs,
            self.hparams.train_seqs, self.hparams.val_range,
        )  # fmt: skip
        if self.hparams.train_frames is not None:
            split["train"] = subsample_frames(split["train"], self.hparams.train_frames)
        if self.hparams.val_on_train:
            split["val"] = list(split["train"])
        packs = {
            s: q.pack(self.hparams.cache_dir, progress=False) for s, q in self.sequences.items()
        }
        windows = self._imu_windows()
        for name, parts in split.items():
            parts = [(s, f) for s, f in parts if len(f)]
            self.splits[name] = ProcessedFrames(
                [self.sequences[s] for s, _ in parts],
                [packs[s] for s, _ in parts],
                [f for _, f in parts],
                sensors=self.hparams.sensors, with_gs=self.hparams.with_gs and name != "train",
                imu_windows=None if windows is None else [windows[s] for s, _ in parts],
            )  # fmt: skip
        log.info(
            f"{self.root}: {len(self.splits['train'])} train, {len(self.splits['val'])} val, "
            f"{len(self.splits['test'])} test frames "
            f"(test sequences {list(self.hparams.test_seqs)})"
        )

    @property
    def default_raw_dir(self) -> Path | None:
        """Where the raw recordings of the sequences are when ``imu_window.raw_dir`` is null."""
        return None

    def _imu_windows(self) -> dict[int, np.ndarray] | None:
        opts = self.imu_window
        if opts is None:
            return None
        from src.data.imu_window import ImuWindowError, imu_windows

        raw_dir = opts["raw_dir"] or self.default_raw_dir
        if raw_dir is None:
            raise ImuWindowError(
                f"{self.root}: data.imu_window needs data.imu_window.raw_dir (the raw dataset-seqN "
                "folders the processed sequences were made from)"
            )
        return imu_windows(self.sequences, raw_dir, opts)

    # ----------------------------------------------------------------------------- dataloaders
    @property
    def test_seq_ids(self) -> list[int]:
        return [int(s) for s in self.hparams.test_seqs]

    def _loader(self, name: str, shuffle: bool) -> DataLoader:
        dataset = self.splits[name]
        if len(dataset) == 0:
            raise ProcessedFormatError(
                f"{self.root}: the {name} split holds no frame "
                "(check test_seqs / train_seqs / val_range)"
            )
        workers = int(self.hparams.num_workers)
        sampler = None
        if not shuffle and torch.distributed.is_available() and torch.distributed.is_initialized():
            world = torch.distributed.get_world_size()
            if len(dataset) >= world:
                # every frame exactly once across processes: metrics equal a single process's
                from lightning.pytorch.overrides.distributed import UnrepeatedDistributedSampler

                sampler = UnrepeatedDistributedSampler(dataset, shuffle=False)
            else:  # a process without frames would stall the others: Lightning's padding sampler
                log.warning(
                    f"{self.root}: the {name} split has {len(dataset)} frames for {world} "
                    "processes: some frames count twice in its metrics"
                )
        batch = (
            self.hparams.batch_size
            if shuffle
            else (self.hparams.eval_batch_size or self.hparams.batch_size)
        )
        sizes = dataset.sizes
        epoch_frames = self.hparams.epoch_frames if name == "train" else None
        if epoch_frames is not None:
            if sampler is not None or len(np.unique(sizes)) > 1:
                raise ProcessedFormatError(
                    f"{self.root}: data.epoch_frames needs one image size and one process "
                    "(its sampler neither batches by size nor shards)"
                )
            sampler, shuffle = RandomSampler(dataset, num_samples=int(epoch_frames)), False
        if len(np.unique(sizes)) > 1:  # several image sizes: batches of one size each
            if sampler is not None:
                raise ProcessedFormatError(
                    f"{self.root}: the {name} split holds images of several sizes, which "
                    "distributed evaluation does not batch; evaluate on one process"
                )
            return DataLoader(
                dataset,
                batch_sampler=SizeBatchSampler(sizes, int(batch), shuffle),
                num_workers=workers,
                pin_memory=bool(self.hparams.pin_memory),
                persistent_workers=workers > 0,
            )
        return DataLoader(
            dataset,
            batch_size=int(batch),
            shuffle=shuffle,
            sampler=sampler,
            num_workers=workers,
            pin_memory=bool(self.hparams.pin_memory),
            persistent_workers=workers > 0,
        )

    def train_dataloader(self) -> DataLoader:
        return self._loader("train", shuffle=True)

    def val_dataloader(self) -> DataLoader:
        return self._loader("val", shuffle=False)

    def test_dataloader(self) -> DataLoader:
        return self._loader("test", shuffle=False)


def _positive_or_none(value: Any, name: str) -> int | None:
    """``value`` as a positive int, or None; anything else is a ValueError naming the option."""
    if value is not None and (isinstance(value, bool) or int(value) < 1):
        raise ValueError(f"{name} must be a positive int or null, got {value!r}")
    return None if value is None else int(value)


def _plain(options: Any) -> dict[str, Any]:
    """Config options as plain Python (lists as tuples), for functions that expect tuples."""
    if options is None:
        return {}
    if OmegaConf.is_config(options):
        options = OmegaConf.to_container(options, resolve=True)
    return {k: tuple(v) if isinstance(v, list) else v for k, v in dict(options).items()}


class SimTumRsDataModule(ProcessedDataModule):
    """:class:`ProcessedDataModule` on simulated TUM-RS-style sequences, made when absent.

    ``prepare_data`` records the raw sequences (``src.sim.record_dataset(raw_dir, **sim)``) and
    processes them (``src.data.prepare.prepare_dataset(raw_dir, root, **prepare)``) unless the
    processed folder already holds every sequence of ``sim.seqs`` complete; both steps are
    resumable, so an interrupted first run picks up where it stopped. Only a ``root`` inside
    ``sim_dir`` (the project's simulated-data folder) is made this way: anywhere else an absent or
    incomplete ``root`` is an error naming it (a mistyped path to a real processed set must not
    train on fresh simulated data).

    Args:
        raw_dir: where the simulated raw recordings go.
        sim: keyword arguments of ``record_dataset`` (``seqs``, ``frames``, ``seed``, ``preset``,
            ``raw_resolution``, ...).
        prepare: keyword arguments of ``prepare_dataset`` (``resolution``, ...).
        sim_dir: the folder simulated data may be made in (``root`` must lie inside it); None =
            the folder holding ``raw_dir``.
        **kwargs: those of :class:`ProcessedDataModule` (``root`` = the processed folder).
    """

    def __init__(
        self,
        raw_dir: str | os.PathLike,
        sim: dict[str, Any] | None = None,
        prepare: dict[str, Any] | None = None,
        sim_dir: str | os.PathLike | None = None,
        **kwargs: Any,
    ) -> None:
        # plain (checkpointed) hyper-parameters
        raw_dir, sim, prepare = str(raw_dir), _plain(sim), _plain(prepare)
        sim_dir = str(Path(raw_dir).parent if sim_dir is None else sim_dir)
        kwargs = {
            k: OmegaConf.to_container(v) if OmegaConf.is_config(v) else v for k, v in kwargs.items()
        }
        super().__init__(**kwargs)
        self.raw_dir, self.sim_dir = Path(raw_dir), Path(sim_dir)
        self.sim, self.prepare = sim, prepare

    @property
    def default_raw_dir(self) -> Path:
        return self.raw_dir

    @property
    def required_seqs(self) -> list[int] | None:
        seqs = self.sim.get("seqs")
        return sorted(int(s) for s in seqs) if seqs is not None else super().required_seqs

    def _complete(self) -> bool:
        try:
            self.open_sequences()
        except ProcessedFormatError:
            return False
        return True

    def prepare_data(self) -> None:
        if not self._complete():
            if not self.root.resolve().is_relative_to(self.sim_dir.resolve()):
                what = "is incomplete" if self.root.exists() else "does not exist"
                raise ProcessedFormatError(
                    f"data.root={self.root} {what}, and simulated data are made only inside "
                    f"{self.sim_dir} (data.sim_dir). For a processed folder of your own check the "
                    "path (data=tumrs data.root=<folder>)\n  "
                    f"({PREPARE_HINT})"
                )
            self.make()
        super().prepare_data()

    def make(self) -> None:
        """Record and process the simulated sequences (both steps resume)."""
        from src.data.prepare import prepare_dataset
        from src.sim import record_dataset

        log.info(
            f"simulated data not (completely) in {self.root}: "
            f"recording into {self.raw_dir} and processing"
        )
        record_dataset(self.raw_dir, **self.sim)
        prepare_dataset(self.raw_dir, self.root, **self.prepare)
