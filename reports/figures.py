"""Matplotlib figures of the analysis and simulations (Figs. 4, 8–14); functions return Figures.

Figures are built on the object-oriented API with the Agg canvas (never shown) and saved with
fixed metadata so that reruns are byte-identical (:func:`figure_bytes`).  Colours follow the
curve's group (controller or plant); continuous-time responses are dashed, digital ones solid.
"""

from __future__ import annotations

import atexit
import collections
import functools
import io
import os
import pickle
import subprocess
import sys
import threading
import weakref
from collections.abc import Sequence
from concurrent.futures import Future
from pathlib import Path
from typing import IO, TYPE_CHECKING, Any

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.ticker import FuncFormatter, LogLocator, NullFormatter
from matplotlib.transforms import TransformNode

from srcdob.errors import InputError
from srcdob.io import StagedOutput

if TYPE_CHECKING:  # annotations only: the figure worker then starts without scipy
    from srcdob.analysis import BodeSet, Curve, FloatArray
    from srcdob.simulate import SimulationResult

__all__ = [
    "FORMATS",
    "FigureFiles",
    "bode_figure",
    "figure_bytes",
    "figure_files",
    "render_figure",
    "sweep_figure",
    "time_response_figure",
    "tracking_error_figure",
    "tracking_figure",
]

FORMATS = ("png", "svg", "pdf")

_COLOURS = {
    "src+srcdob": "tab:red",
    "src+srcdob (conclusion)": "tab:orange",
    "pid+dob": "tab:blue",
    "src": "tab:purple",
    "pid": "tab:cyan",
    "nominal": "black",
    "plant": "tab:green",
    "true": "tab:green",
}
_FALLBACK = ("tab:brown", "tab:pink", "tab:olive", "tab:gray")
_METADATA: dict[str, dict[str, None]] = {
    "png": {"Software": None},
    "pdf": {"Creator": None, "Producer": None, "CreationDate": None},
    "svg": {"Date": None},
}


def _colour(group: str, seen: list[str]) -> str:
    if group in _COLOURS:
        return _COLOURS[group]
    if group not in seen:
        seen.append(group)
    return _FALLBACK[seen.index(group) % len(_FALLBACK)]


def _figure(rows: int, height: float) -> tuple[Figure, list[Axes]]:
    # fixed margins: a layout engine would re-measure every tick label on each save (slow)
    fig = Figure(figsize=(7.0, height))
    FigureCanvasAgg(fig)
    # margins in inches (title above, tick and axis labels below), whatever the height
    fig.subplots_adjust(
        left=0.12, right=0.97, top=1 - 0.36 / height, bottom=0.55 / height, hspace=0.25
    )
    axes = [fig.add_subplot(rows, 1, i + 1) for i in range(rows)]
    return fig, axes


def _phase(c: Curve) -> FloatArray:
    """Unwrapped phase, shifted by a turn when it starts above 135° so that a double
    integrator reads −180° (``angle`` returns +180° for a negative real)."""
    phase = c.phase_deg
    if phase.size and phase[0] > 135.0:
        phase = phase - 360.0
    return phase


def _plain_label(x: float, _pos: int | None = None) -> str:
    return f"{x:g}"


def _log_ticks(ax: Axes) -> None:
    # plain labels (0.01, 1, 100) and minor ticks at 2 and 5 only: mathtext labels such as
    # 10^{-2} and the eight minor ticks per decade are most of the cost of a save (a module
    # function, not a lambda: the figure must pickle to be rendered by the worker)
    ax.xaxis.set_major_formatter(FuncFormatter(_plain_label))
    ax.xaxis.set_minor_locator(LogLocator(base=10.0, subs=(2.0, 5.0)))
    ax.xaxis.set_minor_formatter(NullFormatter())


def bode_figure(data: BodeSet, hz: bool = True, xlim: tuple[float, float] | None = None) -> Figure:
    """Magnitude (dB) and phase (deg) of every curve of ``data`` against frequency.

    One line per curve on each axis; dashed for continuous, solid for digital.  The magnitude
    axis spans at most 200 dB below the largest value (or ``data.ylim_db``); ``xlim`` (in the
    x unit) zooms.
    """
    if not data.curves:
        raise InputError("curves", data.key, "nothing to plot")
    fig, (ax_mag, ax_ph) = _figure(2, 5.6)
    seen: list[str] = []
    shown: list[FloatArray] = []
    for c in data.curves:
        x = c.hz if hz else c.omega
        style = {
            "color": _colour(c.group, seen),
            "linestyle": "-" if c.discrete else "--",
            "linewidth": 1.4 if c.discrete else 1.1,
        }
        mag = c.magnitude_db
        ax_mag.semilogx(x, mag, label=c.label, **style)
        ax_ph.semilogx(x, _phase(c), label=c.label, **style)
        inside = (
            np.isfinite(mag) if xlim is None else np.isfinite(mag) & (x >= xlim[0]) & (x <= xlim[1])
        )
        shown.append(mag[inside])
    values = np.concatenate(shown)
    if data.ylim_db is not None:
        ax_mag.set_ylim(*data.ylim_db)
    elif values.size:
        top = float(values.max())
        ax_mag.set_ylim(max(float(values.min()), top - 200) - 5, top + 10)
    ax_mag.set_title(data.title)
    ax_mag.set_ylabel(f"|{data.quantity}| [dB]")
    ax_ph.set_ylabel("phase [deg]")
    ax_ph.set_xlabel("frequency [Hz]" if hz else "frequency [rad/s]")
    for ax in (ax_mag, ax_ph):
        _log_ticks(ax)
        if xlim is not None:
            ax.set_xlim(*xlim)
        ax.grid(True, which="major", alpha=0.35)
        ax.grid(True, which="minor", alpha=0.12)
    ax_mag.legend(fontsize=7, loc="best")
    return fig


def _results_style(results: Sequence[SimulationResult]) -> list[dict[str, Any]]:
    seen: list[str] = []
    styles: list[dict[str, Any]] = []
    for res in results:
        continuous = res.controller.endswith("(continuous)")
        group = res.controller.removesuffix(" (continuous)")
        styles.append(
            {
                "color": _colour(group, seen),
                "linestyle": "--" if continuous else "-",
                "linewidth": 1.1 if continuous else 1.4,
                "label": res.controller,
            }
        )
    return styles


def _check(results: Sequence[SimulationResult]) -> None:
    if not results:
        raise InputError("results", len(results), "nothing to plot")


def time_response_figure(results: Sequence[SimulationResult], title: str) -> Figure:
    """Figs. 11, 12: load angle θ_L (mrad) and applied motor torque T_M against time."""
    _check(results)
    fig, (ax_th, ax_T) = _figure(2, 5.2)
    for res, style in zip(results, _results_style(results), strict=True):
        ax_th.plot(res.t, 1e3 * res.theta_L, **style)
        ax_T.plot(res.t, res.T_M, **style)
    ax_th.set_title(title)
    ax_th.set_ylabel("load angle θ_L [mrad]")
    ax_T.set_ylabel("motor torque T_M [N·m]")
    ax_T.set_xlabel("time [s]")
    for ax in (ax_th, ax_T):
        ax.grid(True, alpha=0.3)
    ax_th.legend(fontsize=8, loc="best")
    return fig


def tracking_figure(results: Sequence[SimulationResult], title: str) -> Figure:
    """Fig. 13: the reference θ_L^ref and each controller's load angle θ_L (rad)."""
    _check(results)
    fig, (ax,) = _figure(1, 3.8)
    first = results[0]
    ax.plot(first.t, first.r, color="black", linewidth=2.4, alpha=0.35, label="reference θ_L^ref")
    for res, style in zip(results, _results_style(results), strict=True):
        ax.plot(res.t, res.theta_L, **style)
    ax.set_title(title)
    ax.set_ylabel("load angle [rad]")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


def tracking_error_figure(results: Sequence[SimulationResult], title: str) -> Figure:
    """Fig. 14: the load-angle error ``θ_L^ref − θ_L`` (mrad), RMS in the legend."""
    _check(results)
    fig, (ax,) = _figure(1, 3.8)
    for res, style in zip(results, _results_style(results), strict=True):
        label = f"{res.controller} (RMS {1e3 * res.rms_error:.3g} mrad)"
        ax.plot(res.t, 1e3 * res.e_L, **{**style, "label": label})
    ax.set_title(title)
    ax.set_ylabel("error θ_L^ref − θ_L [mrad]")
    ax.set_xlabel("time [s]")
    ax.grid(True, alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    return fig


# metric key -> (axis label, log scale)
SWEEP_METRICS: dict[str, tuple[str, bool]] = {
    "Ms": ("peak sensitivity Ms", False),
    "disk_margin": ("disk margin α", False),
    "gain_margin_dB": ("gain margin [dB]", False),
    "phase_margin_deg": ("phase margin [deg]", False),
    "decay_rate": ("min decay rate [1/s]", True),
    "damping": ("min damping ratio ζ", False),
}


def sweep_figure(
    parameter: str,
    values: dict[str, FloatArray],
    metrics: dict[str, dict[str, FloatArray]],
    limits: dict[str, float] | None = None,
    title: str = "",
) -> Figure:
    """Robustness metrics of several controllers against one plant parameter (log axis).

    ``values[name]`` are the parameter samples of controller ``name`` and
    ``metrics[name][key]`` the metric there, for the keys of :data:`SWEEP_METRICS`;
    ``limits[key]`` draws a constraint as a dotted black line.  Unstable samples should carry
    NaN (they leave a gap).
    """
    if not values:
        raise InputError("values", values, "nothing to plot")
    fig = Figure(figsize=(7.0, 7.5))
    FigureCanvasAgg(fig)
    fig.subplots_adjust(left=0.11, right=0.98, top=0.94, bottom=0.08, hspace=0.35, wspace=0.3)
    seen: list[str] = []
    lo = min(float(np.min(x)) for x in values.values())
    hi = max(float(np.max(x)) for x in values.values())
    for i, (key, (label, log)) in enumerate(SWEEP_METRICS.items()):
        ax = fig.add_subplot(3, 2, i + 1)
        for name, x in values.items():
            ax.plot(x, metrics[name][key], color=_colour(name, seen), label=name, marker=".")
        if limits and key in limits:
            ax.axhline(limits[key], color="black", linestyle=":", linewidth=1.0, label="limit")
        ax.set_xscale("log")
        shown = np.concatenate([np.ravel(metrics[name][key]) for name in values])
        shown = shown[np.isfinite(shown)]
        if log and shown.size and bool(np.all(shown > 0)):  # an unstable loop decays below 0
            ax.set_yscale("log")
        if not shown.size:  # every sample unstable (NaN): nothing sets the J_L axis's limits
            ax.set_xlim(lo / 1.1, hi * 1.1)
            ax.text(0.5, 0.3, "unstable at every sample", transform=ax.transAxes, ha="center")
        _log_ticks(ax)
        # a range of J_L is often less than a decade: label a few values inside it
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xticks([float(f"{v:.2g}") for v in np.geomspace(lo, hi, 5)])
        ax.set_ylabel(label, fontsize=9)
        ax.grid(True, which="both", alpha=0.3)
        if i >= 4:
            ax.set_xlabel(parameter)
        if i == 0:
            ax.legend(fontsize=7, loc="best")
    if title:
        fig.suptitle(title, fontsize=11)
    return fig


def figure_bytes(fig: Figure, fmt: str) -> bytes:
    """The figure as PNG, SVG or PDF bytes, identical on every run (fixed metadata and salt)."""
    if fmt not in FORMATS:
        raise InputError("format", fmt, f"choose from {', '.join(FORMATS)}")
    buffer = io.BytesIO()
    # SVG element ids are hashed from a salt; fixing it makes reruns byte-identical
    with mpl.rc_context({"svg.hashsalt": "srcdob", "svg.fonttype": "path"}):
        fig.savefig(buffer, format=fmt, dpi=120, metadata=_METADATA[fmt])
    return buffer.getvalue()


# ---------------------------------------------------------------------------------------------
# drawing in a worker process
#
# A save is matplotlib drawing every artist again (ticks, tick labels and their layout, text,
# lines): ~0.1 s per format and figure with nothing in particular dominating (PNG encoding,
# PDF fonts and path simplification are a few per cent; the first figure also loads the fonts,
# the first log-scale axis the mathtext parser), so the way to spend less time is to draw
# elsewhere.  The worker is a separate interpreter (``python -c``: never a fork of this
# process, never importing its ``__main__``), started on first use and reused, that draws
# pickled copies of figures.  Its bytes are those of :func:`figure_bytes` here (same
# matplotlib, fonts and rcParams, which are sent along), so where a file is drawn never
# changes it.  A job waits in a queue until the worker is ready and free, and its owner takes
# it back and draws it here rather than wait; without a worker (failed, not a POSIX system)
# or for a figure that does not pickle, everything is drawn here.

_BOOT = """
import pickle, sys
def _read(n):
    data = b""
    while len(data) < n:
        chunk = sys.stdin.buffer.read(n - len(data))
        if not chunk:
            raise SystemExit(0)
        data += chunk
    return data
sys.path[:] = pickle.loads(_read(int.from_bytes(_read(8), "big")))
from srcdob.reports.figures import _serve
_serve()
"""
_TIMEOUT = 600.0  # seconds to wait for the worker's figure before drawing it here instead
_LOCAL = ("png",)  # what render_figure draws here while the worker draws the other formats


def _send(stream: IO[bytes], payload: bytes) -> None:
    stream.write(len(payload).to_bytes(8, "big") + payload)
    stream.flush()


def _read_exactly(stream: IO[bytes], size: int) -> bytes:
    data = bytearray()
    while len(data) < size:
        chunk = stream.read(size - len(data))
        if not chunk:
            raise EOFError("the stream ended")
        data += chunk
    return bytes(data)


def _read_frame(stream: IO[bytes]) -> bytes:
    return _read_exactly(stream, int.from_bytes(_read_exactly(stream, 8), "big"))


def _payload(fig: Figure, formats: Sequence[str]) -> bytes | None:
    """A job for the worker: the rcParams a save reads, the figure and the formats (``None``
    when the figure does not pickle, e.g. a lambda tick formatter)."""
    skip = {"backend", "backend_fallback", "interactive"}
    rc = {key: value for key, value in dict.items(mpl.rcParams) if key not in skip}
    try:
        return pickle.dumps((rc, fig, list(formats)), protocol=pickle.HIGHEST_PROTOCOL)
    except (pickle.PicklingError, TypeError, AttributeError):
        return None


def _rekey_transforms(root: object) -> None:
    """Repair the transforms of an unpickled figure (in place).

    matplotlib (3.11) keys ``TransformNode._parents`` by ``id(parent)``, and its
    ``__setstate__`` keeps the ids of the *pickling* process's parents as keys.  A transform
    created later at such an address then replaces the entry of an unrelated live parent,
    whose invalidation is lost: seen as the tick labels of an SVG or PDF drawn after the PNG
    keeping the PNG's dpi in their offset (7 pt x (120/72 − 1) = 4.67 pt lower), in some runs
    only (it depends on the addresses).  Keyed by the parents' own ids again, as matplotlib
    keys them when it builds a figure."""
    seen: set[int] = set()
    stack = [root]
    while stack:
        obj = stack.pop()
        if id(obj) in seen:
            continue
        seen.add(id(obj))
        if isinstance(obj, TransformNode):
            _rekey(obj)
        if isinstance(obj, dict):
            stack.extend(obj.values())
        elif isinstance(obj, list | tuple | set | frozenset):
            stack.extend(obj)
        elif type(obj).__module__.startswith("matplotlib") and hasattr(obj, "__dict__"):
            stack.extend(vars(obj).values())


def _rekey(node: Any) -> None:
    # ``_parents`` is private (not in matplotlib's stubs): id(parent) -> weak reference
    table: dict[int, weakref.ref[Any]] = {}
    for ref in node._parents.values():
        parent = ref()
        if parent is not None:
            table[id(parent)] = weakref.ref(parent, functools.partial(_forget, table, id(parent)))
    node._parents = table


def _forget(table: dict[int, weakref.ref[Any]], key: int, _dead: object) -> None:
    table.pop(key, None)


def _load_job(payload: bytes) -> tuple[Any, Figure, list[str]]:
    rc, fig, formats = pickle.loads(payload)
    _rekey_transforms(fig)
    return rc, fig, formats


def _draw_job(payload: bytes) -> dict[str, bytes]:
    rc, fig, formats = _load_job(payload)
    with mpl.rc_context(rc):
        return {fmt: figure_bytes(fig, fmt) for fmt in formats}


def _serve() -> None:
    """The worker's loop: jobs of :func:`_payload` in, ``("ok", bytes by format)`` or
    ``("error", message)`` out, in order, until the parent closes the pipe."""
    stdin, stdout = sys.stdin.buffer, sys.stdout.buffer
    sys.stdout = sys.stderr  # nothing but frames on the pipe
    import matplotlib.backends.backend_pdf
    import matplotlib.backends.backend_svg  # noqa: F401

    stdout.write(b"R")
    stdout.flush()
    while True:
        try:
            job = _read_frame(stdin)
        except EOFError:
            return
        try:
            answer: tuple[str, Any] = ("ok", _draw_job(job))
        except Exception as err:
            answer = ("error", f"{type(err).__name__}: {err}")
        _send(stdout, pickle.dumps(answer, protocol=pickle.HIGHEST_PROTOCOL))


class _Job:
    """A figure to draw: ``state`` is ``"queued"`` (anyone may take it), ``"sent"`` (the
    worker has it; its answer comes in ``future``) or ``"taken"`` (drawn by its owner)."""

    __slots__ = ("future", "payload", "state", "worker")

    def __init__(self, payload: bytes, worker: _Worker) -> None:
        self.payload, self.worker = payload, worker
        self.state = "queued"
        self.future: Future[dict[str, bytes]] = Future()


class _Worker:
    """The worker process, its queue of jobs and two threads (one sends the jobs, one receives
    the answers, so neither side waits on a full pipe).  A job waits in the queue until the
    worker is ready and free; until then its owner may take it back and draw it itself, so
    nobody ever waits for the worker to start or to finish somebody else's figure.  Given up
    for good after any failure (its jobs are then drawn by their owners)."""

    def __init__(self) -> None:
        self.lock = threading.Condition()
        self.queue: collections.deque[_Job] = collections.deque()
        self.sent: collections.deque[_Job] = collections.deque()
        # a POSIX Python whose executable is a Python (not an embedding application)
        usable = os.name == "posix" and Path(sys.executable or "-").name.startswith("python")
        self.state = "idle" if usable else "broken"  # then starting, ready, closing
        self.process: subprocess.Popen[bytes] | None = None

    def submit(self, payload: bytes) -> _Job:
        """Queue a job (starting the worker on first use)."""
        job = _Job(payload, self)
        with self.lock:
            if self.state == "idle":
                self._start()
            if self.state in ("starting", "ready"):
                self.queue.append(job)
                self.lock.notify_all()
        return job

    def start(self) -> None:
        with self.lock:
            if self.state == "idle":
                self._start()

    def claim(self, job: _Job) -> bool:
        """Take a job back if the worker has not got it yet."""
        with self.lock:
            if job.state != "queued":
                return False
            job.state = "taken"
            if job in self.queue:
                self.queue.remove(job)
            return True

    def _start(self) -> None:
        try:
            self.process = subprocess.Popen(
                [sys.executable, "-c", _BOOT],
                stdin=subprocess.PIPE,
                stdout=subprocess.PIPE,
                stderr=subprocess.DEVNULL,
                bufsize=0,
            )
        except (OSError, ValueError):
            self.state = "broken"
            return
        self.state = "starting"
        for loop in (self._send_loop, self._receive_loop):
            threading.Thread(target=loop, name="srcdob-figures", daemon=True).start()
        atexit.register(self.close)

    def _next(self) -> _Job | None:
        """The next job for the worker, once it is ready and has answered the previous one
        (so that the others stay in the queue, free to be taken back)."""
        with self.lock:
            while self.state in ("starting", "ready") and (
                self.state == "starting" or self.sent or not self.queue
            ):
                self.lock.wait()
            if self.state != "ready":
                return None
            job = self.queue.popleft()
            job.state = "sent"
            self.sent.append(job)
            return job

    def _send_loop(self) -> None:
        process = self.process
        if process is None or process.stdin is None:
            return
        try:
            _send(process.stdin, pickle.dumps(list(sys.path)))
            while (job := self._next()) is not None:
                _send(process.stdin, job.payload)
            process.stdin.close()
        except OSError:
            self.fail()

    def _receive_loop(self) -> None:
        process = self.process
        if process is None or process.stdout is None:
            return
        try:
            if process.stdout.read(1) != b"R":
                raise EOFError("the figure worker did not start")
            with self.lock:
                if self.state == "starting":
                    self.state = "ready"
                self.lock.notify_all()
            while True:
                status, value = pickle.loads(_read_frame(process.stdout))
                with self.lock:
                    job = self.sent.popleft()
                    self.lock.notify_all()
                if status == "ok":
                    job.future.set_result(value)
                else:
                    job.future.set_exception(RuntimeError(value))
        except (OSError, EOFError, IndexError, ValueError, pickle.UnpicklingError):
            self.fail()

    def fail(self) -> None:
        with self.lock:
            self.state = "broken"
            sent, self.sent = list(self.sent), collections.deque()
            self.lock.notify_all()
        for job in sent:
            if not job.future.done():
                job.future.set_exception(RuntimeError("the figure worker stopped"))
        if self.process is not None and self.process.poll() is None:
            self.process.kill()

    def close(self) -> None:
        """Stop the worker (at interpreter exit): queued jobs stay with their owners."""
        with self.lock:
            if self.state not in ("starting", "ready"):
                return
            self.state = "closing"
            self.lock.notify_all()
        if self.process is not None:
            try:
                self.process.wait(timeout=10)
            except subprocess.TimeoutExpired:
                self.process.kill()
        self.fail()


_WORKER = _Worker()


def _after_fork() -> None:
    """A forked child has neither the worker's threads nor its pipes: a new (idle) worker."""
    global _WORKER  # noqa: PLW0603
    _WORKER = _Worker()


if hasattr(os, "register_at_fork"):
    os.register_at_fork(after_in_child=_after_fork)


def _collect(job: _Job) -> dict[str, bytes]:
    """The job's bytes: drawn here if the worker has not got it yet (or failed, or belongs to
    the parent of a fork), else the worker's answer."""
    if job.worker is _WORKER and not job.worker.claim(job):
        try:
            return job.future.result(timeout=_TIMEOUT)
        except (RuntimeError, TimeoutError):
            job.worker.fail()
    return _draw_job(job.payload)


def _formats(formats: Sequence[str]) -> list[str]:
    wanted = list(dict.fromkeys(formats))
    for fmt in wanted:
        if fmt not in FORMATS:
            raise InputError("format", fmt, f"choose from {', '.join(FORMATS)}")
    return wanted


def render_figure(fig: Figure, formats: Sequence[str], parallel: bool = True) -> dict[str, bytes]:
    """The figure in each of ``formats`` (the bytes of :func:`figure_bytes`, in that order).

    With ``parallel`` and several formats, the PNG is drawn here while the worker process
    draws the others (if it is not ready or busy by then, they are drawn here too)."""
    wanted = _formats(formats)
    remote = [fmt for fmt in wanted if fmt not in _LOCAL] if len(wanted) > 1 else []
    payload = _payload(fig, remote) if parallel and remote else None
    job = _WORKER.submit(payload) if payload is not None else None
    done = {fmt: figure_bytes(fig, fmt) for fmt in wanted if job is None or fmt not in remote}
    if job is not None:
        done.update(_collect(job))
    return {fmt: done[fmt] for fmt in wanted}


def figure_files(
    stage: StagedOutput, stem: str, fig: Figure, formats: Sequence[str], parallel: bool = True
) -> None:
    """Stage ``stem.<fmt>`` for each of ``formats`` (:func:`render_figure`)."""
    for fmt, data in render_figure(fig, formats, parallel).items():
        stage.write_bytes(f"{stem}.{fmt}", data)


class FigureFiles:
    """Figures staged without waiting for them to be drawn: :meth:`add` queues a copy of the
    figure (as it is then) for the worker process and returns; :meth:`wait` (or leaving the
    ``with`` block without an error) stages every file, drawing here, newest first, whatever
    the worker has not got by then.  The files are those of :func:`figure_files`::

        with staged_output(out) as stage, FigureFiles(stage) as figures:
            figures.add("fig04_plant", fig, ("png", "svg", "pdf"))
            ...  # compute the next figure meanwhile
    """

    def __init__(self, stage: StagedOutput, parallel: bool = True) -> None:
        self.stage, self.parallel = stage, parallel
        self.jobs: list[tuple[str, _Job]] = []
        if parallel:
            _WORKER.start()  # it boots while the caller computes the first figure

    def add(self, stem: str, fig: Figure, formats: Sequence[str]) -> None:
        wanted = _formats(formats)
        payload = _payload(fig, wanted) if self.parallel else None
        if payload is None:  # drawn here and now
            for fmt in wanted:
                self.stage.write_bytes(f"{stem}.{fmt}", figure_bytes(fig, fmt))
            return
        self.jobs.append((stem, _WORKER.submit(payload)))

    def wait(self) -> None:
        jobs, self.jobs = self.jobs, []
        drawn = {stem: _collect(job) for stem, job in reversed(jobs)}
        for stem, _ in jobs:
            for fmt, data in drawn[stem].items():
                self.stage.write_bytes(f"{stem}.{fmt}", data)

    def __enter__(self) -> FigureFiles:
        return self

    def __exit__(self, kind: type[BaseException] | None, *_: object) -> None:
        if kind is None:
            self.wait()
        else:
            for _stem, job in self.jobs:
                job.worker.claim(job)
            self.jobs = []
