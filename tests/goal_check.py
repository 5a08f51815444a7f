"""Test helper: the design goals of a controller re-computed by independent code.

Independent of :mod:`srcdob.optimise.goals` (the closed loop's state space, simulated in blocks)
and of :mod:`srcdob.loops`: the two-inertia plant is written here from its equations of motion,

    J_M θ̈_M = T_M − d_M − B_M θ̇_M − K (θ_M − n θ_L)
    J_L θ̈_L = n K (θ_M − n θ_L) − B_L θ̇_L − d_L,

held over each sample (zero-order hold by ``scipy.linalg.expm`` of the augmented matrix), and the
controller is the drive's own step function (:class:`srcdob.runtime.DriveController`, the
Python twin of the C library, stepped sample by sample on the sampled angles and the
reference), its torque applied ``delay_samples`` later. From that loop:

* the RMS load angle after a load-side and after a motor-side torque step (from ``t = 0``, over
  ``horizon``), and the largest motor torque in them;
* the RMS torque the motor encoder's quantisation makes: the closed-loop response of ``T_M`` to a
  one-sample impulse on the measured ``θ_M`` (the noise enters the measurement, not the plant),
  ``q/√12 · ‖h‖₂`` with ``q = 2π/counts`` (white noise of variance ``q²/12`` per sample);
* the RMS tracking error ``θ_L^ref − θ_L`` on a scenario's reference and load torque;

and the margins from a frequency response of the loop by transfer functions in high precision
(:mod:`tf_precision`, which shares no matrix with the state-space loop): ``|S| = |z^d d_K D /
char|`` on a dense grid, the closed-loop roots for stability, decay rate and damping.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import scipy.linalg
from mpmath import mp
from tf_precision import controller_tf, plant_tf, polyval, tf_loop

from srcdob.controllers import Controller
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.runtime import DriveController

__all__ = ["LoopGoals", "loop_goals", "loop_margins", "simulate_loop"]


def _zoh(p: TwoInertiaParams, Ts: float) -> tuple[np.ndarray, np.ndarray]:
    """Φ, Γ of the plant (states θ_M, θ̇_M, θ_L, θ̇_L; inputs T_M, d_M, d_L)."""
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-p.K / p.J_M, -p.B_M / p.J_M, p.n * p.K / p.J_M, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [p.n * p.K / p.J_L, 0.0, -(p.n**2) * p.K / p.J_L, -p.B_L / p.J_L],
        ]
    )
    B = np.array(
        [[0.0, 0.0, 0.0], [1 / p.J_M, -1 / p.J_M, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, -1 / p.J_L]]
    )
    M = np.zeros((7, 7))
    M[:4, :4], M[:4, 4:] = A * Ts, B * Ts
    E = scipy.linalg.expm(M)
    return E[:4, :4], E[:4, 4:]


def simulate_loop(
    ctrl: Controller,
    p: TwoInertiaParams,
    impl: Implementation,
    *,
    r: Sequence[float] | np.ndarray,
    d_M: Sequence[float] | np.ndarray,
    d_L: Sequence[float] | np.ndarray,
    noise_M: Sequence[float] | np.ndarray | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """The sampled load angle θ_L[k] and the commanded torque T_M[k] of the loop, from rest,
    for the given per-sample reference, disturbances and measurement noise on θ_M."""
    Phi, Gamma = _zoh(p, impl.sample_time)
    drive = DriveController(ctrl, impl, torque_limit=None)
    N = len(r)
    x = np.zeros(4)
    pending = [0.0] * impl.delay_samples
    theta_L = np.empty(N)
    torque = np.empty(N)
    for k in range(N):
        theta_L[k] = x[2]
        measured = x[0] + (0.0 if noise_M is None else float(noise_M[k]))
        torque[k] = float(drive.step(float(r[k]), measured, float(x[2])))
        pending.append(torque[k])
        applied = pending.pop(0)
        x = Phi @ x + Gamma @ np.array([applied, float(d_M[k]), float(d_L[k])])
    return theta_L, torque


@dataclass(frozen=True)
class LoopGoals:
    """The goals at one plant, SI units (rad, N·m)."""

    load_step: float
    motor_step: float
    torque_noise: float
    peak_torque: float


def loop_goals(
    ctrl: Controller,
    p: TwoInertiaParams,
    impl: Implementation,
    *,
    horizon: float,
    load_torque: float,
    motor_torque: float,
    counts: int,
) -> LoopGoals:
    """Both steps, their peak torque and the encoder's torque noise at plant ``p``."""
    N = max(round(horizon / impl.sample_time), 2)
    zero, one = np.zeros(N), np.ones(N)
    load, t_load = simulate_loop(ctrl, p, impl, r=zero, d_M=zero, d_L=load_torque * one)
    motor, t_motor = simulate_loop(ctrl, p, impl, r=zero, d_M=motor_torque * one, d_L=zero)
    impulse = np.zeros(N)
    impulse[0] = 1.0
    _, h = simulate_loop(ctrl, p, impl, r=zero, d_M=zero, d_L=zero, noise_M=impulse)
    q = 2 * math.pi / counts
    return LoopGoals(
        load_step=math.sqrt(float(np.mean(load**2))),
        motor_step=math.sqrt(float(np.mean(motor**2))),
        torque_noise=q / math.sqrt(12) * float(np.linalg.norm(h)),
        peak_torque=max(float(np.max(np.abs(t_load))), float(np.max(np.abs(t_motor)))),
    )


@dataclass(frozen=True)
class LoopMargins:
    """Ms on a dense grid (a lower bound of the true peak), and the closed-loop roots' verdict."""

    Ms: float
    stable: bool
    decay_rate: float
    damping: float


def loop_margins(
    ctrl: Controller, p: TwoInertiaParams, impl: Implementation, points: int = 1500
) -> LoopMargins:
    """The loop by transfer functions in high precision (``tf_precision``): ``|S|`` on
    ``points`` log-spaced frequencies up to Nyquist and the roots of the characteristic
    polynomial (decay rate ``−ln|z|/T_s``, damping of ``s = ln z / T_s``)."""
    Ts = impl.sample_time
    loop = tf_loop(ctrl, p, impl)
    with mp.workdps(30):
        *_, D = plant_tf(p, Ts)
        *_, d_K = controller_tf(ctrl, impl)
        peak = 0.0
        for w in np.geomspace(1e-2, math.pi / Ts * (1 - 1e-9), points):
            z = mp.exp(1j * mp.mpf(float(w)) * Ts)
            open_den = z**impl.delay_samples * polyval(d_K, z) * polyval(D, z)
            S = open_den / polyval(loop.char, z)
            peak = max(peak, float(abs(S)))
    decay, damping = math.inf, 1.0
    for root in loop.roots_complex():
        if abs(root) < 1e-12:
            continue  # a pure delay: no mode
        s = complex(np.log(root)) / Ts
        decay = min(decay, -s.real)
        if abs(s) > 0:
            damping = min(damping, -s.real / abs(s))
    return LoopMargins(peak, loop.is_stable, decay, damping)
