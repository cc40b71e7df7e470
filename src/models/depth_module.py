"""LightningModule of RsDepthNet: masked L1 depth loss (paper: 100 epochs, Adam 1e-3, batch 32).

Logged: ``train/loss``, ``val/{loss,abs_rel}``, ``test/{loss,abs_rel}`` where ``loss`` is the mean
absolute depth error (m) over the pixels with known depth and ``abs_rel`` the mean of
``|d_pred - d_gt| / d_gt`` over the same pixels. The test also logs the *oracle* of the full
pipeline: the ground-truth row poses projected with the predicted depth, scored against the
ground-truth flow (what the depth errors alone cost in EPE, as the ``oracle`` reference of
``python -m src.eval``): ``test/oracle/{epe,epe_input,ratio}`` and
``test/seqNN/oracle/{epe,epe_input,ratio}``.

Batch keys used: ``image (B, 1, H, W)``, ``depth (B, H, W)``, ``depth_mask (B, H, W)``,
``intrinsics`` (a canonical-camera network's depth is scaled to each image's focal length); for the
oracle also ``row_poses``, ``flow``, ``flow_mask``, ``intrinsics``, ``lut``, ``seq_id`` (see
:mod:`src.data.datamodules`).
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import lightning as L
import torch
from torch import nn
from torchmetrics import MeanMetric

from src.formats.processed import POSE_SCALE
from src.models.components.fastnet import metric_depth
from src.models.losses import masked_l1, predicted_flow
from src.models.metrics import RsCorrectionMetrics, metric_values
from src.models.spec import add_model_spec

__all__ = ["RsDepthLitModule"]


class RsDepthLitModule(L.LightningModule):
    """Supervised depth training.

    Args:
        net: ``image (B, 1, H, W) -> depth (B, H, W)`` (:class:`RsDepthNet`).
        lr: Adam learning rate.
        weight_decay: Adam weight decay.
        num_groups: sequence ids of the per-sequence oracle metrics must be below this.
    """

    def __init__(
        self, net: nn.Module, lr: float = 1e-3, weight_decay: float = 0.0, num_groups: int = 128
    ) -> None:
        super().__init__()
        self.save_hyperparameters(logger=False, ignore=["net"])
        self.net = net
        self.train_loss = MeanMetric()
        self.metrics = nn.ModuleDict(
            {
                f"{stage}_{name}": MeanMetric()
                for stage in ("val", "test")
                for name in ("loss", "abs_rel")
            }
        )
        self.test_oracle = RsCorrectionMetrics(num_groups)

    def forward(self, image: torch.Tensor, intrinsics: torch.Tensor | None = None) -> torch.Tensor:
        """``(B, 1, H, W)`` (and ``(B, 4)`` intrinsics) -> ``(B, H, W)`` depth in metres (a
        canonical-camera network's output scaled to each image's focal length,
        :func:`src.models.components.fastnet.metric_depth`)."""
        canonical = getattr(self.net, "canonical_focal_px", None)
        return metric_depth(self.net(image), intrinsics, canonical)

    def on_save_checkpoint(self, checkpoint: dict[str, Any]) -> None:
        add_model_spec(self, checkpoint)  # the checkpoint rebuilds its model on its own

    def configure_optimizers(self) -> torch.optim.Optimizer:
        return torch.optim.Adam(
            self.parameters(), lr=self.hparams.lr, weight_decay=self.hparams.weight_decay
        )

    def training_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> torch.Tensor:
        pred = self(batch["image"], batch.get("intrinsics"))
        loss = masked_l1(pred, batch["depth"], batch["depth_mask"])
        b = pred.shape[0]
        self.train_loss(loss, weight=b)
        self.log("train/loss_step", loss, on_step=True, on_epoch=False, prog_bar=True, batch_size=b)
        self.log("train/loss", self.train_loss, on_step=False, on_epoch=True, batch_size=b)
        return loss

    def _evaluate(self, stage: str, batch: Mapping[str, torch.Tensor]) -> torch.Tensor:
        pred = self(batch["image"], batch.get("intrinsics"))
        mask = batch["depth_mask"]
        n = mask.sum()
        self.metrics[f"{stage}_loss"](masked_l1(pred, batch["depth"], mask), weight=n)
        gt = torch.where(mask, batch["depth"], torch.ones_like(pred))
        rel = torch.where(
            mask, (pred - gt).abs() / gt.clamp(min=1e-6), torch.zeros_like(pred)
        ).sum() / n.clamp(min=1)
        self.metrics[f"{stage}_abs_rel"](rel, weight=n)
        for name in ("loss", "abs_rel"):
            self.log(
                f"{stage}/{name}",
                self.metrics[f"{stage}_{name}"],
                on_step=False,
                on_epoch=True,
                batch_size=pred.shape[0],
            )
        return pred

    def validation_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        self._evaluate("val", batch)

    def test_step(self, batch: Mapping[str, torch.Tensor], batch_idx: int) -> None:
        pred = self._evaluate("test", batch)
        if "row_poses" in batch:
            poses = batch["row_poses"].to(pred.dtype) * POSE_SCALE
            ok = torch.ones_like(batch["depth_mask"])  # every pixel has a predicted depth
            flow = predicted_flow(poses, pred, ok, batch["intrinsics"], batch["lut"])
            self.test_oracle.update(flow, batch["flow"], batch["flow_mask"], batch["seq_id"])

    def on_test_epoch_end(self) -> None:
        res = self.test_oracle.compute()
        self.test_oracle.reset()
        if not res["images"]:
            return
        self.log_dict(metric_values(res, "test", "oracle"))
