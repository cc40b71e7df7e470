"""torchmetrics metrics of RS correction: EPE, input EPE and Ratio, overall and per sequence.

Definitions (processed-format spec): the EPE of one image is the mean over its pixels with a known
ground-truth flow of ``||flow_pred - flow_gt||_2``; a set's EPE is the mean of its images' EPEs;
the input EPE is the EPE of a zero flow (no correction); Ratio is the share of images whose EPE
is below their input EPE. Images without any valid pixel are left out.

State tensors are per group (sequence id) sums with ``dist_reduce_fx="sum"``, so results under DDP
equal a single process's when every image is evaluated once (see the datamodule's unrepeated
evaluation sampler).
"""

from __future__ import annotations

import torch
from torchmetrics import Metric

from src.models.losses import endpoint_error

__all__ = ["RsCorrectionMetrics", "metric_values", "per_image_epe"]


def per_image_epe(
    flow_pred: torch.Tensor, flow_gt: torch.Tensor, mask: torch.Tensor
) -> tuple[torch.Tensor, torch.Tensor]:
    """EPE of each image over its valid pixels.

    Args:
        flow_pred, flow_gt: ``(B, H, W, 2)``.
        mask: ``(B, H, W)`` bool, True where ``flow_gt`` is known (and the prediction usable).

    Returns:
        ``epe (B,)`` (0 for an image without valid pixels) and ``count (B,)`` valid pixels.
    """
    err = torch.where(
        mask, endpoint_error(flow_pred, torch.where(mask[..., None], flow_gt, flow_pred)), 0.0
    )
    count = mask.flatten(1).sum(1)
    return err.flatten(1).sum(1) / count.clamp(min=1), count


class RsCorrectionMetrics(Metric):
    """EPE, input EPE and Ratio over all images and per group (sequence id).

    Args:
        num_groups: group ids must lie in ``[0, num_groups)``.

    ``update(flow_pred (B, H, W, 2), flow_gt (B, H, W, 2), mask (B, H, W) bool, group (B,) int)``.
    ``compute()`` -> ``{"epe", "epe_input", "ratio", "images"}`` over all images (NaN when empty),
    plus ``"groups": {group: {"epe", "epe_input", "ratio", "images"}}`` for every group with at
    least one image.
    """

    full_state_update = False
    is_differentiable = False
    higher_is_better = False

    def __init__(self, num_groups: int = 128, **kwargs) -> None:
        super().__init__(**kwargs)
        self.num_groups = int(num_groups)
        for name in ("epe_sum", "epe_input_sum", "better", "images"):
            self.add_state(
                name, torch.zeros(self.num_groups, dtype=torch.float64), dist_reduce_fx="sum"
            )

    def update(
        self,
        flow_pred: torch.Tensor,
        flow_gt: torch.Tensor,
        mask: torch.Tensor,
        group: torch.Tensor,
    ) -> None:
        if flow_pred.shape != flow_gt.shape or flow_pred.ndim != 4 or flow_pred.shape[-1] != 2:
            raise ValueError(
                f"RsCorrectionMetrics: flows must both be (B, H, W, 2), "
                f"got {tuple(flow_pred.shape)}, {tuple(flow_gt.shape)}"
            )
        if mask.shape != flow_pred.shape[:-1] or group.shape != flow_pred.shape[:1]:
            raise ValueError(
                f"RsCorrectionMetrics: mask must be (B, H, W) and group (B,), "
                f"got {tuple(mask.shape)}, {tuple(group.shape)}"
            )
        group = group.long()
        if group.numel() and (int(group.min()) < 0 or int(group.max()) >= self.num_groups):
            raise ValueError(
                f"RsCorrectionMetrics: group ids must lie in [0, {self.num_groups}), "
                f"got {group.tolist()}"
            )
        flow_pred, flow_gt = flow_pred.double(), flow_gt.double()
        epe, count = per_image_epe(flow_pred, flow_gt, mask)
        epe_in, _ = per_image_epe(torch.zeros_like(flow_gt), flow_gt, mask)
        keep = count > 0
        g = group[keep]
        self.epe_sum.index_add_(0, g, epe[keep])
        self.epe_input_sum.index_add_(0, g, epe_in[keep])
        self.better.index_add_(0, g, (epe[keep] < epe_in[keep]).double())
        self.images.index_add_(0, g, torch.ones_like(epe[keep]))

    @staticmethod
    def _summary(
        epe: torch.Tensor, epe_in: torch.Tensor, better: torch.Tensor, n: torch.Tensor
    ) -> dict[str, float]:
        n_f = float(n)
        if n_f == 0:
            nan = float("nan")
            return {"epe": nan, "epe_input": nan, "ratio": nan, "images": 0}
        return {
            "epe": float(epe) / n_f,
            "epe_input": float(epe_in) / n_f,
            "ratio": float(better) / n_f,
            "images": int(n_f),
        }

    def compute(self) -> dict:
        """Overall results plus ``"groups": {group id: results}`` for every group with images."""
        out: dict = self._summary(
            self.epe_sum.sum(), self.epe_input_sum.sum(), self.better.sum(), self.images.sum()
        )
        states = (self.epe_sum, self.epe_input_sum, self.better, self.images)
        out["groups"] = {
            g: self._summary(*(s[g] for s in states))
            for g in torch.nonzero(self.images > 0).flatten().tolist()
        }
        return out


def metric_values(
    res: dict, stage: str, name: str = "", keys: tuple[str, ...] = ("epe", "epe_input", "ratio")
) -> dict[str, float]:
    """:meth:`RsCorrectionMetrics.compute` results as logged values: ``<stage>/[<name>/]<key>``
    overall and ``<stage>/seqNN/[<name>/]<key>`` per sequence."""
    prefix = f"{name}/" if name else ""
    out = {f"{stage}/{prefix}{k}": float(res[k]) for k in keys}
    for seq, r in res["groups"].items():
        out.update({f"{stage}/seq{seq:02d}/{prefix}{k}": float(r[k]) for k in keys})
    return out
