"""Step 4: optical flow between the rectified GS0 (cam0) and RS (cam1) images, both directions,
and the bidirectional consistency filter.

The paper used PWC-Net, whose weights cannot be fetched here. Two estimators:

- :class:`DISFlow` (default): OpenCV's Dense Inverse Search, a preset plus tuned parameters.
- :class:`RAFTFlow`: torchvision's RAFT (``raft_small`` / ``raft_large``) with a weights file the
  user provides (a ``state_dict`` saved by ``torch.save``; torchvision's own checkpoints work).

Conventions: a flow from image ``a`` to image ``b`` is ``(H, W, 2)`` float32 (du, dv) with
``a(x) ~ b(x + flow(x))``. ``forward`` = RS -> GS0 (for every RS pixel, where it is in GS0),
``backward`` = GS0 -> RS.
"""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Protocol

import cv2
import numpy as np
import torch
import torch.nn.functional as F

from src.correction.sampling import inside_image, sample_bilinear
from src.geometry import pixel_grid
from src.utils.errors import InputNotFoundError, UserError

__all__ = ["DISFlow", "FlowEstimator", "RAFTFlow", "build_flow", "consistency_mask"]

_DIS_PRESETS = {
    "ultrafast": cv2.DISOPTICAL_FLOW_PRESET_ULTRAFAST,
    "fast": cv2.DISOPTICAL_FLOW_PRESET_FAST,
    "medium": cv2.DISOPTICAL_FLOW_PRESET_MEDIUM,
}


_DIS_PARAMS = (
    "finest_scale",
    "patch_size",
    "patch_stride",
    "gradient_descent_iterations",
    "variational_refinement_iterations",
    "variational_refinement_alpha",
    "variational_refinement_delta",
    "variational_refinement_gamma",
    "use_mean_normalization",
    "use_spatial_propagation",
)


class FlowEstimator(Protocol):
    """What the pipeline needs of a flow method: ``pair(rs, gs0) -> (forward, backward)``."""

    name: str

    @property
    def config(self) -> dict[str, Any]:
        """The settings that decide the output (recorded with the processed set)."""
        ...

    def pair(self, rs: np.ndarray, gs0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Flows RS -> GS0 and GS0 -> RS of two ``(H, W)`` uint8 images, ``(H, W, 2)`` float32."""
        ...


class DISFlow:
    """OpenCV DIS optical flow.

    Args:
        preset: ``"ultrafast"``, ``"fast"`` or ``"medium"``.
        finest_scale, patch_size, patch_stride, gradient_descent_iterations,
        variational_refinement_iterations, variational_refinement_alpha,
        variational_refinement_delta, variational_refinement_gamma,
        use_mean_normalization, use_spatial_propagation: override the preset's value when not
            None (``cv2.DISOpticalFlow`` setters of the same name).
    """

    name = "dis"

    def __init__(self, preset: str = "medium", **params: Any) -> None:
        if preset not in _DIS_PRESETS:
            raise UserError(
                f"DISFlow: preset must be one of {sorted(_DIS_PRESETS)}, got {preset!r}"
            )
        self.preset = preset
        self.params = {k: v for k, v in params.items() if v is not None}
        self._dis = cv2.DISOpticalFlow_create(_DIS_PRESETS[preset])
        for key, value in self.params.items():
            setter = "set" + "".join(part.capitalize() for part in key.split("_"))
            if not hasattr(self._dis, setter):
                raise UserError(f"DISFlow: unknown parameter {key!r} (no cv2 DIS {setter})")
            getattr(self._dis, setter)(value)

    @property
    def config(self) -> dict[str, Any]:
        """Method, preset and the effective value of every DIS parameter."""
        out: dict[str, Any] = {"method": "dis", "preset": self.preset}
        for key in _DIS_PARAMS:
            getter = "get" + "".join(part.capitalize() for part in key.split("_"))
            value = getattr(self._dis, getter)()
            out[key] = float(value) if isinstance(value, float) else value
        return out

    def flow(self, a: np.ndarray, b: np.ndarray) -> np.ndarray:
        """Flow from ``a`` to ``b`` (``(H, W)`` uint8): ``(H, W, 2)`` float32."""
        return self._dis.calc(np.ascontiguousarray(a), np.ascontiguousarray(b), None)

    def pair(self, rs: np.ndarray, gs0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        return self.flow(rs, gs0), self.flow(gs0, rs)


class RAFTFlow:
    """torchvision RAFT with user-provided weights.

    Args:
        weights: path of a ``state_dict`` for the chosen model.
        model: ``"raft_small"`` or ``"raft_large"``.
        iters: recurrent flow updates (``num_flow_updates``).
        device: torch device.
    """

    name = "raft"

    def __init__(
        self, weights: str | Path, model: str = "raft_small", iters: int = 12, device: str = "cpu"
    ) -> None:
        from torchvision.models import optical_flow

        if model not in ("raft_small", "raft_large"):
            raise UserError(f"RAFTFlow: model must be raft_small or raft_large, got {model!r}")
        path = Path(weights) if weights else None
        if path is None or not path.is_file():
            raise InputNotFoundError(
                f"RAFTFlow: weights file {weights!r} not found (flow.weights=<state_dict.pth>)"
            )
        net = getattr(optical_flow, model)(weights=None, progress=False)
        state = torch.load(path, map_location="cpu", weights_only=True)
        try:
            net.load_state_dict(state)
        except RuntimeError as err:
            raise UserError(f"RAFTFlow: {path} is not a {model} state_dict: {err}") from err
        self.net = net.eval().to(device)
        self.model = model
        self.weights = str(path.resolve())
        self.iters = int(iters)
        self.device = torch.device(device)

    @property
    def config(self) -> dict[str, Any]:
        """Model, weights file and iterations (the device does not change the output)."""
        return {"method": "raft", "model": self.model, "weights": self.weights, "iters": self.iters}

    @torch.inference_mode()
    def pair(self, rs: np.ndarray, gs0: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        h, w = rs.shape
        a = torch.from_numpy(np.stack([rs, gs0])).to(self.device, torch.float32)
        b = torch.from_numpy(np.stack([gs0, rs])).to(self.device, torch.float32)
        pad_h, pad_w = (-h) % 8, (-w) % 8

        def prep(x: torch.Tensor) -> torch.Tensor:
            x = (x / 127.5 - 1.0)[:, None].expand(-1, 3, -1, -1)
            return F.pad(x, (0, pad_w, 0, pad_h), mode="replicate")

        flows = self.net(prep(a), prep(b), num_flow_updates=self.iters)[-1][:, :, :h, :w]
        out = flows.permute(0, 2, 3, 1).float().cpu().numpy()
        return np.ascontiguousarray(out[0]), np.ascontiguousarray(out[1])


def build_flow(cfg: Mapping[str, Any]) -> FlowEstimator:
    """Flow estimator of a config block ``{method: dis|raft, ...}`` (conf/flow/*.yaml)."""
    params = dict(cfg)
    method = params.pop("method", "dis")
    if method == "dis":
        return DISFlow(**params)
    if method == "raft":
        return RAFTFlow(**params)
    raise UserError(f"build_flow: flow.method must be 'dis' or 'raft', got {method!r}")


def consistency_mask(
    forward: torch.Tensor,
    backward: torch.Tensor,
    threshold: float,
    valid_target: torch.Tensor | None = None,
) -> torch.Tensor:
    """Bidirectional (forward-backward) consistency of a pair of flows.

    A pixel ``x`` passes when its forward target ``y = x + f(x)`` lies inside the image (and
    inside ``valid_target``), and the backward flow read there (bilinearly) brings it back:
    ``|f(x) + b(y)| < threshold``.

    Args:
        forward: ``(B, H, W, 2)`` flow a -> b.
        backward: ``(B, H, W, 2)`` flow b -> a.
        threshold: pixels.
        valid_target: optional ``(B, H, W)`` or ``(H, W)`` bool mask of usable pixels of image b.

    Returns:
        ``(B, H, W)`` bool.
    """
    if forward.shape != backward.shape or forward.ndim != 4 or forward.shape[-1] != 2:
        raise ValueError(
            f"consistency_mask: forward and backward must both have shape (B, H, W, 2), got "
            f"{tuple(forward.shape)} and {tuple(backward.shape)}"
        )
    b, h, w, _ = forward.shape
    target = pixel_grid(h, w, dtype=forward.dtype, device=forward.device) + forward
    back = sample_bilinear(backward.permute(0, 3, 1, 2), target).permute(0, 2, 3, 1)
    loop = forward + back
    err = torch.hypot(loop[..., 0], loop[..., 1])
    ok = inside_image(target, h, w) & (err < threshold)
    if valid_target is not None:
        vt = valid_target.expand(b, h, w).to(forward.dtype)[:, None]
        ok &= sample_bilinear(vt, target)[:, 0] > 0.999
    return ok
