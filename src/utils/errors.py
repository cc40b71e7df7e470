"""Known user errors and how entry points report them.

A *known user error* is a bad input the user can fix: a missing or malformed file or folder, a
checkpoint of the wrong kind, an invalid setting. Such errors derive from :class:`UserError`
(a ``ValueError``, so existing ``except ValueError`` code keeps working) and carry a message that
names the file (and line, where there is one) and what is wrong.

Entry points wrap their task in :func:`report_user_errors`: a :class:`UserError` is printed as
``error: <message>`` on stderr, without a Python traceback, and the process exits with
:data:`USER_ERROR_EXIT` (2). A UserError that another library re-raised as the explicit cause of
its own exception (Hydra's ``instantiate`` does: ``InstantiationException ... from err``) counts
as the UserError. Inside a Hydra multirun the line is printed and the exception propagates, so
that the sweeper records the failed job (a sweep is not ended by one bad job). Every other
exception is a bug and keeps its traceback.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from typing import Any, TypeVar

__all__ = [
    "USER_ERROR_EXIT",
    "InputNotFoundError",
    "UserError",
    "find_user_error",
    "report_user_errors",
]

USER_ERROR_EXIT = 2

F = TypeVar("F", bound=Callable[..., Any])


class UserError(ValueError):
    """A bad input the user can fix; the message names the file or setting and what is wrong."""


class InputNotFoundError(UserError, FileNotFoundError):
    """A file or folder the run needs does not exist; the message names it (and how to make it).

    Also a ``FileNotFoundError``, so code that tolerates a missing optional file keeps working.
    """


def find_user_error(err: BaseException) -> UserError | None:
    """``err`` if it is a :class:`UserError`, else the first UserError among its explicit causes
    (``raise ... from user_error``), else None."""
    seen: set[int] = set()
    node: BaseException | None = err
    while node is not None and id(node) not in seen:
        if isinstance(node, UserError):
            return node
        seen.add(id(node))
        node = node.__cause__
    return None


def _in_multirun() -> bool:
    try:
        from hydra.core.hydra_config import HydraConfig
        from hydra.types import RunMode
    except ImportError:  # pragma: no cover - hydra is a dependency
        return False
    return HydraConfig.initialized() and HydraConfig.get().mode == RunMode.MULTIRUN


def report_user_errors(func: F) -> F:
    """Decorate an entry point's main: a :class:`UserError` exits with code 2 and one message.

    Put it *below* ``@hydra.main`` so that the error is reported before Hydra prints a traceback::

        @hydra.main(version_base="1.3", config_path="../conf", config_name="correct")
        @report_user_errors
        def main(cfg): ...
    """

    @functools.wraps(func)
    def wrap(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except Exception as err:
            user = find_user_error(err)
            if user is None:
                raise
            print(f"error: {user}", file=sys.stderr, flush=True)
            if _in_multirun():
                raise
            raise SystemExit(USER_ERROR_EXIT) from None

    return wrap  # type: ignore[return-value]
