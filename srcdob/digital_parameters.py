"""The numbers of the controller's blocks, computed in one place: :class:`ControllerParameters`.

``α…δ`` (eq. (11)), ``J``, ``k_p, k_i, k_d``, ``ω_Q``, the Q pole ``a`` (:func:`q_pole`) and the
observer gain ``w``, from a controller and an implementation (``None``: the ideal loop). The
block description (:mod:`srcdob.digital_program`), its time-domain views
(:mod:`srcdob.digital`, :mod:`srcdob.runtime`) and the frequency-domain view of
:mod:`srcdob.frequency` all read them from here.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace
from typing import Any

from srcdob.controllers import Controller
from srcdob.errors import InputError
from srcdob.params import Implementation

__all__ = ["ControllerParameters", "Scalar", "q_pole"]

Scalar = Any
"""A block parameter: a float, or a casadi expression (casadi ships no type information)."""


def _is_number(x: object) -> bool:
    return isinstance(x, int | float)


def q_pole(omega_Q: Scalar, sample_time: float) -> Scalar:
    """``a = exp(−ω_Q T_s)``: the pole of the Q filter of eq. (21) discretised exactly for a
    held input, ``z[k+1] = a z[k] + (1 − a) v[k]``.  The one place this number is computed;
    ``omega_Q`` may be a casadi expression (the tuner differentiates through it)."""
    x = -omega_Q * sample_time
    if _is_number(x):
        return math.exp(x)
    import casadi

    return casadi.exp(x)


def _observer_gain(omega_Q: Scalar, impl: Implementation) -> Scalar:
    """``w`` of the velocity-form observer: :meth:`Implementation.observer_gain` for numbers,
    the same formula in casadi for an expression."""
    if _is_number(omega_Q):
        return impl.observer_gain(float(omega_Q))
    if impl.observer == "matched":
        import casadi

        return -casadi.expm1(-omega_Q * impl.sample_time) / impl.sample_time
    return omega_Q


@dataclass(frozen=True)
class ControllerParameters:
    """The numbers of the controller's blocks (those :func:`difference_equations` lists),
    computed once from a controller and an implementation.

    ``src``: the SRC error and momentum (eqs. (12), (14)) with ``alpha``, ``beta``, ``gamma``,
    ``delta`` (eq. (11)); otherwise the PID types' ``e_M`` and, with an observer, the DOB
    momentum ``J ω̂_M``.  ``J``: the inertia the PID is placed for (1 for SRC, ``J_t`` for the
    PID types, which is also the DOB's).  ``kp``, ``ki``, ``kd``: ``C_FB``.  ``omega_Q``,
    ``a`` (:func:`q_pole`) and ``w`` (the observer gain of ``impl.observer``): ``None``
    without an observer; the ideal loop (``sample_time`` ``None``) has ``a = None`` and
    ``w = ω_Q``.  ``delay_samples``: 0 for the ideal loop.

    Built by :meth:`of`; :meth:`retuned` replaces ``ω_C`` and ``ω_Q`` by other values or casadi
    expressions (gains from the symbolic placement of section IV), as the tuner needs.
    """

    name: str
    n: float
    src: bool
    alpha: float
    beta: float
    gamma: float
    delta: float
    J: float
    omega_C: Scalar
    kp: Scalar
    ki: Scalar
    kd: Scalar
    omega_Q: Scalar | None
    a: Scalar | None
    w: Scalar | None
    sample_time: float | None
    delay_samples: int
    observer: str | None

    @classmethod
    def of(cls, ctrl: Controller, impl: Implementation | None) -> ControllerParameters:
        """The parameters of ``ctrl`` as implemented by ``impl`` (``None``: the ideal loop)."""
        src = ctrl.alpha is not None
        omega_Q = None if ctrl.omega_Q is None else float(ctrl.omega_Q)
        return cls(
            name=ctrl.name,
            n=ctrl.nominal.n,
            src=src,
            alpha=float(ctrl.alpha or 0.0),
            beta=float(ctrl.beta or 0.0),
            gamma=float(ctrl.gamma or 0.0),
            delta=float(ctrl.delta or 0.0),
            J=ctrl.placement_inertia,
            omega_C=ctrl.omega_C,
            kp=ctrl.kp,
            ki=ctrl.ki,
            kd=ctrl.kd,
            omega_Q=omega_Q,
            a=None if omega_Q is None or impl is None else q_pole(omega_Q, impl.sample_time),
            w=None
            if omega_Q is None
            else (impl.observer_gain(omega_Q) if impl is not None else omega_Q),
            sample_time=None if impl is None else impl.sample_time,
            delay_samples=0 if impl is None else impl.delay_samples,
            observer=None if impl is None else impl.observer,
        )

    @property
    def digital(self) -> bool:
        return self.sample_time is not None

    def observer_numbers(self) -> tuple[Scalar, Scalar, Scalar]:
        """``(ω_Q, a, w)`` of the observer (``a`` is ``None`` for the ideal loop)."""
        if self.omega_Q is None or self.w is None:
            raise InputError("controller", self.name, "has no observer")
        return self.omega_Q, self.a, self.w

    @property
    def implementation(self) -> Implementation | None:
        if self.sample_time is None:
            return None
        return Implementation(
            sample_time=self.sample_time,
            delay_samples=self.delay_samples,
            observer=self.observer or "velocity",
        )

    def retuned(self, omega_C: Scalar, omega_Q: Scalar | None = None) -> ControllerParameters:
        """The same controller with ``ω_C`` (and ``ω_Q``) replaced by numbers or casadi
        expressions: ``k_p, k_i, k_d`` from :func:`srcdob.symbolic.placement.\
pid_multiple_root_gains` (sympy → casadi), ``a`` and ``w`` recomputed."""
        from srcdob.symbolic.compile import to_casadi
        from srcdob.symbolic.placement import pid_multiple_root_gains, placement_symbols

        _, sym_C, sym_J = placement_symbols()
        gains = pid_multiple_root_gains()
        values = {sym_C: omega_C, sym_J: self.J}
        kp, ki, kd = (to_casadi(gains[k], values) for k in ("kp", "ki", "kd"))
        if (omega_Q is None) != (self.omega_Q is None):
            raise InputError("omega_Q", omega_Q, f"{self.name} needs it exactly with an observer")
        impl = self.implementation
        a = w = None
        if omega_Q is not None:
            a = None if impl is None else q_pole(omega_Q, impl.sample_time)
            w = omega_Q if impl is None else _observer_gain(omega_Q, impl)
        return replace(self, omega_C=omega_C, kp=kp, ki=ki, kd=kd, omega_Q=omega_Q, a=a, w=w)
