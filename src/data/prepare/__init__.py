"""Dataset generation (paper §3.1): raw TUM-RS sequences -> the processed training set.

``prepare_dataset`` is the plain entry function (``python -m src.prepare`` and the quick start
call it); the steps are one module each: ``src.data.rectify`` (1), ``src.data.row_poses`` (2),
``src.data.row_imu`` (3) (in ``src.data``: ``src.correct`` uses them too), ``flow`` (4),
``triangulate`` (5), ``gs_flow`` (6, 8), ``src.correction`` (7), ``writer``;
``pipeline`` runs them frame by frame; ``src.evaluation.verify`` compares the result with the
simulator's truth.
"""

from __future__ import annotations

from typing import Any

__all__ = ["RESOLUTION", "PrepareOptions", "SeqSummary", "prepare_dataset"]


def __getattr__(name: str) -> Any:
    """``prepare_dataset`` and its options from :mod:`src.data.prepare.dataset`, imported when
    first asked for: a step module (``rectify``, ``row_imu``) imported on its own, as the
    user-facing readers do, then loads neither torch nor the pipeline."""
    if name in __all__:
        from src.data.prepare import dataset

        return getattr(dataset, name)
    raise AttributeError(f"module 'src.data.prepare' has no attribute {name!r}")
