"""Design goals, as a servo engineer sets them: what each one measures, and its exact value.

A design is judged on the digital loop over the study's J_L range, worst case over the tuner's
plant samples, by four **soft goals** (physical quantities the design rule trades off) and
checked against **hard goals** (limits that must hold):

* ``load_step`` — RMS of the load angle ``θ_L`` over the horizon after a load-side step
  ``d_L`` of ``load_step_torque`` N·m (default ``n`` N·m: the paper's 120 N·m on the knee,
  1 N·m at the motor through the gear), in mrad;
* ``motor_step`` — the same after a motor-side step ``d_M`` of ``motor_step_torque`` N·m
  (default 1 N·m, Fig. 11), in mrad;
* ``tracking`` — RMS tracking error ``θ_L^ref − θ_L`` on the built-in knee cycle with the hip's
  reaction torque (Figs. 13, 14; :func:`srcdob.simulate.builtin_scenario`), in mrad;
* ``torque_noise`` — RMS torque the motor encoder's quantisation makes through the digital
  controller in closed loop: white noise of variance ``q²/12``, ``q = 2π/counts`` rad, on the
  sampled ``θ_M`` (and, when the study gives ``load_encoder_counts``, on ``θ_L``), in N·m.

Hard goals beside the margins and mode limits of :class:`srcdob.optimise.config.TuningSpec`:
``max_torque_noise`` (N·m RMS) and ``max_peak_torque`` (N·m, the largest ``|T_M|`` in the two
steps and the cycle, against the study's torque limit).

The values here are exact: the steps and the noise from the closed loop's state space
(simulated in blocks, :func:`srcdob.optimise.objective._step_energy`'s method), the cycle from
the same loop's impulse responses convolved with its reference and load torque (the numbers of
:func:`srcdob.simulate.simulate` on the linear loop, to rounding; tested); the tuner's NLP
uses smooth surrogates of the same quantities (:class:`srcdob.optimise.objective.LoopModel`)
and reports these.

>>> GOALS["load_step"].unit, GOALS["torque_noise"].unit
('mrad', 'N·m')
"""

from __future__ import annotations

import functools
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any

import numpy as np
from numpy.typing import NDArray

from srcdob._threads import single_blas_thread
from srcdob.arrays import FloatArray
from srcdob.controllers import Controller
from srcdob.params import Study, TwoInertiaParams

if TYPE_CHECKING:
    from srcdob.optimise.config import TuningSpec
    from srcdob.simulate import Scenario

__all__ = [
    "GOALS",
    "GOAL_COLUMNS",
    "HARD_GOALS",
    "SOFT_GOALS",
    "Goal",
    "GoalValues",
    "goal_values",
    "tracking_scenario",
]


@dataclass(frozen=True)
class Goal:
    """One goal: its key, a title a reader understands, the unit it is shown in and the factor
    from its SI value to that unit, and what it measures."""

    key: str
    title: str
    unit: str
    scale: float
    meaning: str

    @property
    def column(self) -> str:
        """The goal's column in CSV files: its key and its unit in ASCII (``load_step_mrad``)."""
        return f"{self.key}_{self.unit.replace('·', '')}"


SOFT_GOALS = ("load_step", "motor_step", "tracking", "torque_noise")
HARD_GOALS = ("max_torque_noise", "max_peak_torque")
GOALS: dict[str, Goal] = {
    "load_step": Goal(
        "load_step",
        "load-side step, RMS θ_L",
        "mrad",
        1e3,
        "RMS load-angle error over the horizon after a load-side torque step",
    ),
    "motor_step": Goal(
        "motor_step",
        "motor-side step, RMS θ_L",
        "mrad",
        1e3,
        "RMS load-angle error over the horizon after a motor-side torque step",
    ),
    "tracking": Goal(
        "tracking",
        "tracking, RMS error",
        "mrad",
        1e3,
        "RMS tracking error on the knee cycle with the hip's reaction torque",
    ),
    "torque_noise": Goal(
        "torque_noise",
        "torque noise, RMS",
        "N·m",
        1.0,
        "RMS torque from the encoders' quantisation through the controller",
    ),
    "peak_torque": Goal(
        "peak_torque",
        "peak torque",
        "N·m",
        1.0,
        "largest motor torque in the two steps and the cycle (no torque limit)",
    ),
}


# the goals' columns of the schedule's dense table (schedule.csv), in their shown units
GOAL_COLUMNS = tuple(GOALS[k].column for k in (*SOFT_GOALS, "peak_torque"))


@dataclass(frozen=True)
class GoalValues:
    """The goals' worst case over the plant samples, in SI units (rad, N·m), and the ``J_L``
    where each worst case occurs (``where``)."""

    load_step: float
    motor_step: float
    tracking: float
    torque_noise: float
    peak_torque: float
    where: Mapping[str, float] = field(default_factory=dict)

    def value(self, key: str) -> float:
        """The SI value of goal ``key``."""
        return float(getattr(self, key))

    def shown(self, key: str) -> float:
        """The value in the goal's unit (mrad, N·m)."""
        return self.value(key) * GOALS[key].scale

    def columns(self) -> dict[str, float]:
        """The values in their shown units keyed by :data:`GOAL_COLUMNS`."""
        return {GOALS[k].column: self.shown(k) for k in (*SOFT_GOALS, "peak_torque")}

    def as_dict(self) -> dict[str, Any]:
        """Values in their shown units, keyed ``<goal>`` and ``<goal>_J_L``."""
        out: dict[str, Any] = {}
        for key in (*SOFT_GOALS, "peak_torque"):
            out[key] = self.shown(key)
            out[f"{key}_J_L"] = self.where.get(key, math.nan)
        return out


@functools.lru_cache(maxsize=8)
def tracking_scenario(sample_time: float) -> Scenario:
    """The cycle of the tracking goal (:func:`srcdob.simulate.builtin_scenario`)."""
    from srcdob.simulate import builtin_scenario

    return builtin_scenario("tracking", sample_time)


_BLOCK = 200  # samples per block of :func:`_block_outputs`


def _powers(A: FloatArray) -> tuple[FloatArray, FloatArray]:
    """``A⁰ … A^(B−1)`` (each the previous times ``A``) and ``A^B``, ``B`` the block: what
    :func:`_block_outputs` needs of ``A`` whatever ``B`` and ``C`` (one loop's simulations
    share them)."""
    n = A.shape[0]
    P = np.empty((_BLOCK, n, n))
    power = np.eye(n)
    for i in range(_BLOCK):
        P[i] = power
        power = power @ A
    return P, np.linalg.matrix_power(A, _BLOCK)


def _block_outputs(
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    N: int,
    powers: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """The outputs ``y[k] = C x[k]`` for ``k < N`` of ``x[k+1] = A x[k] + B``, ``x[0] = 0``
    (a unit step on each column of ``B``: shape ``(N, outputs, columns)``), simulated in blocks
    (``y[k0+m] = C A^m x[k0] + Σ_{i<m} C A^i B``) for speed and accuracy on stiff loops;
    ``powers``: :func:`_powers` of ``A``, when the caller has them."""
    block = _BLOCK
    n = A.shape[0]
    P, AM = powers if powers is not None else _powers(A)
    CA = np.empty((block, C.shape[0], n))
    row = np.array(C, dtype=float)
    for i in range(block):
        CA[i] = row
        row = row @ A
    partial = np.concatenate(
        [np.zeros((1, C.shape[0], B.shape[1])), np.cumsum(CA @ B, axis=0)[:-1]]
    )
    # Σ_{i<block} A^i B summed in order from 0 (a running sum, as a loop adding each term)
    SB = np.cumsum(np.concatenate([np.zeros((1, n, B.shape[1])), P @ B]), axis=0)[-1]
    x = np.zeros((n, B.shape[1]))
    out = np.empty((N, C.shape[0], B.shape[1]))
    done = 0
    while done < N:
        take = min(block, N - done)
        out[done : done + take] = CA[:take] @ x + partial[:take]
        x = AM @ x + SB
        done += take
    return out


def _impulse_energy(
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    D: FloatArray,
    N: int,
    *,
    powers: tuple[FloatArray, FloatArray] | None = None,
) -> float:
    """``Σ_k h[k]²`` of the impulse response ``h[0] = D``, ``h[k] = C A^(k−1) B`` (``k < N``):
    the squared H2 norm of a stable SISO discrete system, from its step response's increments
    (the impulse response of the step simulation of :func:`_block_outputs`)."""
    step = _block_outputs(A, B, C, N, powers)[:, 0, 0]
    h = np.diff(np.concatenate([[0.0], step]))  # C A^(k-1) B for k >= 1 shifted to h[k-1]
    return float(D[0, 0] ** 2 + np.sum(h[1:] ** 2))


@dataclass(frozen=True, eq=False)
class _Inputs:
    """Input sequences (rows: samples) with the real FFT of their nonzero columns, for
    :func:`_forced_outputs` (computed once per cycle)."""

    U: FloatArray
    used: tuple[int, ...]
    n: int
    spectrum: NDArray[np.complex128]

    @classmethod
    def of(cls, U: FloatArray) -> _Inputs:
        from scipy import fft

        used = tuple(j for j in range(U.shape[1]) if np.any(U[:, j]))
        n = fft.next_fast_len(2 * U.shape[0] - 1, real=True)
        return cls(U, used, n, fft.rfft(U[:, list(used)], n, axis=0))


@functools.lru_cache(maxsize=8)
def _cycle_inputs(sample_time: float) -> _Inputs:
    """The tracking cycle's ``r``, ``d_M``, ``d_L`` and their spectra."""
    scenario = tracking_scenario(sample_time)
    return _Inputs.of(np.column_stack([scenario.r, scenario.d_M, scenario.d_L]))


def _forced_outputs(
    A: FloatArray,
    B: FloatArray,
    C: FloatArray,
    D: FloatArray,
    inputs: _Inputs,
    *,
    powers: tuple[FloatArray, FloatArray] | None = None,
) -> FloatArray:
    """The outputs ``y[k] = C x[k] + D u[k]`` (``k < N``, rows of ``inputs.U``) of
    ``x[k+1] = A x[k] + B u[k]`` from ``x[0] = 0``: the impulse responses ``C A^(k−1) B`` (the
    increments of :func:`_block_outputs`' step responses) convolved with the inputs (real FFTs),
    plus the feedthrough; the same numbers as stepping the loop sample by sample, to rounding,
    at a fraction of the cost on a long cycle."""
    from scipy import fft

    U = inputs.U
    N = U.shape[0]
    y = U @ D.T
    if inputs.used:
        steps = _block_outputs(A, B[:, list(inputs.used)], C, N, powers)
        g = np.diff(steps, axis=0, prepend=0.0)  # g[0] = 0, g[k] = C A^(k-1) B
        G = fft.rfft(g, inputs.n, axis=0)  # (frequencies, outputs, inputs)
        product = np.einsum("fok,fk->fo", G, inputs.spectrum)
        y = y + fft.irfft(product, inputs.n, axis=0)[:N]
    return np.asarray(y, dtype=float)


@single_blas_thread
def goal_values(
    ctrl: Controller,
    study: Study,
    spec: TuningSpec,
    plants: Sequence[TwoInertiaParams],
    *,
    tracking: bool = True,
) -> GoalValues:
    """The goals of ``ctrl`` on the study's digital loop, worst case over ``plants`` (an
    unstable loop gives ``inf``). ``tracking=False`` skips the cycle's simulation (its value
    is then nan; the tuner's inner checks do not need it)."""
    from srcdob.digital import controller_ss
    from srcdob.loops import interconnect
    from srcdob.optimise.objective import sampled_plant

    impl = study.implementation
    Ts = impl.sample_time
    N = max(round(spec.horizon / Ts), 2)
    counts_M = spec.encoder_counts
    counts_L = impl.load_encoder_counts
    q_M = 2 * math.pi / counts_M
    q_L = 2 * math.pi / counts_L if counts_L else 0.0
    ctrl_ss = controller_ss(ctrl, impl, extra_outputs=True)
    worst: dict[str, float] = dict.fromkeys((*SOFT_GOALS, "peak_torque"), -math.inf)
    where: dict[str, float] = {}

    def keep(key: str, value: float, J_L: float) -> None:
        if value > worst[key] or (math.isnan(value) and not math.isnan(worst[key])):
            worst[key], where[key] = value, J_L

    for p in plants:
        sys = interconnect(sampled_plant(p, impl), ctrl_ss, p, impl.delay_samples, True, noise=True)
        if not sys.is_stable():
            for key in worst:
                keep(key, math.inf, p.J_L)
            continue
        rows = [sys.outputs.index("theta_L"), sys.outputs.index("T_M")]
        cols = [sys.inputs.index("d_L"), sys.inputs.index("d_M")]
        powers = _powers(sys.A)  # shared by the loop's four simulations below
        y = _block_outputs(sys.A, sys.B[:, cols], sys.C[rows], N, powers)
        heights = (spec.load_step_height(study.plant.n), spec.motor_step_torque)
        rms = [
            height * math.sqrt(float(np.mean(y[:, 0, j] ** 2))) for j, height in enumerate(heights)
        ]
        peak = max(height * float(np.max(np.abs(y[:, 1, j]))) for j, height in enumerate(heights))
        keep("load_step", rms[0], p.J_L)
        keep("motor_step", rms[1], p.J_L)
        noise = 0.0
        T = sys.outputs.index("T_M")
        for name, q in (("n_M", q_M), ("n_L", q_L)):
            if q > 0:
                col = sys.inputs.index(name)
                energy = _impulse_energy(
                    sys.A, sys.B[:, [col]], sys.C[[T]], sys.D[[T]][:, [col]], N, powers=powers
                )
                noise += q**2 / 12 * energy
        keep("torque_noise", math.sqrt(noise), p.J_L)
        if tracking:  # the cycle: r and d_L (d_M is zero) into e_L and T_M
            order = [sys.inputs.index(name) for name in ("r", "d_M", "d_L")]
            picked = [sys.outputs.index("e_L"), T]
            B, D = sys.B[:, order], sys.D[picked][:, order]
            y = _forced_outputs(sys.A, B, sys.C[picked], D, _cycle_inputs(Ts), powers=powers)
            keep("tracking", math.sqrt(float(np.mean(y[:, 0] ** 2))), p.J_L)
            peak = max(peak, float(np.max(np.abs(y[:, 1]))))
        else:
            keep("tracking", math.nan, p.J_L)
        keep("peak_torque", peak, p.J_L)
    return GoalValues(**{k: float(v) for k, v in worst.items()}, where=where)
