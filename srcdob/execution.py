"""Independent tasks run serially, on local processes or on an existing Dask cluster.

:func:`run_tasks` calls ``func(payload)`` for every ``(key, payload)`` and hands each outcome
to ``finished`` the moment it is known (in the calling process: the place to store it), in
whatever order the tasks finish; the returned mapping is in the order of the input.  Where a
task runs never changes its result: the same function on the same payload, BLAS limited to
one thread (the function's business: :mod:`srcdob._threads`), in a fresh interpreter.

* ``workers = 1`` (and no scheduler): in this process, one after the other.  A task that
  kills the process ends the run (what finished before is stored; resume from there).
* ``workers = N > 1``: a :class:`concurrent.futures.ProcessPoolExecutor` of ``N`` processes
  started by the ``forkserver`` method (``spawn`` where there is none): never a fork of this
  process.  At most ``N`` tasks are in flight, so each one submitted is running.  A worker that
  dies (``BrokenProcessPool``) takes the tasks in flight with it; the pool is restarted, the
  finished results are kept, and the lost tasks run again one at a time: a task is charged a
  failed attempt only for a death while it ran alone, so a task that kills its process is
  found without blaming its neighbours.
* ``scheduler = ADDRESS``: a :class:`dask.distributed.Client` connected to the running
  cluster at ``ADDRESS`` (``pip install 'srcdob[distributed]'``; imported only here).  Dask
  itself re-runs the tasks of a worker that dies (its ``allowed-failures``), then reports
  ``KilledWorker``.

Every task that raises is retried once (:data:`ATTEMPTS` in all), then reported with its
error; a result (even one saying "infeasible") is never retried.
"""

from __future__ import annotations

import contextlib
import multiprocessing
import os
import re
import signal
import threading
import traceback
from collections import deque
from collections.abc import Callable, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Any

from srcdob.errors import InputError

__all__ = ["ATTEMPTS", "Outcome", "echo", "run_tasks"]

ATTEMPTS = 2  # a failing task is tried twice in all: retried once


@dataclass(frozen=True)
class Outcome:
    """What became of one task: its ``value``, or ``error`` (the last exception's one-line
    text) after ``attempts`` failed tries; ``runs``: how often it was started."""

    key: str
    value: Any = None
    error: str | None = None
    attempts: int = 0
    runs: int = 1

    @property
    def ok(self) -> bool:
        return self.error is None


def echo(payload: Any) -> Any:
    """A task that returns its payload (the benchmark of the per-task overhead)."""
    return payload


def _error_text(err: BaseException) -> str:
    lines = traceback.format_exception_only(type(err), err)
    return lines[-1].strip() if lines else type(err).__name__


Finished = Callable[[Outcome], None]


def run_tasks(
    func: Callable[[Any], Any],
    items: Sequence[tuple[str, Any]],
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    finished: Finished | None = None,
    preload: Sequence[str] = (),
) -> dict[str, Outcome]:
    """Run ``func(payload)`` for every ``(key, payload)`` of ``items`` (keys unique); see the
    module docstring. ``func`` must be importable by name (a module-level function);
    ``preload``: modules the forkserver imports once, so that each local worker (and each
    restart of the pool) starts with them loaded."""
    keys = [key for key, _ in items]
    if len(set(keys)) != len(keys):
        raise ValueError("task keys must be unique")
    outcomes: dict[str, Outcome] = {}

    def finish(outcome: Outcome) -> None:
        outcomes[outcome.key] = outcome
        if finished is not None:
            finished(outcome)

    if scheduler is not None:
        _dask(func, items, scheduler, finish)
    else:
        count = _workers(workers)
        if count == 1 or len(items) <= 1:
            _serial(func, items, finish)
        else:
            _local(func, items, min(count, len(items)), finish, preload)
    return {key: outcomes[key] for key in keys}


def _workers(workers: int | None) -> int:
    from srcdob.validate import integer

    if workers is None:
        import os

        return os.cpu_count() or 1
    return integer("workers", workers, minimum=1, reason="must be an integer >= 1")


def _serial(func: Callable[[Any], Any], items: Sequence[tuple[str, Any]], finish: Finished) -> None:
    for key, payload in items:
        error = ""
        for attempt in range(1, ATTEMPTS + 1):
            try:
                value = func(payload)
            except (KeyboardInterrupt, SystemExit):
                raise
            except Exception as err:
                error = _error_text(err)
                continue
            finish(Outcome(key, value, attempts=attempt - 1, runs=attempt))
            break
        else:
            finish(Outcome(key, error=error, attempts=ATTEMPTS, runs=ATTEMPTS))


_PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when its parent dies


def _worker_init() -> None:
    """Worker initialiser: Ctrl-C is the parent's to handle (it stops the pool), and a worker
    never outlives its parent: on Linux it is killed when the forkserver that forked it goes
    (which goes when the command does, however the command ends, SIGKILL included)."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    # the forkserver hands every child the write end of its "alive" pipe: a worker holding it
    # keeps the forkserver waiting (and itself, on a queue nobody feeds) after the command is
    # killed; closed here, the forkserver goes with the command and the workers with it
    from multiprocessing import forkserver

    server = getattr(forkserver, "_forkserver", None)
    alive = getattr(server, "_forkserver_alive_fd", None)
    if isinstance(alive, int):
        with contextlib.suppress(OSError):
            os.close(alive)
        server._forkserver_alive_fd = None  # type: ignore[union-attr]
    try:
        import ctypes

        parent = os.getppid()
        libc = ctypes.CDLL(None, use_errno=True)
        libc.prctl(_PR_SET_PDEATHSIG, signal.SIGKILL, 0, 0, 0)
        if os.getppid() != parent:  # the parent died before the request took effect
            os._exit(1)
    except (OSError, AttributeError):
        pass  # not Linux: the pool's own shutdown is all there is


def _stop(pool: ProcessPoolExecutor) -> None:
    """Stop a pool now: its workers killed (a task in flight is abandoned), nothing waited
    for (the command is being interrupted or is failing)."""
    processes = list(getattr(pool, "_processes", {}).values())
    for process in processes:
        process.kill()
    pool.shutdown(wait=False, cancel_futures=True)
    for process in processes:
        process.join(timeout=5)


def prestart(preload: Sequence[str]) -> None:
    """Start the forkserver now, so that it imports (and warms) ``preload`` while the caller
    goes on importing, reading and validating: the first local pool then forks warm workers at
    once instead of waiting for that import. Nothing happens where there is no forkserver."""
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return
    from multiprocessing import forkserver

    _context(preload)
    forkserver.ensure_running()


def _context(preload: Sequence[str]) -> Any:
    if "forkserver" not in multiprocessing.get_all_start_methods():
        return multiprocessing.get_context("spawn")
    context = multiprocessing.get_context("forkserver")
    if preload:  # only before the forkserver has started (later calls change nothing)
        context.set_forkserver_preload(list(preload))
    return context


def _local(
    func: Callable[[Any], Any],
    items: Sequence[tuple[str, Any]],
    workers: int,
    finish: Finished,
    preload: Sequence[str] = (),
) -> None:
    payloads = dict(items)
    order = {key: k for k, key in enumerate(payloads)}
    pending: deque[str] = deque(payloads)
    suspects: deque[str] = deque()  # lost with others in flight: each runs alone next
    failed: dict[str, int] = dict.fromkeys(payloads, 0)
    runs: dict[str, int] = dict.fromkeys(payloads, 0)
    context = _context(preload)
    pool: ProcessPoolExecutor | None = None
    inflight: dict[Future[Any], str] = {}
    starting = _Starting(workers, context)

    def charge(key: str, message: str, died: bool = False) -> None:
        failed[key] += 1
        if failed[key] >= ATTEMPTS:
            finish(Outcome(key, error=message, attempts=failed[key], runs=runs[key]))
        elif died:
            suspects.appendleft(key)
        else:
            pending.appendleft(key)

    def submit(key: str, queue: deque[str]) -> bool:
        """Start ``key``; ``False`` (the key back at the front of ``queue``) when the pool
        broke after the last wait returned (its lost tasks are reported by their futures)."""
        assert pool is not None
        try:
            fut = pool.submit(func, payloads[key])
        except BrokenProcessPool:
            queue.appendleft(key)
            return False
        runs[key] += 1
        inflight[fut] = key
        return True

    def collect(fut: Future[Any], lost: list[str]) -> None:
        key = inflight.pop(fut)
        try:
            value = fut.result()
        except BrokenProcessPool:
            lost.append(key)
        except Exception as err:
            charge(key, _error_text(err))
        else:
            finish(Outcome(key, value, attempts=failed[key], runs=runs[key]))

    try:
        # while the pool starts (the forkserver importing and warming ``preload``), this
        # process runs tasks itself, from the back of the queue (the pool takes the front)
        while pending and not starting.ready.is_set():
            key = pending.pop()
            _serial(func, [(key, payloads[key])], finish)
        pool = starting.pool()
        while pending or suspects or inflight:
            if pool is None:  # after a pool broke: a new one, started here
                pool = _Starting._make(workers, context)
            broken = False
            if suspects:
                if not inflight:  # a suspect runs alone
                    broken = not submit(suspects.popleft(), suspects)
            else:
                while pending and len(inflight) < workers and not broken:
                    broken = not submit(pending.popleft(), pending)
            if broken and not inflight:  # nothing in flight to report it: a new pool
                pool.shutdown(wait=True, cancel_futures=True)
                pool = None
                continue
            alone = len(inflight) == 1
            done, _ = wait(list(inflight), return_when=FIRST_COMPLETED)
            lost: list[str] = []
            for fut in done:
                collect(fut, lost)
            if not lost:
                continue
            # the pool is broken: the other tasks in flight are lost too (or just finished)
            for fut in list(inflight):
                collect(fut, lost)
            pool.shutdown(wait=True, cancel_futures=True)
            pool = None
            if alone:
                charge(lost[0], "worker process died while running this task", died=True)
            else:
                suspects.extend(sorted(lost, key=order.__getitem__))
    except BaseException:
        if pool is None:
            pool = starting.abandon()
        if pool is not None:
            _stop(pool)
        raise
    if pool is not None:
        pool.shutdown(wait=True)


class _Starting:
    """A local pool started in a helper thread (starting blocks until the forkserver has
    imported its ``preload`` and forked the first worker: about a second for a sweep), so that
    the caller can run tasks meanwhile; ``ready`` is set when the pool is up or starting it
    failed."""

    def __init__(self, workers: int, context: Any) -> None:
        self.ready = threading.Event()
        self._pool: ProcessPoolExecutor | None = None
        self._error: BaseException | None = None

        def start() -> None:
            try:
                pool = self._make(workers, context)
                self._pool = pool
                pool.submit(echo, None).result()  # a worker forked and answering
            except BaseException as err:  # handed to the caller by pool()
                self._error = err
            finally:
                self.ready.set()

        self._thread = threading.Thread(target=start, name="srcdob-pool-start", daemon=True)
        self._thread.start()

    @staticmethod
    def _make(workers: int, context: Any) -> ProcessPoolExecutor:
        return ProcessPoolExecutor(workers, mp_context=context, initializer=_worker_init)

    def pool(self) -> ProcessPoolExecutor | None:
        """The started pool (``None`` when it broke while starting: the caller starts
        another), after waiting for it; an error starting it is raised here."""
        self._thread.join()
        if self._error is not None and not isinstance(self._error, BrokenProcessPool):
            raise self._error
        if self._error is not None and self._pool is not None:
            self._pool.shutdown(wait=True, cancel_futures=True)
            return None
        return self._pool

    def abandon(self) -> ProcessPoolExecutor | None:
        """The pool, however far it got, for the caller to stop (an interrupt or an error
        while this process ran tasks)."""
        self._thread.join(timeout=30)
        return self._pool


# a Dask scheduler address: [protocol://]host:port
_ADDRESS = re.compile(
    r"(?:(?P<proto>tcp|tls)://)?(?P<host>\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9.-]+):(?P<port>\d{1,5})"
)
CONNECT_SECONDS = 15.0  # to reach the scheduler and finish its handshake
WORKERS_SECONDS = 30.0  # for the first worker to be there


def scheduler_address(address: str) -> str:
    """A Dask scheduler address, ``[tcp|tls://]host:port``, checked before anything is
    done (an :class:`InputError` naming ``scheduler`` otherwise).

    >>> scheduler_address("127.0.0.1:8786")
    '127.0.0.1:8786'
    >>> scheduler_address("http://127.0.0.1:8787")  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: scheduler = 'http://127.0.0.1:8787': not a Dask scheduler ...
    """
    match = _ADDRESS.fullmatch(address.strip()) if isinstance(address, str) else None
    if match is None or not 0 < int(match["port"]) < 65536:
        hint = (
            " (the dashboard's http address is not the scheduler's)"
            if "http" in str(address)
            else ""
        )
        raise InputError(
            "scheduler", address, f"not a Dask scheduler address: [tcp://|tls://]HOST:PORT{hint}"
        )
    return address.strip()


def _connect(dist: Any, address: str) -> Any:
    """A client of the scheduler at ``address`` that has at least one worker, within bounded
    times: a port that refuses, a server that never answers (or answers another protocol) and
    a scheduler without workers are each an :class:`InputError` with the reason, never a
    hang. The client connects in a helper thread, so that its own retries cannot outlast the
    deadline."""
    import threading

    found: dict[str, Any] = {}

    def connect() -> None:
        try:
            found["client"] = dist.Client(
                address, timeout=f"{CONNECT_SECONDS:g}s", set_as_default=False
            )
        except BaseException as err:  # reported by the caller
            found["error"] = err

    thread = threading.Thread(target=connect, name="srcdob-dask-connect", daemon=True)
    thread.start()
    thread.join(CONNECT_SECONDS + 5.0)
    if "client" not in found:
        err = found.get("error")
        why = (
            f"cannot connect ({err})"
            if err is not None
            else (f"no Dask scheduler answered within {CONNECT_SECONDS + 5:g} s")
        )
        raise InputError("scheduler", address, why)
    client = found["client"]
    try:
        client.wait_for_workers(1, timeout=WORKERS_SECONDS)
    except (TimeoutError, OSError) as err:
        client.close()
        raise InputError(
            "scheduler",
            address,
            f"the scheduler has no workers (none within {WORKERS_SECONDS:g} s)",
        ) from err
    except Exception as err:
        client.close()
        if "timed out" in str(err).lower() or type(err).__name__ == "TimeoutError":
            raise InputError(
                "scheduler",
                address,
                f"the scheduler has no workers (none within {WORKERS_SECONDS:g} s)",
            ) from None
        raise
    return client


def _dask(
    func: Callable[[Any], Any],
    items: Sequence[tuple[str, Any]],
    address: str,
    finish: Finished,
) -> None:
    import importlib

    try:  # typed as Any: distributed's own annotations are partial
        dist: Any = importlib.import_module("distributed")
    except ImportError:
        raise InputError(
            "scheduler",
            address,
            "needs dask.distributed, which is not installed: pip install 'srcdob[distributed]'",
        ) from None
    client = _connect(dist, scheduler_address(address))
    payloads = dict(items)
    failed: dict[str, int] = dict.fromkeys(payloads, 0)
    try:
        futures = {
            client.submit(func, payload, key=f"srcdob-{key}-0", pure=False): key
            for key, payload in items
        }
        queue = dist.as_completed(list(futures), loop=client.loop)
        for fut in queue:
            key = futures.pop(fut)
            try:
                value = fut.result()
            except Exception as err:
                failed[key] += 1
                if failed[key] >= ATTEMPTS:
                    finish(
                        Outcome(key, error=_error_text(err), attempts=failed[key], runs=failed[key])
                    )
                    continue
                retry = client.submit(
                    func, payloads[key], key=f"srcdob-{key}-{failed[key]}", pure=False
                )
                futures[retry] = key
                queue.add(retry)
            else:
                finish(Outcome(key, value, attempts=failed[key], runs=failed[key] + 1))
            fut.release()
    finally:
        client.close()
