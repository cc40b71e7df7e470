"""A logger that speaks once per job, not once per DDP process."""

from __future__ import annotations

import logging
from collections.abc import Mapping

from lightning.pytorch.utilities import rank_zero_only


class RankedLogger(logging.LoggerAdapter):
    """Python logger that, by default, logs on global rank 0 only.

    Args:
        name: logger name (``__name__`` of the calling module).
        rank_zero_only: log on rank 0 only (default), else on every rank, prefixed
            ``[rank: k]``.
        extra: extra context for :class:`logging.LoggerAdapter`.
    """

    def __init__(
        self,
        name: str = __name__,
        rank_zero_only: bool = True,
        extra: Mapping[str, object] | None = None,
    ) -> None:
        super().__init__(logger=logging.getLogger(name), extra=extra)
        self.rank_zero_only = rank_zero_only

    def log(self, level: int, msg: str, *args, rank: int | None = None, **kwargs) -> None:
        if not self.isEnabledFor(level):
            return
        current_rank = getattr(rank_zero_only, "rank", 0) or 0
        msg, kwargs = self.process(msg, kwargs)
        if self.rank_zero_only:
            if current_rank == 0:
                self.logger.log(level, msg, *args, **kwargs)
            return
        msg = f"[rank: {current_rank}] {msg}"
        if rank is None or current_rank == rank:
            self.logger.log(level, msg, *args, **kwargs)
