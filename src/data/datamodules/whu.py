"""Test-only DataModule on WHU-style RS visual-inertial sequences (``data=whu``).

The paper tests its TUM-trained networks on the WHU RS-VI dataset without fine-tuning (§4.4). A
WHU-style sequence (read by :func:`src.data.whu.read_sequence` with the ``layout:`` of
``conf/data/whu.yaml``) holds RS and GS images of the same instants, IMU samples, ground-truth
poses and the calibration, but no depth. ``prepare_data`` converts every sequence of ``raw_dir``
once into the processed layout at the networks' image size, under ``root``
(:func:`src.data.whu.convert.convert_whu_sequence`: undistortion, scan-line LUT, row IMU and
ground-truth row poses; resumable, and the same conversion as
``python -m src.eval experiment=generalization_whu``). From there it is a
:class:`~src.data.datamodules.ProcessedDataModule` whose test split is every converted frame.

Samples have the keys of the processed DataModules, ``image_gs`` (the WHU GS image, which is the
GS1 image) included. ``depth`` and ``flow`` are the simulator's exact truth where the recording has
it (``python -m src.simulate format=whu``), else unknown (masks all False): on real WHU data the EPE
metrics are undefined and a pose model reports its pose loss.

Typical use: test a trained checkpoint on WHU with the training entry point,
``python -m src.train experiment=<the checkpoint's> data=whu data.size=[W,H] train=false
ckpt_path=<ckpt>``.
"""

from __future__ import annotations

import logging
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

from omegaconf import OmegaConf

from src.data.datamodules.processed import ProcessedDataModule
from src.data.whu import find_sequences
from src.data.whu.convert import convert_whu_sequence
from src.formats.processed import check_size
from src.formats.whu import load_layout
from src.utils.errors import InputNotFoundError, UserError

log = logging.getLogger(__name__)

__all__ = ["WhuDataModule"]


class WhuDataModule(ProcessedDataModule):
    """Test-only DataModule on a WHU-style dataset root.

    Args:
        raw_dir: the WHU-style dataset root (sequence folders named by ``layout.seq_dir``).
        root: where the converted (processed-layout) sequences go.
        layout: the ``layout:`` mapping of ``conf/data/whu.yaml`` (None = that file's).
        size: network input (W, H): the trained model's (320 x 256 paper, 160 x 128 quick start).
        seqs: sequences to test; None = every one found in ``raw_dir``.
        balance: ``cv2.fisheye`` balance of the pinhole camera (0 = valid pixels only).
        max_frames: at most this many frames per sequence (evenly spread); None = all.
        **kwargs: those of :class:`ProcessedDataModule` (``sensors``, ``batch_size``,
            ``num_workers``, ``cache_dir``, ...); the split is fixed (test only).
    """

    def __init__(
        self,
        raw_dir: str | os.PathLike,
        root: str | os.PathLike,
        layout: Mapping[str, Any] | None = None,
        size: Sequence[int] = (320, 256),
        seqs: Sequence[int] | None = None,
        balance: float = 0.0,
        max_frames: int | None = None,
        **kwargs: Any,
    ) -> None:
        # plain (checkpointed) hyper-parameters
        layout = OmegaConf.to_container(layout) if OmegaConf.is_config(layout) else layout
        raw_dir, size = str(raw_dir), list(check_size(size, "data.size"))
        seqs = None if seqs is None else [int(s) for s in seqs]
        max_frames = None if max_frames is None else int(max_frames)
        for fixed in ("test_seqs", "train_seqs", "with_gs"):
            if fixed in kwargs:
                raise UserError(f"data=whu: {fixed} is fixed (a test-only module); use seqs")
        super().__init__(root=root, test_seqs=seqs or [], train_seqs=[], with_gs=True, **kwargs)
        self.raw_dir = Path(raw_dir)
        self.layout = load_layout(layout)

    def raw_sequences(self) -> dict[int, Path]:
        """The WHU-style sequence folders to test, by number."""
        if not self.raw_dir.is_dir():
            raise InputNotFoundError(
                f"{self.raw_dir}: WHU dataset root does not exist (a simulated one: "
                f"python -m src.simulate format=whu out_dir={self.raw_dir})"
            )
        found = find_sequences(self.raw_dir, self.layout)
        wanted = self.hparams.seqs or list(found)
        missing = [s for s in wanted if s not in found]
        if not found or missing:
            raise InputNotFoundError(
                f"{self.raw_dir}: sequences {missing or 'none'} missing "
                f"(folders {self.layout.seq_dir!r})"
            )
        return {s: found[s] for s in wanted}

    @property
    def required_seqs(self) -> list[int]:
        return sorted(self.raw_sequences())

    def prepare_data(self) -> None:
        """Convert (or finish converting) every sequence, then pack it (rank zero only)."""
        for s, seq_dir in self.raw_sequences().items():
            seq = convert_whu_sequence(
                seq_dir,
                self.root,
                s,
                tuple(self.hparams.size),
                layout=self.layout,
                balance=float(self.hparams.balance),
                max_frames=self.hparams.max_frames,
            )
            log.info(f"{seq_dir}: {seq.n_frames} frames in {seq.root}")
        super().prepare_data()

    def setup(self, stage: str | None = None) -> None:
        if stage in ("fit", "validate"):
            raise UserError(
                "data=whu is a test-only module (the paper tests TUM-trained networks on WHU): "
                "python -m src.train experiment=<the checkpoint's> data=whu train=false "
                "ckpt_path=<checkpoint>"
            )
        self.hparams.test_seqs = self.required_seqs
        super().setup(stage)
