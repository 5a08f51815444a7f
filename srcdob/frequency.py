"""The controller in the frequency domain: one model of its blocks, numpy or casadi.

Built from the same block description as :func:`srcdob.digital.controller_ss` and
:func:`srcdob.digital.difference_equations`, with the numbers of
:class:`srcdob.digital.ControllerParameters`.  Digital (``sample_time`` given), in the
variable ``x = z⁻¹ = e^{−jωT_s}``:

* velocity estimate by backward difference ``ω̂ = (1 − z⁻¹)/T_s · θ``;
* forward-Euler integrator ``I = T_s z⁻¹/(1 − z⁻¹) · e``;
* ``C_FB = k_p + k_i I + k_d (1 − z⁻¹)/T_s`` on ``e_SRC = α e_M + γ e_L + (β e_M + δ e_L) I``
  (eq. (12)) or ``e_M`` (PID types), with ``r = 0``: ``e_M = −θ_M``, ``e_L = −θ_L``;
* the momentum ``p = (α ω̂ + β) θ_M + (γ ω̂ + δ) θ_L`` (eq. (14)) or ``J_t ω̂ θ_M`` (DOB);
* ``Q = (1 − a) z⁻¹/(1 − a z⁻¹)``, ``a = exp(−ω_Q T_s)`` (eq. (21) for a held input);
* the velocity-form observer ``T = T_fb + Q(T + w p) − w p``, i.e. ``T = T_fb/(1 − Q) − w p``
  (eq. (16)), ``w`` the observer gain;
* the computation delay ``z^{−d}``.

Ideal (``sample_time`` ``None``), in ``x = s = jω``: ``ω = s θ``, ``I = 1/s``,
``Q = ω_Q/(s + ω_Q)``, ``w = ω_Q``, no delay.

The arithmetic is written once and runs on numpy complex arrays and on :class:`CasadiComplex`
pairs of casadi expressions (the tuner's NLP differentiates it in ``ω_C`` and ``ω_Q``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from srcdob.digital import ControllerParameters

__all__ = [
    "CasadiComplex",
    "ControllerBlocks",
    "controller_blocks",
    "controller_response",
    "frequency_variable",
    "reference_response",
]


class CasadiComplex:
    """A complex number as a pair of casadi (or numpy) real expressions ``re + j·im``."""

    __slots__ = ("im", "re")

    def __init__(self, re: Any, im: Any = 0.0) -> None:
        self.re, self.im = re, im

    @staticmethod
    def _of(x: Any) -> CasadiComplex:
        return x if isinstance(x, CasadiComplex) else CasadiComplex(x, 0.0)

    def __add__(self, other: Any) -> CasadiComplex:
        o = self._of(other)
        return CasadiComplex(self.re + o.re, self.im + o.im)

    __radd__ = __add__

    def __neg__(self) -> CasadiComplex:
        return CasadiComplex(-self.re, -self.im)

    def __sub__(self, other: Any) -> CasadiComplex:
        return self + (-self._of(other))

    def __rsub__(self, other: Any) -> CasadiComplex:
        return self._of(other) - self

    def __mul__(self, other: Any) -> CasadiComplex:
        o = self._of(other)
        return CasadiComplex(self.re * o.re - self.im * o.im, self.re * o.im + self.im * o.re)

    __rmul__ = __mul__

    def __truediv__(self, other: Any) -> CasadiComplex:
        o = self._of(other)
        mag = o.re * o.re + o.im * o.im
        return CasadiComplex(
            (self.re * o.re + self.im * o.im) / mag, (self.im * o.re - self.re * o.im) / mag
        )

    def __rtruediv__(self, other: Any) -> CasadiComplex:
        return self._of(other) / self

    def __pow__(self, k: int) -> CasadiComplex:
        """Integer power ``k >= 0`` by repeated multiplication."""
        out = CasadiComplex(1.0, 0.0)
        for _ in range(k):
            out = out * self
        return out

    def abs2(self) -> Any:
        return self.re * self.re + self.im * self.im


Complex = NDArray[np.complex128] | CasadiComplex
"""The frequency variable and the responses: a numpy complex array or casadi pairs."""


def frequency_variable(omega: ArrayLike, sample_time: float | None, casadi: bool = False) -> Any:
    """``x`` of the model at the angular frequencies ``omega``: ``z⁻¹ = e^{−jωT_s}`` (digital)
    or ``s = jω`` (``sample_time`` ``None``); a :class:`CasadiComplex` of ``casadi.DM`` with
    ``casadi=True``."""
    w = np.asarray(omega, dtype=float)
    if sample_time is None:
        re, im = np.zeros_like(w), w
    else:
        re, im = np.cos(w * sample_time), -np.sin(w * sample_time)
    if casadi:
        import casadi as ca

        return CasadiComplex(ca.DM(re), ca.DM(im))
    return np.asarray(re + 1j * im)


@dataclass(frozen=True)
class ControllerBlocks:
    """The blocks of the controller at the frequency variable ``x`` (module docstring).

    ``velocity``: ``ω̂/θ``; ``integrator``: ``I/e``; ``feedback``: ``C_FB``; ``error_M``,
    ``error_L``: ``e_SRC`` per ``θ_M``, ``θ_L`` (``r = 0``); ``momentum_M``, ``momentum_L``: ``p``
    per ``θ_M``, ``θ_L``; ``Q`` (``None`` without an observer); ``delay``: ``z^{−d}``
    (1 for the ideal loop).  ``torque_M``, ``torque_L``: the torque ``T_M`` the controller
    computes per sampled ``θ_M``, ``θ_L``, before the delay.
    """

    velocity: Any
    integrator: Any
    feedback: Any
    error_M: Any
    error_L: Any
    momentum_M: Any
    momentum_L: Any
    Q: Any
    delay: Any
    torque_M: Any
    torque_L: Any


def controller_blocks(par: ControllerParameters, x: Any) -> ControllerBlocks:
    """The blocks of :class:`ControllerBlocks` at ``x`` (:func:`frequency_variable`)."""
    Ts = par.sample_time
    if Ts is not None:
        D = (1 - x) / Ts  # backward difference ω̂[k] = (θ[k] − θ[k−1]) / T_s
        Iop = Ts * x / (1 - x)  # forward Euler I[k+1] = I[k] + T_s e[k]
    else:
        D, Iop = x, 1 / x
    C_FB = par.kp + par.ki * Iop + par.kd * D
    if par.src:  # eq. (11), (12), (14)
        e_M, e_L = -(par.alpha + par.beta * Iop), -(par.gamma + par.delta * Iop)
        p_M, p_L = par.alpha * D + par.beta, par.gamma * D + par.delta
    else:  # PID on e_M = n r − θ_M; DOB momentum J_t ω̂_M
        e_M, e_L = -1.0 + 0 * x, 0 * x
        p_M, p_L = par.J * D, 0 * x
    Q = None
    if par.omega_Q is not None:
        omega_Q, a, w = par.observer_numbers()
        # digital: z[k+1] = a z[k] + (1 − a) v[k]; ideal (a is None): ω_Q/(s + ω_Q)
        Q = (1 - a) * x / (1 - a * x) if a is not None else omega_Q / (x + omega_Q)
        # T = T_fb + Q(T + w p) − w p  ⇒  T = T_fb/(1 − Q) − w p   (eq. (16))
        T_M = C_FB * e_M / (1 - Q) - w * p_M
        T_L = C_FB * e_L / (1 - Q) - w * p_L
    else:
        T_M, T_L = C_FB * e_M, C_FB * e_L
    delay = 1.0 if Ts is None else x**par.delay_samples
    return ControllerBlocks(D, Iop, C_FB, e_M, e_L, p_M, p_L, Q, delay, T_M, T_L)


def controller_response(par: ControllerParameters, x: Any) -> tuple[Any, Any]:
    """``(K_M, K_L)``: the torque applied to the plant per ``θ_M`` and ``θ_L`` (``r = 0``),
    the computation delay included (sampled angles for the digital controller; the ideal one
    sees the true angles and velocities, ``ω = s θ``)."""
    b = controller_blocks(par, x)
    if par.sample_time is None:
        return b.torque_M, b.torque_L
    return b.torque_M * b.delay, b.torque_L * b.delay


def reference_response(par: ControllerParameters, x: Any) -> Any:
    """The torque applied to the plant per reference ``r`` (the load angle's; the motor's is
    ``n r``), the computation delay included: ``r`` enters the errors only, ``e_M = n r − θ_M``
    and ``e_L = r − θ_L``, so through ``C_FB`` (and the observer's ``1/(1 − Q)``) but never the
    momentum. Digital loops only (the ideal one also needs ``ṙ``)."""
    b = controller_blocks(par, x)
    per_r = -(par.n * b.error_M + b.error_L)
    torque = b.feedback * per_r
    if b.Q is not None:
        torque = torque / (1 - b.Q)
    return torque * b.delay
