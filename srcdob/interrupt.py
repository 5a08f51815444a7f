"""Ctrl-C and SIGTERM reach through the solvers.

IPOPT (through casadi) polls for Ctrl-C during a solve and, when it sees one, stops the solve
and returns its last iterate as if it had finished ("User_Requested_Stop"): the interrupt is
consumed, and a caller that goes on treats an unfinished solve as a result. While
:func:`handled` is active (the command line wraps every command in it), SIGINT and SIGTERM are
recorded before Python's exception is raised, and :func:`check`, called after every solver
call, raises :class:`Interrupted` when one arrived: no result of an interrupted solve is used.

>>> check()  # nothing pending
>>> Interrupted(15).exit_code
143
"""

from __future__ import annotations

import contextlib
import signal
from collections.abc import Iterator
from types import FrameType

__all__ = ["Interrupted", "check", "handled"]

_pending: list[int] = []


class Interrupted(KeyboardInterrupt):
    """The command was interrupted by ``signum`` (SIGINT: Ctrl-C, or SIGTERM)."""

    def __init__(self, signum: int = signal.SIGINT) -> None:
        super().__init__(signal.Signals(signum).name)
        self.signum = int(signum)

    @property
    def exit_code(self) -> int:
        """128 + the signal's number: 130 for SIGINT, 143 for SIGTERM."""
        return 128 + self.signum


def _record(signum: int, _frame: FrameType | None) -> None:
    _pending.append(signum)
    raise Interrupted(signum)


def check() -> None:
    """Raise :class:`Interrupted` if a signal arrived since :func:`handled` began, even one a
    solver consumed."""
    if _pending:
        raise Interrupted(_pending[0])


@contextlib.contextmanager
def handled() -> Iterator[None]:
    """SIGINT and SIGTERM raise :class:`Interrupted` (and are remembered for :func:`check`)
    inside the block; any other exception that leaves the block after one arrived becomes
    :class:`Interrupted` too; the previous handlers are restored after it."""
    _pending.clear()
    previous = {sig: signal.signal(sig, _record) for sig in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    except Exception as err:
        # the signal's exception raised inside a C extension comes back as another error
        # (casadi's SWIG layer: "SystemError: ... returned a result with an exception set"):
        # with a signal pending, whatever failed failed because of it
        if _pending:
            raise Interrupted(_pending[0]) from err
        raise
    finally:
        for sig, handler in previous.items():
            signal.signal(sig, handler)
        _pending.clear()
