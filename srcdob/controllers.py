"""Controllers of the paper: SRC, SRC + SRCDOB, PID + DOB and PID, built from nominal parameters.

Each controller is a frozen dataclass holding the nominal plant and its tunables; every gain is a
derived property:

* SRC parameters (eq. (11)): ``α = J_Mn``, ``β = B_Mn``, ``γ = J_Ln/n``, ``δ = B_Ln/n``; with
  ``b_mn_zero`` (section III-C, the default) the design takes ``B_Mn = 0``, i.e. ``β = 0``, in the
  SRC error (eq. (12)) and in the SRCDOB momentum (eq. (14)).
* ``C_FB`` (section IV): PID ``k_p + k_i/s + k_d s`` placing three roots at ``−ω_C`` for
  ``1/(J s²)``, with ``J = 1`` for SRC (``P_SRCn = 1/s²``, eq. (10)) and
  ``J = J_Mn + J_Ln/n²`` for PID (+ DOB). The formulas come from
  :func:`srcdob.symbolic.placement.pid_multiple_root_gains`.
* Observer cut-off ``ω_Q`` of ``Q = ω_Q/(s + ω_Q)`` (eq. (21)).

For the PID types ``alpha``, ``beta``, ``gamma``, ``delta`` are ``None`` (there is no SRC error)
and so is ``omega_Q`` when there is no observer.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import ClassVar

from srcdob import validate
from srcdob.errors import InputError
from srcdob.params import TwoInertiaParams

__all__ = [
    "CONTROLLER_NAMES",
    "PID",
    "PIDDOB",
    "SRC",
    "SRCDOB",
    "Controller",
    "controller_gains",
    "make_controller",
    "paper_controllers",
    "pid_gains",
]

CONTROLLER_NAMES = ("src", "src+srcdob", "pid+dob", "pid")


@cache
def _gain_functions() -> dict[str, Callable[[float, float], float]]:
    """The symbolic multiple-root gains compiled once to plain functions of (ω_C, J)."""
    import sympy as sp

    from srcdob.symbolic.placement import pid_multiple_root_gains, placement_symbols

    _, omega_C, J = placement_symbols()
    return {
        name: sp.lambdify((omega_C, J), expr, modules="math")
        for name, expr in pid_multiple_root_gains().items()
    }


def pid_gains(omega_C: float, J: float) -> tuple[float, float, float]:
    """``(k_p, k_i, k_d)`` placing the three roots of ``1/(J s²)`` with a PID at ``−ω_C``."""
    f = _gain_functions()
    return float(f["kp"](omega_C, J)), float(f["ki"](omega_C, J)), float(f["kd"](omega_C, J))


def _validate(ctrl: object, *positive: str) -> None:
    nominal = getattr(ctrl, "nominal", None)
    if not isinstance(nominal, TwoInertiaParams):
        raise InputError("nominal", nominal, "must be TwoInertiaParams")
    for name in positive:
        value = validate.positive(name, getattr(ctrl, name), reason="must be > 0 and finite")
        object.__setattr__(ctrl, name, value)
    validate.boolean("b_mn_zero", getattr(ctrl, "b_mn_zero", True))


class _Feedback:
    """``C_FB``: the PID gains placed at the multiple root ``−ω_C`` (section IV)."""

    nominal: TwoInertiaParams
    omega_C: float
    uses_src: ClassVar[bool] = False

    @property
    def placement_inertia(self) -> float:
        """``J`` of the plant ``1/(J s²)`` the PID is placed for (1 for SRC, J_t for PID)."""
        return 1.0 if self.uses_src else self.nominal.rigid_inertia

    @property
    def kp(self) -> float:
        return pid_gains(self.omega_C, self.placement_inertia)[0]

    @property
    def ki(self) -> float:
        return pid_gains(self.omega_C, self.placement_inertia)[1]

    @property
    def kd(self) -> float:
        return pid_gains(self.omega_C, self.placement_inertia)[2]


class _SRCTerms(_Feedback):
    """The SRC parameters of eq. (11)."""

    b_mn_zero: bool
    uses_src: ClassVar[bool] = True

    @property
    def alpha(self) -> float:
        """``α = J_Mn`` (eq. (11))."""
        return self.nominal.J_M

    @property
    def beta(self) -> float:
        """``β = B_Mn`` (eq. (11)), or 0 in the B_Mn = 0 design of section III-C."""
        return 0.0 if self.b_mn_zero else self.nominal.B_M

    @property
    def gamma(self) -> float:
        """``γ = J_Ln / n`` (eq. (11))."""
        return self.nominal.J_L / self.nominal.n

    @property
    def delta(self) -> float:
        """``δ = B_Ln / n`` (eq. (11))."""
        return self.nominal.B_L / self.nominal.n


class _NoSRC(_Feedback):
    alpha: ClassVar[None] = None
    beta: ClassVar[None] = None
    gamma: ClassVar[None] = None
    delta: ClassVar[None] = None


@dataclass(frozen=True)
class SRC(_SRCTerms):
    """Self Resonance Cancellation control (Fig. 5): ``T_M = C_FB e_SRC`` (eq. (12))."""

    nominal: TwoInertiaParams
    omega_C: float
    b_mn_zero: bool = True

    name: ClassVar[str] = "src"
    omega_Q: ClassVar[None] = None

    def __post_init__(self) -> None:
        _validate(self, "omega_C")


@dataclass(frozen=True)
class SRCDOB(_SRCTerms):
    """SRC with the SRCDOB (Fig. 7): ``T_M = C_FB e_SRC + d̂_SRC`` (eqs. (12), (14), (16)),
    ``Q = ω_Q/(s + ω_Q)`` (eq. (21))."""

    nominal: TwoInertiaParams
    omega_C: float
    omega_Q: float
    b_mn_zero: bool = True

    name: ClassVar[str] = "src+srcdob"

    def __post_init__(self) -> None:
        _validate(self, "omega_C", "omega_Q")


@dataclass(frozen=True)
class PIDDOB(_NoSRC):
    """PID on ``e_M = n r − θ_M`` + conventional motor-side DOB (momentum ``p = J_t ω_M``,
    ``J_t = J_Mn + J_Ln/n²``), ``Q = ω_Q/(s + ω_Q)`` (eq. (21))."""

    nominal: TwoInertiaParams
    omega_C: float
    omega_Q: float

    name: ClassVar[str] = "pid+dob"

    def __post_init__(self) -> None:
        _validate(self, "omega_C", "omega_Q")


@dataclass(frozen=True)
class PID(_NoSRC):
    """Plain PID on the motor error ``e_M = n r − θ_M``, placed for the rigid body of P_MMn."""

    nominal: TwoInertiaParams
    omega_C: float

    name: ClassVar[str] = "pid"
    omega_Q: ClassVar[None] = None

    def __post_init__(self) -> None:
        _validate(self, "omega_C")


Controller = SRC | SRCDOB | PIDDOB | PID


def controller_gains(ctrl: Controller) -> dict[str, float | str | bool | None]:
    """All parameters of a controller as a flat JSON-ready mapping (a gain-table row's part)."""
    return {
        "controller": ctrl.name,
        "omega_C": ctrl.omega_C,
        "omega_Q": ctrl.omega_Q,
        "b_mn_zero": getattr(ctrl, "b_mn_zero", None),
        "alpha": ctrl.alpha,
        "beta": ctrl.beta,
        "gamma": ctrl.gamma,
        "delta": ctrl.delta,
        "kp": ctrl.kp,
        "ki": ctrl.ki,
        "kd": ctrl.kd,
    }


def make_controller(
    name: str,
    nominal: TwoInertiaParams,
    omega_C: float,
    omega_Q: float | None = None,
    b_mn_zero: bool = True,
) -> Controller:
    """Build a controller by name (one of :data:`CONTROLLER_NAMES`).

    >>> from srcdob.params import knee_params
    >>> make_controller("src", knee_params(), 50 * 3.141592653589793).kd > 0
    True
    """
    validate.choice("controller", name, CONTROLLER_NAMES, reason="unknown; one of {choices}")
    needs_q = name in ("src+srcdob", "pid+dob")
    if needs_q and omega_Q is None:
        raise InputError("omega_Q", omega_Q, f"required for {name}")
    if not needs_q and omega_Q is not None:
        raise InputError("omega_Q", omega_Q, f"{name} has no observer")
    if omega_Q is None:
        return SRC(nominal, omega_C, b_mn_zero) if name == "src" else PID(nominal, omega_C)
    if name == "src+srcdob":
        return SRCDOB(nominal, omega_C, omega_Q, b_mn_zero)
    return PIDDOB(nominal, omega_C, omega_Q)


def paper_controllers(nominal: TwoInertiaParams) -> dict[str, Controller]:
    """The paper's settings (:data:`srcdob.paper.PAPER_SETTINGS`), keyed by their ``key``.

    ``"src+srcdob"``: ω_C = 50π (section IV); ``"src+srcdob (conclusion)"``: ω_C = 50·2π
    (conclusion); both with ω_Q = 600·2π. ``"pid+dob"``: ω_C = 30·2π, ω_Q = 25·2π.
    """
    from srcdob.paper import PAPER_SETTINGS

    return {
        s.key: make_controller(s.controller, nominal, s.omega_C, s.omega_Q) for s in PAPER_SETTINGS
    }
