"""Time simulation of a digital controller on the two-inertia plant (Figs. 11–14).

The controller runs at the sample time ``T_s`` on sampled encoder angles; the torque it computes
at sample ``k`` is applied through a zero-order hold after ``delay_samples`` samples; the plant
between samples is the exact ZOH discretisation, so the plant state is exact at the sample
instants (docs/design.md, "The digital implementation").  Disturbances and the reference are
sampled and held like the torque (exact for the step scenarios, whose steps fall on samples).

Two paths give the same answer when there is no nonlinearity (tested):

* linear: the closed loop of :func:`srcdob.loops.closed_loop` as one state space, run by a
  lifted recursion over blocks of 32 samples (compiled matrix products over all blocks at once;
  6–8× faster than the plain steps), the plain steps where that form is not to be trusted (an
  unstable loop, a short run, blocks that round badly).  Its signals equal the plain steps' to
  rounding, but not step for step: each block starts where the lifted recursion puts it, not
  exactly where the block before ended, so a replay of the angles through the drive's code
  drifts from the simulated torque by more than with the plain steps (``step_by_step=True``);
* nonlinear (``impl.torque_limit``, ``impl.motor_encoder_counts``, ``impl.load_encoder_counts``):
  the controller's difference equations (:func:`srcdob.digital.controller_ss`) and the ZOH plant
  stepped sample by sample, with saturation of the computed torque and quantisation of the
  measured angles in the loop.

Three options run the controller as the drive does, :class:`srcdob.runtime.DriveController`
(its block description stepped on numbers, as the C library of ``srcdob codegen`` runs it),
on the same ZOH plant: ``anti_windup=True`` (the observer fed the limited torque, conditional
integration while the limit acts), ``switches`` (gains switched bumplessly during the run,
e.g. between the rows of a binned schedule) and ``single_precision=True`` (the controller's
numbers and arithmetic in binary32, as a ``float`` build: :mod:`srcdob.precision`; the plant
stays in double). All are off by default; without them nothing changes.

:func:`simulate_continuous` runs the ideal continuous-time loop (true derivatives, no delay) for
comparison.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from srcdob import validate
from srcdob._threads import single_blas_thread
from srcdob.arrays import FloatArray
from srcdob.controllers import Controller
from srcdob.digital import ControllerParameters, controller_program, controller_ss
from srcdob.errors import CheckFailed, InputError
from srcdob.loops import closed_loop
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import StateSpace, plant_ss, zoh
from srcdob.runtime import Design, DriveController
from srcdob.trajectory import Trajectory, hip_reaction_torque, knee_step_trajectory

__all__ = [
    "MAX_SIMULATION_SAMPLES",
    "SCENARIO_DURATIONS",
    "SCENARIO_NAMES",
    "Scenario",
    "SimulationResult",
    "builtin_scenario",
    "simulate",
    "simulate_continuous",
    "trajectory_scenario",
]


SCENARIO_NAMES = ("motor-step", "load-step", "tracking")
SCENARIO_DURATIONS = {"motor-step": 2.0, "load-step": 2.0, "tracking": 4.5}  # s
# the samples one run may hold: its signals and files take about 1 GB per million samples
MAX_SIMULATION_SAMPLES = 1_000_000

# the part of a run averaged for the steady-state error (the last 10 %)
_STEADY_FRACTION = 0.1
_EPS = float(np.finfo(float).eps)
# the closed loop's outputs a simulation result keeps
_RESULT_OUTPUTS = ("theta_M", "theta_L", "omega_M", "omega_L", "T_M")


def _frozen(values: object, name: str, size: int | None = None) -> FloatArray:
    array = validate.array(name, values, ndim=1)
    if size is not None and array.size != size:
        raise InputError(name, array.size, f"length must equal that of t ({size})")
    return array


@dataclass(frozen=True, eq=False)
class Scenario:
    """Exogenous signals on a uniform time grid: reference ``r`` (load angle, rad) and the
    opposing disturbance torques ``d_M``, ``d_L`` (N·m), each held over a sample."""

    name: str
    t: FloatArray
    r: FloatArray
    d_M: FloatArray
    d_L: FloatArray
    description: str = ""

    def __post_init__(self) -> None:
        t = _frozen(self.t, "t")
        if t.size < 2:
            raise InputError("t", t.size, "needs at least two samples")
        object.__setattr__(self, "t", t)
        for name in ("r", "d_M", "d_L"):
            object.__setattr__(self, name, _frozen(getattr(self, name), name, t.size))

    @property
    def sample_time(self) -> float:
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    def check_sample_time(self, sample_time: float) -> None:
        if abs(self.sample_time - sample_time) > 1e-6 * sample_time:
            raise InputError(
                f"scenario {self.name!r} sample interval",
                self.sample_time,
                f"differs from the controller's sample time {sample_time:g} s",
            )


def _step(t: FloatArray, at: float, size: float) -> FloatArray:
    # a half-sample margin so a step "at 0.5 s" starts exactly on the sample at 0.5 s
    dt = t[1] - t[0]
    return np.where(t >= at - 0.5 * dt, size, 0.0)


def builtin_scenario(name: str, sample_time: float, duration: float | None = None) -> Scenario:
    """A built-in scenario of section V at sample time ``T_s``.

    * ``"motor-step"`` (Fig. 11): reference 0, motor-side step disturbance ``d_M`` = 1 N·m at
      0.5 s; 2 s.
    * ``"load-step"`` (Fig. 12): reference 0, load-side step ``d_L`` = 120 N·m at 0.5 s (the
      ankle's 1 N·m through its 120:1 gear); 2 s.
    * ``"tracking"`` (Figs. 13, 14): the synthetic knee step cycle of
      :func:`srcdob.trajectory.knee_step_trajectory` with the hip's reaction torque
      :func:`srcdob.trajectory.hip_reaction_torque` as ``d_L``; 4.5 s.
    """
    validate.choice("scenario", name, SCENARIO_NAMES, reason="unknown; choose from {choices}")
    span = validate.positive("duration", duration) if duration else SCENARIO_DURATIONS[name]
    samples = span / validate.positive("sample_time", sample_time) + 1
    if samples > MAX_SIMULATION_SAMPLES:  # refused before any array is made
        raise InputError(
            "sample_time",
            sample_time,
            f"the {name} scenario lasts {span:g} s, {samples:.4g} samples at this sampling; "
            f"a simulation holds at most {MAX_SIMULATION_SAMPLES} (srcdob.simulate."
            "MAX_SIMULATION_SAMPLES)",
        )
    if name == "tracking":
        traj = knee_step_trajectory(sample_time, span)
        return Scenario(
            name,
            traj.t,
            traj.theta_L_ref,
            np.zeros(traj.t.size),
            hip_reaction_torque(traj.t),
            "synthetic knee step cycle with the hip's reaction torque on the load",
        )
    t = np.arange(round(span / sample_time) + 1, dtype=float) * sample_time
    zero = np.zeros(t.size)
    if name == "motor-step":
        return Scenario(name, t, zero, _step(t, 0.5, 1.0), zero, "d_M = 1 N·m step at 0.5 s")
    return Scenario(name, t, zero, zero, _step(t, 0.5, 120.0), "d_L = 120 N·m step at 0.5 s")


def trajectory_scenario(trajectory: Trajectory, name: str = "tracking") -> Scenario:
    """A tracking scenario from a user's trajectory (no disturbance); time starts at its t[0]."""
    if trajectory.t.size > MAX_SIMULATION_SAMPLES:
        raise InputError(
            "trajectory",
            f"{trajectory.t.size} samples",
            f"a simulation holds at most {MAX_SIMULATION_SAMPLES} (srcdob.simulate."
            "MAX_SIMULATION_SAMPLES)",
        )
    zero = np.zeros(trajectory.t.size)
    return Scenario(
        name,
        trajectory.t,
        trajectory.theta_L_ref,
        zero,
        zero,
        f"trajectory from {trajectory.source}" if trajectory.source else "user trajectory",
    )


@dataclass(frozen=True, eq=False)
class SimulationResult:
    """Sampled signals of one run (at the sample instants) and summary numbers.

    ``T_M`` is the torque applied over ``[t_k, t_{k+1})`` (after delay and saturation).  The
    summary is on the load-angle error ``e_L = r − θ_L`` (rad): ``steady_state_error`` its mean
    over the last 10 % of the run, ``rms_error`` its RMS over the run, ``peak_error`` its
    largest magnitude.
    """

    scenario: str
    controller: str
    t: FloatArray
    theta_M: FloatArray
    theta_L: FloatArray
    omega_M: FloatArray
    omega_L: FloatArray
    T_M: FloatArray
    r: FloatArray
    d_M: FloatArray
    d_L: FloatArray
    steady_state_error: float = field(init=False)
    rms_error: float = field(init=False)
    peak_error: float = field(init=False)

    def __post_init__(self) -> None:
        t = _frozen(self.t, "t")
        object.__setattr__(self, "t", t)
        for name in ("theta_M", "theta_L", "omega_M", "omega_L", "T_M", "r", "d_M", "d_L"):
            object.__setattr__(self, name, _frozen(getattr(self, name), name, t.size))
        e = self.e_L
        tail = max(1, math.ceil(_STEADY_FRACTION * e.size))
        # an unstable loop's finite but huge error: its statistics are inf, not a warning
        with np.errstate(over="ignore"):
            object.__setattr__(self, "steady_state_error", float(np.mean(e[-tail:])))
            object.__setattr__(self, "rms_error", float(np.sqrt(np.mean(e**2))))
        object.__setattr__(self, "peak_error", float(np.max(np.abs(e))))

    @property
    def e_L(self) -> FloatArray:
        """Load-angle tracking error ``r − θ_L`` (rad)."""
        return np.asarray(self.r - self.theta_L, dtype=float)

    def summary(self) -> dict[str, float | str]:
        return {
            "scenario": self.scenario,
            "controller": self.controller,
            "steady_state_error": self.steady_state_error,
            "rms_error": self.rms_error,
            "peak_error": self.peak_error,
        }

    def columns(self) -> dict[str, FloatArray]:
        """The signals by name, in CSV column order."""
        names = ("t", "r", "theta_L", "theta_M", "omega_L", "omega_M", "T_M", "d_M", "d_L")
        return {name: getattr(self, name) for name in names}


def _stepped(sys_A: FloatArray, sys_B: FloatArray, U: FloatArray) -> FloatArray:
    """States ``x[0..N−1]`` of ``x[k+1] = A x[k] + B u[k]`` from ``x[0] = 0`` (rows of ``U``),
    one step after the other: the reference arithmetic of the linear path, and its fallback."""
    N, nx = U.shape[0], sys_A.shape[0]
    # rows z[k] = [x[k], u[k]]; one dot per step writes x[k+1] in place (numpy's per-call
    # overhead, not arithmetic, is what a loop over 20,000 small steps pays for)
    Z = np.zeros((N, nx + U.shape[1]))
    Z[:, nx:] = U
    M = np.ascontiguousarray(np.vstack([sys_A.T, sys_B.T]))
    dot = np.dot
    for k in range(N - 1):
        dot(Z[k], M, out=Z[k + 1, :nx])
    return np.ascontiguousarray(Z[:, :nx])


# The lifted recursion (see _lifted): m = _LIFT_BLOCK samples per block, the block starts
# lifted once more with _LIFT_INNER_BLOCK blocks per block; the Python-level loops left run
# N/(32·16), 16 and 32 times.  Longer blocks lift higher powers of A, which round worse.  A
# run (or a recursion of block starts) of fewer than _LIFT_MIN_BLOCKS blocks is stepped.
_LIFT_BLOCK = 32
_LIFT_INNER_BLOCK = 16
_LIFT_MIN_BLOCKS = 4
# Largest accepted defect of a block (see _lifted), in units of the rounding of m plain steps:
# the closed loops of the matrix studies reach a few hundred (the cancellation of large angle
# terms in the controller's output), a lifted form that has lost accuracy thousands and more.
_LIFT_DEFECT_LIMIT = 1e3


def _lifted(
    sys_A: FloatArray,
    sys_B: FloatArray,
    sys_C: FloatArray,
    sys_D: FloatArray,
    U: FloatArray,
    *,
    block: int = _LIFT_BLOCK,
    inner: int | None = _LIFT_INNER_BLOCK,
) -> FloatArray | None:
    """Outputs ``y[k] = C x[k] + D u[k]`` (one row per output) of the states of
    :func:`_stepped`, by a lifted (blocked) recursion; ``None`` when the lifted form is not to be
    trusted.

    With ``m = block`` and ``s_b = x[b m]``, the block starts follow the m-step recursion
    ``s_{b+1} = A^m s_b + Σ_j A^{m−1−j} B u[b m + j]`` (the input sums are one matrix product
    over all blocks; the recursion is lifted once more in the same way with ``inner`` blocks
    per block, or stepped, one Python-level step per block); the states inside the blocks are then
    stepped with ``x[k+1] = A x[k] + B u[k]`` itself, all blocks at once (``m`` matrix products
    of ``N/m`` rows).  Everything is done in the loop's own coordinates: no eigenvectors, so
    repeated or defective eigenvalues (the delay line's Jordan block at 0) and lightly damped
    modes need nothing special, and each step inside a block is a plain step.

    Stepping block ``b`` on past its end gives ``x[(b+1) m]`` a second time; the difference
    from ``s_{b+1}`` (the block's defect) measures the rounding of the m-step recursion.
    ``None`` (the caller steps instead) when the loop is not asymptotically stable (the powers
    ``A^i`` grow, and a diverging run must overflow at the same sample as the plain steps),
    when anything is not finite, or when a defect exceeds ``_LIFT_DEFECT_LIMIT`` times the
    rounding of m plain steps on the block's values.
    """
    N, nu = U.shape
    nx = sys_A.shape[0]
    m = block
    nb = -(-N // m)  # blocks, the last one padded with zero inputs
    if nb < _LIFT_MIN_BLOCKS or not (np.isfinite(sys_A).all() and np.isfinite(sys_B).all()):
        return None
    if np.abs(np.linalg.eigvals(sys_A)).max() >= 1.0:
        return None
    if N % m == 0:
        padded = np.ascontiguousarray(U)
    else:
        padded = np.zeros((nb * m, nu))
        padded[:N] = U
    # A^i B for i < m (the input sums) and A^m (the block step), by the same left products
    AB = np.empty((m, nx, nu))
    AB[0] = sys_B
    power = sys_A
    for i in range(1, m):
        AB[i] = sys_A @ AB[i - 1]
        power = sys_A @ power
    gamma = AB[::-1].transpose(0, 2, 1).reshape(m * nu, nx)  # row block j: (A^{m−1−j} B)^T
    # block starts s_b: the states of the recursion s_{b+1} = A^m s_b + g_b over the blocks'
    # input sums g_b, itself lifted (or stepped, when it has too few blocks)
    G = padded.reshape(nb, m * nu) @ gamma
    eye = np.eye(nx)
    zero = np.zeros((nx, nx))
    lifted = None if inner is None else _lifted(power, eye, eye, zero, G, block=inner, inner=None)
    S = lifted.T if lifted is not None else _stepped(power, eye, G)
    # inside the blocks, all blocks stepped together from the block starts: at step i, column b
    # of x holds x[b m + i] and that of Y[i] its outputs; after m steps x holds x[(b+1) m] once
    # more.  Only the outputs are kept (the states of a long run take much memory, and
    # allocating it costs as much as the arithmetic); one column per block, because A @ x
    # runs faster than x @ A^T on these shapes
    inputs = padded.reshape(nb, m, nu).transpose(1, 2, 0)  # [i, :, b] = u[b m + i]
    feedthrough = bool(sys_D.any())
    ny = sys_C.shape[0]
    x, x_next = np.ascontiguousarray(S.T), np.empty((nx, nb))  # one column per block
    Y = np.empty((m, ny, nb))
    matmul = np.matmul
    for i in range(m):
        u = inputs[i]
        y = Y[i]
        matmul(sys_C, x, out=y)
        if feedthrough:
            y += sys_D @ u
        matmul(sys_A, x, out=x_next)
        x_next += sys_B @ u
        x, x_next = x_next, x
    again = x[:, :-1]
    if not np.isfinite(again).all():
        return None
    defect = np.abs(again - S[1:].T).max(axis=1)
    # the size of the terms one plain step sums, per state, at the blocks' last steps (x_next
    # holds their states)
    terms = (np.abs(sys_A) @ np.abs(x_next) + np.abs(sys_B) @ np.abs(inputs[m - 1])).max(axis=1)
    if (defect > _LIFT_DEFECT_LIMIT * m * _EPS * terms).any():
        return None
    # the outputs in time order b m + i, output by output (a 2-D transpose each: ten times
    # faster than one 3-D one)
    out = np.empty((ny, nb, m))
    for o in range(ny):
        out[o] = Y[:, o].T
    return out.reshape(ny, nb * m)[:, :N]


def _linear_outputs(
    sys_A: FloatArray,
    sys_B: FloatArray,
    sys_C: FloatArray,
    sys_D: FloatArray,
    signals: Sequence[FloatArray],
) -> FloatArray:
    """Outputs ``y[k] = C x[k] + D u[k]`` (one row per output) of ``x[k+1] = A x[k] + B u[k]``
    from ``x[0] = 0``, ``u`` made of ``signals`` (one per input): the lifted recursion where it
    can be trusted, the plain steps otherwise."""
    N = signals[0].size
    # the inputs padded with zeros to whole blocks once, here, rather than copied again
    U = np.zeros((-(-N // _LIFT_BLOCK) * _LIFT_BLOCK, len(signals)))
    for j, signal in enumerate(signals):
        U[:N, j] = signal
    Y = _lifted(sys_A, sys_B, sys_C, sys_D, U)
    if Y is None:
        X = _stepped(sys_A, sys_B, U[:N])
        return sys_C @ X.T + sys_D @ U[:N].T
    return Y[:, :N]


def _result(
    scenario: Scenario,
    controller: str,
    *,
    theta_M: FloatArray,
    theta_L: FloatArray,
    omega_M: FloatArray,
    omega_L: FloatArray,
    T_M: FloatArray,
) -> SimulationResult:
    return SimulationResult(
        scenario=scenario.name,
        controller=controller,
        t=scenario.t,
        theta_M=theta_M,
        theta_L=theta_L,
        omega_M=omega_M,
        omega_L=omega_L,
        T_M=T_M,
        r=scenario.r,
        d_M=scenario.d_M,
        d_L=scenario.d_L,
    )


def _diverged(name: str, scenario: Scenario, signals: list[FloatArray]) -> None:
    """Raise :class:`CheckFailed` when a run overflowed (an unstable closed loop)."""
    bad = np.zeros(scenario.t.size, dtype=bool)
    for signal in signals:
        bad |= ~np.isfinite(signal)
    if bad.any():
        t_bad = float(scenario.t[int(np.flatnonzero(bad)[0])])
        raise CheckFailed(
            f"{name} in scenario {scenario.name!r}: the closed loop is unstable, the simulation "
            f"diverged (overflow at t = {t_bad:.4g} s)"
        )


def _outputs_result(scenario: Scenario, name: str, y: dict[str, FloatArray]) -> SimulationResult:
    _diverged(name, scenario, [y[k] for k in _RESULT_OUTPUTS])
    return _result(
        scenario,
        name,
        theta_M=y["theta_M"],
        theta_L=y["theta_L"],
        omega_M=y["omega_M"],
        omega_L=y["omega_L"],
        T_M=y["T_M"],
    )


def _quantiser(counts: int | None) -> float:
    """Angle resolution ``2π / counts`` (rad), 0 for an ideal encoder."""
    return 0.0 if counts is None else 2.0 * math.pi / counts


def _step_loop(
    plant_d: StateSpace,
    controller_d: StateSpace,
    *,
    delay: int,
    scenario: Scenario,
    torque_limit: float | None,
    q_M: float,
    q_L: float,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Step the ZOH plant and the controller's difference equations sample by sample.

    Returns the plant states ``X`` (N × 4, at the samples), the computed torque and the
    applied torque.  Saturation acts on the computed torque (what the drive accepts); the
    controller's own states see the unsaturated command (no anti-windup).  Encoders truncate
    towards −∞ to whole counts (``θ_q = q·floor(θ/q)``).
    """
    N = scenario.t.size
    Ap, Bp = plant_d.A, plant_d.B  # plant inputs [T_M, d_M, d_L]; states [θ_M, ω_M, θ_L, ω_L]
    Ac, Bc, Cc, Dc = controller_d.A, controller_d.B, controller_d.C, controller_d.D
    npl, nc = Ap.shape[0], Ac.shape[0]
    n = npl + nc
    # Row k of Z is w[k] = [x_plant; x_controller; θ_M,q; θ_L,q; T_applied; r; d_M; d_L]: the
    # exogenous columns are filled in advance, the three signals that pass through a
    # nonlinearity are written into their slots each step, so a step costs one dot product
    # (the torque) and one dot into the next row (the update).
    iM, iL, iT, iR = n, n + 1, n + 2, n + 3
    M = np.zeros((n + 6, n))  # w[k] @ M = [x_plant; x_controller][k + 1]
    M[:npl, :npl] = Ap.T
    M[iT, :npl] = Bp[:, 0]
    M[iR + 1 :, :npl] = Bp[:, 1:].T
    M[npl:n, npl:] = Ac.T
    M[iM : iM + 2, npl:] = Bc[:, 1:3].T
    M[iR, npl:] = Bc[:, 0]
    c = np.zeros(n + 6)  # w[k] @ c = computed torque
    c[npl:n] = Cc[0]
    c[iM : iM + 2] = Dc[0, 1:3]
    c[iR] = Dc[0, 0]
    Z = np.zeros((N, n + 6))
    Z[:, iR], Z[:, iR + 1], Z[:, iR + 2] = scenario.r, scenario.d_M, scenario.d_L
    limit = math.inf if torque_limit is None else torque_limit
    floor, dot = math.floor, np.dot
    computed = [0.0] * N
    pending = [0.0] * delay  # torques computed but not yet applied (FIFO ring)
    for k in range(N):
        row = Z[k]
        th_M = row.item(0)
        th_L = row.item(2)
        if q_M:
            row[iM] = q_M * floor(th_M / q_M)
        else:
            row[iM] = th_M
        if q_L:
            row[iL] = q_L * floor(th_L / q_L)
        else:
            row[iL] = th_L
        T = min(max(float(dot(row, c)), -limit), limit)
        computed[k] = T
        if delay:
            slot = k % delay
            T, pending[slot] = pending[slot], T
        row[iT] = T
        if k + 1 < N:
            dot(row, M, out=Z[k + 1, :n])
    X = np.ascontiguousarray(Z[:, :npl])
    return X, np.array(computed), np.ascontiguousarray(Z[:, iT])


def _drive_loop(
    plant_d: StateSpace,
    drive: DriveController,
    *,
    delay: int,
    scenario: Scenario,
    switches: list[tuple[int, Design]],
    q_M: float,
    q_L: float,
) -> tuple[FloatArray, FloatArray]:
    """The ZOH plant stepped with the drive's controller; returns the plant states ``X``
    (N × 4) and the applied torque. ``switches``: ``(sample, controller)`` pairs, sorted; the
    gains switch before the step at that sample. Encoders as in :func:`_step_loop`."""
    N = scenario.t.size
    Ap, Bp = plant_d.A, plant_d.B
    X = np.zeros((N, Ap.shape[0]))
    applied = np.zeros(N)
    pending = [0.0] * delay
    r, d_M, d_L = scenario.r, scenario.d_M, scenario.d_L
    queue = list(switches)
    floor = math.floor
    for k in range(N):
        x = X[k]
        while queue and queue[0][0] <= k:
            drive.switch(queue.pop(0)[1])
        th_M, th_L = float(x[0]), float(x[2])
        if q_M:
            th_M = q_M * floor(th_M / q_M)
        if q_L:
            th_L = q_L * floor(th_L / q_L)
        T = float(drive.step(float(r[k]), th_M, th_L))
        if delay:
            slot = k % delay
            T, pending[slot] = pending[slot], T
        applied[k] = T
        if k + 1 < N:
            X[k + 1] = Ap @ x + Bp @ np.array([T, d_M[k], d_L[k]])
    return X, applied


def _switch_samples(
    scenario: Scenario, ctrl: Controller, switches: Sequence[tuple[float, Controller]]
) -> list[tuple[int, Controller]]:
    """``(time, controller)`` as ``(first sample at or after time, controller)``, checked."""
    out = []
    dt = scenario.sample_time
    for index, item in enumerate(switches):
        if not (isinstance(item, tuple | list) and len(item) == 2):
            raise InputError(f"switches[{index}]", item, "must be a (time, controller) pair")
        time, target = item
        at = validate.number(f"switches[{index}] time", time)
        if getattr(target, "name", None) != ctrl.name:
            raise InputError(
                f"switches[{index}] controller",
                getattr(target, "name", target),
                f"must be a {ctrl.name} like the controller it replaces",
            )
        # the half-sample margin of the built-in steps: a switch "at 0.5 s" is at that sample
        k = int(np.searchsorted(scenario.t, at - 0.5 * dt))
        out.append((k, target))
    return sorted(out, key=lambda pair: pair[0])


def _is_nonlinear(impl: Implementation) -> bool:
    return (
        impl.torque_limit is not None
        or impl.motor_encoder_counts is not None
        or impl.load_encoder_counts is not None
    )


def _linear_run(system: StateSpace, scenario: Scenario) -> dict[str, FloatArray]:
    """The outputs of :data:`_RESULT_OUTPUTS` of a (discretised) closed loop with inputs
    [r, d_M, d_L] held over each sample."""
    signals = [scenario.r, scenario.d_M, scenario.d_L]
    names = ["r", "d_M", "d_L"]
    if "r_dot" in system.inputs:  # the ideal loop's PID derivative needs the reference rate
        signals.append(np.gradient(scenario.r, scenario.t))
        names.append("r_dot")
    order = [system.inputs.index(name) for name in names]
    rows = [system.outputs.index(name) for name in _RESULT_OUTPUTS]
    B, C, D = system.B[:, order], system.C[rows], system.D[np.ix_(rows, order)]
    with np.errstate(over="ignore", invalid="ignore"):  # divergence is reported by the caller
        Y = _linear_outputs(system.A, B, C, D, signals)
    return {name: Y[i] for i, name in enumerate(_RESULT_OUTPUTS)}


@single_blas_thread
def simulate(
    ctrl: Controller,
    plant: TwoInertiaParams,
    impl: Implementation,
    scenario: Scenario,
    *,
    label: str | None = None,
    step_by_step: bool | None = None,
    anti_windup: bool = False,
    switches: Sequence[tuple[float, Controller]] = (),
    single_precision: bool = False,
) -> SimulationResult:
    """Run the digital controller ``ctrl`` on the (true) plant ``plant`` through ``scenario``.

    Without nonlinearities in ``impl`` the closed-loop state space is run (fast path);
    with a torque limit or encoder quantisation the controller's difference equations and the
    ZOH plant are stepped sample by sample.  ``step_by_step`` forces one path (``None``: by
    ``impl``; ``False`` with nonlinearities is an error).  ``label`` names the controller in
    the result (default ``ctrl.name``).  An unstable closed loop whose run overflows raises
    :class:`srcdob.errors.CheckFailed` (CLI exit 1); one that stays finite is returned as is.

    ``anti_windup`` (with ``impl.torque_limit``) and ``switches`` — ``(time in s, controller)``
    pairs, the gains of a controller of the same type taking over bumplessly at the first
    sample at or after that time — run :class:`srcdob.runtime.DriveController` on the ZOH
    plant (see :mod:`srcdob.runtime` for what they do); by default the controller's states
    see the unlimited command and its gains stay fixed. ``single_precision`` runs it in
    binary32 (numbers and arithmetic) like a ``float`` build of the generated C.
    """
    scenario.check_sample_time(impl.sample_time)
    name = label if label is not None else ctrl.name
    nonlinear = _is_nonlinear(impl)
    validate.boolean("anti_windup", anti_windup)
    validate.boolean("single_precision", single_precision)
    drive_path = anti_windup or bool(switches) or single_precision
    if step_by_step is False and (nonlinear or drive_path):
        raise InputError(
            "step_by_step",
            step_by_step,
            "saturation, quantisation, anti-windup, switches and single precision need steps",
        )
    if drive_path:
        at = _switch_samples(scenario, ctrl, switches)
        design: Design = ctrl
        plans: list[tuple[int, Design]] = list(at)
        real: Callable[[Any], Any] = float
        if single_precision:
            from srcdob.precision import single_precision as rounded

            def program(c: Controller) -> Design:
                return rounded(controller_program(ControllerParameters.of(c, impl)))

            design, real = program(ctrl), np.float32
            plans = [(k, program(c)) for k, c in at]
        drive = DriveController(design, impl, anti_windup=anti_windup, real=real)
        with np.errstate(over="ignore", invalid="ignore"):  # divergence is reported below
            X, applied = _drive_loop(
                zoh(plant_ss(plant), impl.sample_time),
                drive,
                delay=impl.delay_samples,
                scenario=scenario,
                switches=plans,
                q_M=_quantiser(impl.motor_encoder_counts),
                q_L=_quantiser(impl.load_encoder_counts),
            )
        _diverged(name, scenario, [X[:, i] for i in range(X.shape[1])] + [applied])
        return _result(
            scenario,
            name,
            theta_M=X[:, 0],
            theta_L=X[:, 2],
            omega_M=X[:, 1],
            omega_L=X[:, 3],
            T_M=applied,
        )
    if not (nonlinear or step_by_step):
        loop = closed_loop(ctrl, plant, impl)
        y = _linear_run(loop.system, scenario)
        return _outputs_result(scenario, name, y)
    plant_d = zoh(plant_ss(plant), impl.sample_time)
    controller_d = controller_ss(ctrl, impl)
    with np.errstate(over="ignore", invalid="ignore"):  # divergence is reported below
        X, _, applied = _step_loop(
            plant_d,
            controller_d,
            delay=impl.delay_samples,
            scenario=scenario,
            torque_limit=impl.torque_limit,
            q_M=_quantiser(impl.motor_encoder_counts),
            q_L=_quantiser(impl.load_encoder_counts),
        )
    _diverged(name, scenario, [X[:, i] for i in range(X.shape[1])] + [applied])
    return _result(
        scenario,
        name,
        theta_M=X[:, 0],
        theta_L=X[:, 2],
        omega_M=X[:, 1],
        omega_L=X[:, 3],
        T_M=applied,
    )


def simulate_continuous(
    ctrl: Controller, plant: TwoInertiaParams, scenario: Scenario, *, label: str | None = None
) -> SimulationResult:
    """The ideal continuous-time loop (true velocities and derivatives, no delay) on the
    scenario's grid, exogenous signals held between samples (exact ZOH of the closed loop)."""
    loop = closed_loop(ctrl, plant, None)
    system = zoh(loop.system, scenario.sample_time)
    y = _linear_run(system, scenario)
    name = label if label is not None else f"{ctrl.name} (continuous)"
    return _outputs_result(scenario, name, y)
