"""LightningModule of the pose networks (RsPoseNet, VelocityNet): phased training, EPE metrics.

Training follows a list of phases, each ``{loss, epochs, lr}`` with ``loss`` in {"pose", "epe"}
(paper: pose loss 50 epochs at 1e-3, then EPE loss 50 epochs at 1e-4). At the first epoch of a
phase the best weights of the previous phase (lowest ``val/epe``) are restored and a fresh Adam
optimiser is built at the phase's learning rate. The phase state (active phase, best weights and
score of the running phase) is saved in every resumable checkpoint, so resuming in either phase
continues where it stopped (:meth:`RsPoseLitModule.on_save_checkpoint`). Epochs beyond the listed
phases continue the last one.

``val/epe`` (GT depth + predicted row poses through the LUT, projected with
:func:`src.geometry.rs_to_gs_flow`) is logged in every phase, so it can select best checkpoints
across phases. Logged: ``train/loss``, ``val/{loss,pose_loss,epe,epe_input,ratio}``,
``test/{pose_loss,epe,epe_input,ratio}`` and ``test/seqNN/{epe,epe_input,ratio}`` per sequence,
and the gyro-integration reference on the same frames and pixels (row gyroscope integrated from
row 0, :mod:`src.geometry.imu`; no learning): ``val/gyro_integration/epe``,
``test/gyro_integration/{epe,ratio}`` and ``test/seqNN/gyro_integration/{epe,ratio}``.
With ``train_epe=True`` (default off) also the EPE of the training batches as they are trained on
(weights of that step, train-mode batch norm, ground-truth depth): ``train/epe`` and
``train/epe_input`` per epoch, the training-set curve that tells whether a model can fit its
training frames at all.

A network that needs batch entries beyond ``image``, ``imu`` and ``row_delay_s`` names them in its
``batch_inputs`` attribute (e.g. ``("imu_window",)``,
:mod:`src.models.components.imu_window_posenet`);
they are passed as keyword arguments.

Batch (see :mod:`src.data.datamodules`): ``image (B, 1, H, W)``, ``imu (B, H, C)``, ``row_poses
(B, H, 6)``, ``depth (B, H, W)``, ``depth_mask (B, H, W)``, ``flow (B, H, W, 2)``, ``flow_mask
(B, H, W)``, ``intrinsics (B, 4)``, ``lut (B, H, W)``, ``seq_id (B,)``, optional ``image_gs``.
"""

from __future__ import annotations

import logging
from collections.abc import Mapping, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import lightning as L
import torch
from lightning.pytorch.utilities import rank_zero_info
from omegaconf import OmegaConf
from torch import nn
from torchmetrics import MeanMetric

from src.geometry.imu import gyro_flow
from src.models.losses import epe_loss, pose_loss, predicted_flow
from src.models.metrics import RsCorrectionMetrics, metric_values
from src.models.reporting import log_example_images, report_sequence_table
from src.models.spec import add_model_spec
from src.utils.errors import UserError

log = logging.getLogger(__name__)

__all__ = ["Phase", "RsPoseLitModule"]

LOSSES = ("pose", "epe")


@dataclass(frozen=True)
class Phase:
    """One training phase: ``loss`` ("pose" or "epe") for ``epochs`` epochs at rate ``lr``."""

    loss: str
    epochs: int
    lr: float

    def __post_init__(self) -> None:
        if self.loss not in LOSSES:
            raise UserError(f"phase loss must be one of {LOSSES}, got {self.loss!r}")
        if int(self.epochs) < 1 or float(self.lr) <= 0:
            raise UserError(
                f"phase epochs must be >= 1 and lr > 0, got epochs={self.epochs}, lr={self.lr}"
            )


class RsPoseLitModule(L.LightningModule):
    """Two-phase (or n-phase) training of a row-pose network.

    Args:
        net: a network ``(image (B,1,H,W), imu (B,H,C)) -> (B, H, 6)`` row poses scaled by 10
            (:class:`RsPoseNet` or :class:`VelocityNet`), with a ``sensors`` attribute.
        phases: list of ``{loss, epochs, lr}`` (the paper's: conf/model/rsposenet.yaml).
        sensors: the IMU setting of the config (checked against ``net.sensors``); None = net's.
        backbone, backbone_weights: the net's settings as the config's top level holds them (so
            that ``model.backbone_weights=path`` reaches the net by interpolation); recorded in
            the hyper-parameters only.
        weight_decay: Adam weight decay.
        num_groups: sequence ids must be below this (per-sequence metric slots).
        log_images: how many validation/test examples to send to an image-capable logger.
        train_epe: also log the EPE of every training batch (``train/epe``, ``train/epe_input``
            per epoch; module docstring).
    """

    def __init__(
        self,
        net: nn.Module,
        phases: Sequence[Mapping[str, Any]],
        sensors: str | None = None,
        backbone: str | None = None,
        backbone_weights: str | None = None,
        weight_decay: float = 0.0,
        num_groups: int = 128,
        log_images: int = 4,
        train_epe: bool = False,
    ) -> None:
        super().__init__()
        phases = [
            dict(OmegaConf.to_container(p) if OmegaConf.is_config(p) else p) for p in phases
        ]  # plain, for checkpoints
        if sensors is not None and getattr(net, "sensors", sensors) != sensors:
            raise ValueError(
                f"model.sensors={sensors!r} but the network was built with sensors={net.sensors!r}"
            )
        self.save_hyperparameters(logger=False, ignore=["net"])
        self.net = net
        self.phases = [Phase(str(p["loss"]), int(p["epochs"]), float(p["lr"])) for p in phases]
        if not self.phases:
            raise ValueError("phases must list at least one phase")
        self.active_phase = 0
        self._best_epe = float("inf")  # best val/epe of the running phase
        # the validation gyro reference of this fit: data only (no weights), so computed on the
        # first full validation epoch and reused (None until then)
        self._val_gyro: dict[str, Any] | None = None
        self._best_state: dict[str, torch.Tensor] | None = None  # its weights
        self.train_loss = MeanMetric()
        self.train_metrics = RsCorrectionMetrics(num_groups) if train_epe else None
        self.val_loss, self.val_pose_loss, self.test_pose_loss = (
            MeanMetric(),
            MeanMetric(),
            MeanMetric(),
        )
        self.val_metrics = RsCorrectionMetrics(num_groups)
        self.test_metrics = RsCorrectionMetrics(num_groups)
        # the gyro-integration reference on the same frames and pixels (no learning)
        self.val_gyro_metrics = RsCorrectionMetrics(num_groups)
        self.test_gyro_metrics = RsCorrectionMetrics(num_groups)
        self._examples: dict[str, Any] | None = None

    # ---------------------------------------------------------------------------------- phases
    def phase_of_epoch(self, epoch: int) -> int:
        """Index of the phase that epoch ``epoch`` (0-based) belongs to."""
        end = 0
        for i, p in enumerate(self.phases):
            end += p.epochs
            if epoch < end:
                return i
        return len(self.phases) - 1

    @property
    def phase(self) -> Phase:
        return self.phases[self.active_phase]

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.Adam(
            self.parameters(), lr=self.phase.lr, weight_decay=self.hparams.weight_decay
        )

    def on_fit_start(self) -> None:
        self._val_gyro = None
        total = sum(p.epochs for p in self.phases)
        if self.trainer.max_epochs not in (None, -1, total):
            log.warning(
                f"trainer.max_epochs={self.trainer.max_epochs} but the phases add up to "
                f"{total} epochs: "
                + (
                    "training stops before the last phase ends"
                    if self.trainer.max_epochs < total
                    else "the last phase runs longer"
                )
            )

    def on_train_epoch_start(self) -> None:
        target = self.phase_of_epoch(self.current_epoch)
        if target == self.active_phase:
            return
        if self._best_state is not None:
            self.load_state_dict(self._best_state)
            log.info(
                f"phase {target + 1}: restored the best phase-{self.active_phase + 1} weights "
                f"(val/epe {self._best_epe:.4f})"
            )
        else:
            log.warning(
                f"phase {target + 1}: no validated phase-{self.active_phase + 1} weights to "
                "restore; going on from the current ones"
            )
        self.active_phase = target
        self._best_epe, self._best_state = float("inf"), None
        self.trainer.strategy.setup_optimizers(self.trainer)
        log.info(
            f"phase {target + 1}: {self.phase.loss} loss, lr {self.phase.lr:g}, fresh optimiser"
        )

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        """Store the phase state; the running phase's best weights only where they are needed.

        Those weights are what the next phase starts from, so a resumable checkpoint (one with
        ``optimizer_states``) needs them, unless they are the checkpoint's own weights (the
        epoch just validated was the phase's best): then ``best_state`` is ``"state_dict"``
        instead of a second copy. A weights-only checkpoint (the best one, for evaluation)
        cannot resume training and stores none.
        """
        add_model_spec(self, checkpoint)  # the checkpoint rebuilds its model on its own
        best: dict[str, torch.Tensor] | str | None = None
        if "optimizer_states" in checkpoint and self._best_state is not None:
            weights = checkpoint["state_dict"]
            same = self._best_state.keys() == weights.keys() and all(
                torch.equal(v, weights[k].detach().cpu()) for k, v in self._best_state.items()
            )
            best = "state_dict" if same else self._best_state
        checkpoint["rs_phases"] = {
            "active_phase": self.active_phase,
            "best_epe": self._best_epe,
            "best_state": best,
            "phases": [asdict(p) for p in self.phases],
        }

    def on_load_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        state = checkpoint.get("rs_phases")
        if state is None:
            return
        self.active_phase = min(int(state["active_phase"]), len(self.phases) - 1)
        self._best_epe = float(state["best_epe"])
        best = state.get("best_state")
        if best == "state_dict":  # the best weights were the checkpoint's own
            best = {k: v.detach().cpu().clone() for k, v in checkpoint["state_dict"].items()}
        self._best_state = best

    # ------------------------------------------------------------------------------------ steps
    def forward(
        self,
        image: torch.Tensor,
        imu: torch.Tensor | None = None,
        row_delay_s: torch.Tensor | float | None = None,
        **extra: torch.Tensor,
    ) -> torch.Tensor:
        """``(B, 1, H, W)``, ``(B, H, C)``, ``(B,)`` -> ``(B, H, 6)`` row poses scaled by 10.

        ``row_delay_s`` (seconds between rows) reaches the network only when it integrates the
        gyroscope (RsPoseNet's ``gyro_prior``, or a network that names ``row_delay_s`` in its
        ``batch_inputs``); ``extra`` holds the other entries of ``batch_inputs``."""
        if extra or "row_delay_s" in getattr(self.net, "batch_inputs", ()):
            return self.net(image, imu, row_delay_s, **extra)
        if getattr(self.net, "gyro_prior", False):
            return self.net(image, imu, row_delay_s)
        return self.net(image, imu)

    def predict_batch(self, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        """The row poses of a batch: the network's inputs taken from it (``batch_inputs``)."""
        names = [n for n in getattr(self.net, "batch_inputs", ()) if n != "row_delay_s"]
        missing = [n for n in names if n not in batch]
        if missing:
            raise UserError(
                f"{type(self.net).__name__} needs the batch entries {missing}, which the data "
                "module does not serve (for imu_window: data.imu_window=..., see "
                "src/data/imu_window.py)"
            )
        return self(
            batch["image"], batch["imu"], batch.get("row_delay_s"), **{n: batch[n] for n in names}
        )

    def _epe_loss(self, pred: torch.Tensor, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        return epe_loss(
            pred,
            batch["depth"],
            batch["depth_mask"],
            batch["flow"],
            batch["flow_mask"],
            batch["intrinsics"],
            batch["lut"],
        )

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        pred = self.predict_batch(batch)
        loss = (
            pose_loss(pred, batch["row_poses"])
            if self.phase.loss == "pose"
            else self._epe_loss(pred, batch)
        )
        self.train_loss(loss, weight=pred.shape[0])
        self.log(
            "train/loss_step",
            loss,
            on_step=True,
            on_epoch=False,
            prog_bar=True,
            batch_size=pred.shape[0],
        )
        self.log(
            "train/loss", self.train_loss, on_step=False, on_epoch=True, batch_size=pred.shape[0]
        )
        self.log(
            "train/phase",
            float(self.active_phase + 1),
            on_step=False,
            on_epoch=True,
            batch_size=pred.shape[0],
        )
        if self.train_metrics is not None:
            with torch.no_grad():
                flow = predicted_flow(
                    pred.detach(), batch["depth"], batch["depth_mask"], batch["intrinsics"],
                    batch["lut"],
                )  # fmt: skip
                self.train_metrics.update(
                    flow, batch["flow"], batch["flow_mask"] & batch["depth_mask"], batch["seq_id"]
                )
        return loss

    def on_train_epoch_end(self) -> None:
        if self.train_metrics is None:
            return
        res = self.train_metrics.compute()
        self.train_metrics.reset()
        if res["images"]:
            self.log_dict(
                {"train/epe": float(res["epe"]), "train/epe_input": float(res["epe_input"])}
            )

    def _evaluate(
        self, batch: Mapping[str, torch.Tensor], metrics: RsCorrectionMetrics
    ) -> tuple[torch.Tensor, torch.Tensor]:
        pred = self.predict_batch(batch)
        flow = predicted_flow(
            pred, batch["depth"], batch["depth_mask"], batch["intrinsics"], batch["lut"]
        )
        metrics.update(
            flow, batch["flow"], batch["flow_mask"] & batch["depth_mask"], batch["seq_id"]
        )
        return pred, flow

    @staticmethod
    def _update_gyro_reference(
        batch: Mapping[str, torch.Tensor], metrics: RsCorrectionMetrics
    ) -> None:
        """Score the gyro-integration reference on the batch (when it holds the gyroscope)."""
        if "gyro" not in batch or "row_delay_s" not in batch:
            return
        flow = gyro_flow(
            batch["gyro"].double(),
            batch["row_delay_s"].double(),
            batch["intrinsics"].double(),
            lut=batch["lut"],
        ).to(batch["depth"].dtype)  # the eval's gyro reference (depth-independent)
        metrics.update(
            flow, batch["flow"], batch["flow_mask"] & batch["depth_mask"], batch["seq_id"]
        )

    def _keep_examples(self, batch: Mapping[str, torch.Tensor], flow: torch.Tensor) -> None:
        n = self.hparams.log_images
        if n and self._examples is None:
            self._examples = {
                k: batch[k][:n].detach().cpu() for k in ("image", "seq_id", "frame") if k in batch
            }
            if "image_gs" in batch:
                self._examples["image_gs"] = batch["image_gs"][:n].detach().cpu()
            self._examples["flow"] = flow[:n].detach().cpu()

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        pred, flow = self._evaluate(batch, self.val_metrics)
        b = pred.shape[0]
        ploss = pose_loss(pred, batch["row_poses"])
        self.val_pose_loss(ploss, weight=b)
        self.val_loss(ploss if self.phase.loss == "pose" else self._epe_loss(pred, batch), weight=b)
        self._keep_examples(batch, flow)
        if self._cached_val_gyro() is None:  # once per fit: it does not change with the weights
            self._update_gyro_reference(batch, self.val_gyro_metrics)

    def _cached_val_gyro(self) -> dict[str, Any] | None:
        """The validation gyro reference of this fit's first full validation, or None (not yet,
        or a validation outside a fit)."""
        return self._val_gyro if self.trainer.state.fn == "fit" else None

    def on_validation_epoch_start(self) -> None:
        self._examples = None

    def on_validation_epoch_end(self) -> None:
        res = self.val_metrics.compute()
        self.val_metrics.reset()
        gyro = self._cached_val_gyro()
        if gyro is None:
            gyro = self.val_gyro_metrics.compute()
            self.val_gyro_metrics.reset()
            if self.trainer.state.fn == "fit" and not self.trainer.sanity_checking:
                self._val_gyro = gyro  # a full validation set: the same in every later epoch
        self.log_dict(
            {
                "val/loss": self.val_loss.compute(),
                "val/pose_loss": self.val_pose_loss.compute(),
                **{f"val/{k}": float(res[k]) for k in ("epe", "epe_input", "ratio")},
                **({"val/gyro_integration/epe": float(gyro["epe"])} if gyro["images"] else {}),
            }
        )
        self.val_loss.reset()
        self.val_pose_loss.reset()
        if self.trainer.sanity_checking:
            return
        rank_zero_info(
            f"epoch {self.current_epoch} (phase {self.active_phase + 1}, {self.phase.loss} loss): "
            f"val/epe {res['epe']:.3f} px (input {res['epe_input']:.3f} px"
            + (f", gyro integration {gyro['epe']:.3f} px" if gyro["images"] else "")
            + f"), ratio {100 * res['ratio']:.1f}%"
        )
        if self.trainer.state.fn == "fit":
            epe = float(res["epe"])
            if epe == epe and epe < self._best_epe:  # not NaN, improved
                self._best_epe = epe
                self._best_state = {
                    k: v.detach().cpu().clone() for k, v in self.state_dict().items()
                }
        log_example_images(self, "val", self._examples)

    def test_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        pred, flow = self._evaluate(batch, self.test_metrics)
        self.test_pose_loss(pose_loss(pred, batch["row_poses"]), weight=pred.shape[0])
        self._keep_examples(batch, flow)
        self._update_gyro_reference(batch, self.test_gyro_metrics)

    def on_test_epoch_start(self) -> None:
        self._examples = None

    def on_test_epoch_end(self) -> None:
        res = self.test_metrics.compute()
        self.test_metrics.reset()
        values = {"test/pose_loss": self.test_pose_loss.compute()}
        self.test_pose_loss.reset()
        values.update(metric_values(res, "test"))
        gyro = self.test_gyro_metrics.compute()
        self.test_gyro_metrics.reset()
        if gyro["images"]:
            values.update(metric_values(gyro, "test", "gyro_integration", ("epe", "ratio")))
        self.log_dict(values)
        report_sequence_table(self, res)
        log_example_images(self, "test", self._examples)
