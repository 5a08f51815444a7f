"""One BLAS thread around small-matrix work, without touching the user's environment.

srcdob's numerics are many small matrices (4–20 states): a ZOH, an eigenvalue problem or a
batched solve takes micro- to milliseconds, and OpenBLAS's thread pool only adds wake-up and
synchronisation costs to them — 1.3–3× slower whenever another core is busy (one ZOH inside
:func:`srcdob.optimise.robustness.robustness` costs 6–8 ms with the default threads and
0.15 ms with one).  :func:`single_blas_thread` (a decorator) and :func:`one_blas_thread` (a
context manager) limit every loaded BLAS library to one thread for the duration of a call and
restore the previous limits on exit (also when the call raises), through threadpoolctl's public
API; environment variables such as ``OPENBLAS_NUM_THREADS`` would leak into the user's process
and only act before the library is loaded.

Re-entrant: a nested use in the same thread costs a look-up and leaves the limit to the
outermost one, unless modules were imported since the outer one began (a BLAS library loaded
inside the block is then limited too, until the nested block ends).  The
:class:`threadpoolctl.ThreadpoolController` (a scan of the loaded shared libraries, ~1 ms) is
built once and rebuilt only when modules have been imported since (a new BLAS library may have
come with them), so a call costs ~15 µs.  OpenBLAS's limit is
process-wide: two Python threads inside at once share it, and the first to leave restores the
previous one (results are the same either way, only the speed differs).
"""

from __future__ import annotations

import functools
import sys
import threading
from collections.abc import Callable, Hashable, Iterator
from contextlib import contextmanager
from typing import Generic, ParamSpec, TypeVar

from threadpoolctl import ThreadpoolController

__all__ = ["PerThread", "blas_controller", "one_blas_thread", "single_blas_thread"]

_P = ParamSpec("_P")
_R = TypeVar("_R")
_V = TypeVar("_V")


class PerThread(threading.local, Generic[_V]):
    """Values built once per key and thread, at most ``size`` of them (all dropped when a new
    one would exceed that): for objects that must not be shared between threads, such as a
    cvxpy problem holding its parameters' values or a casadi model (the threads of one Dask
    worker each build their own)."""

    def __init__(self, size: int) -> None:
        self.size = size
        self.values: dict[Hashable, _V] = {}

    def get(self, key: Hashable, build: Callable[[], _V]) -> _V:
        """The value of ``key`` in this thread, ``build()`` the first time."""
        if key not in self.values:
            if len(self.values) >= self.size:
                self.values.clear()
            self.values[key] = build()
        return self.values[key]

    def clear(self) -> None:
        """Forget this thread's values."""
        self.values.clear()


class _State(threading.local):
    # the controller whose libraries the outer one_blas_thread of this thread has limited
    limited: ThreadpoolController | None = None


_lock = threading.Lock()
_cache: dict[str, tuple[int, ThreadpoolController]] = {}
_state = _State()


def blas_controller() -> ThreadpoolController:
    """The BLAS libraries loaded in this process (cached; rebuilt after new imports)."""
    modules = len(sys.modules)
    cached = _cache.get("blas")
    if cached is not None and cached[0] == modules:
        return cached[1]
    with _lock:
        cached = _cache.get("blas")
        if cached is None or cached[0] != modules:
            cached = (modules, ThreadpoolController().select(user_api="blas"))
            _cache["blas"] = cached
        return cached[1]


@contextmanager
def one_blas_thread() -> Iterator[None]:
    """Context manager: every BLAS library limited to one thread inside the block (see the
    module docstring); the previous limits are back when the block ends or raises."""
    controller = blas_controller()
    outer = _state.limited
    if controller is outer:  # an outer block holds the limit already
        yield
        return
    # outermost, or libraries (modules) loaded since the outer block began: limit them all
    with controller.limit(limits=1, user_api="blas"):
        _state.limited = controller
        try:
            yield
        finally:
            _state.limited = outer


def single_blas_thread(func: Callable[_P, _R]) -> Callable[_P, _R]:
    """Decorator: run ``func`` with every BLAS library limited to one thread (see the module
    docstring); the previous limits are back when it returns or raises."""

    @functools.wraps(func)
    def wrapper(*args: _P.args, **kwargs: _P.kwargs) -> _R:
        with one_blas_thread():
            return func(*args, **kwargs)

    return wrapper
