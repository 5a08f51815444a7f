"""The controller's one block description: :class:`ControllerProgram`.

:func:`controller_program` writes the signals of one sample as an ordered list of linear
equations (:class:`Equation`, :class:`Term`) in named signals and named numbers (those of
:class:`srcdob.digital_parameters.ControllerParameters`), then the state updates.
:meth:`ControllerProgram.state_space` evaluates it on coefficient vectors (the state space of
:func:`srcdob.digital.controller_ss`); :class:`srcdob.runtime.DriveController` steps it on
numbers; ``srcdob codegen`` prints its equations as C.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from srcdob.digital_parameters import ControllerParameters, Scalar
from srcdob.errors import InputError
from srcdob.plant import StateSpace

__all__ = [
    "CONSTANT_NUMBERS",
    "CONTINUOUS_INPUTS",
    "DIGITAL_INPUTS",
    "ControllerProgram",
    "Equation",
    "Term",
    "controller_program",
]

DIGITAL_INPUTS = ("r", "theta_M", "theta_L")
CONTINUOUS_INPUTS = ("r", "theta_M", "theta_L", "omega_M", "omega_L", "r_dot")


class _Builder:
    """Linear signals as coefficient vectors over ``[states; inputs]``."""

    def __init__(self, states: list[str], inputs: tuple[str, ...]) -> None:
        self.states, self.inputs = states, inputs
        self.size = len(states) + len(inputs)

    def __getitem__(self, name: str) -> np.ndarray:
        names = [*self.states, *self.inputs]
        vector = np.zeros(self.size)
        vector[names.index(name)] = 1.0
        return vector

    def zero(self) -> np.ndarray:
        return np.zeros(self.size)

    def build(
        self, updates: dict[str, np.ndarray], outputs: dict[str, np.ndarray], dt: float | None
    ) -> StateSpace:
        nx = len(self.states)
        rows = np.array([updates[name] for name in self.states]).reshape(nx, self.size)
        out = np.array(list(outputs.values())).reshape(len(outputs), self.size)
        return StateSpace(
            rows[:, :nx],
            rows[:, nx:],
            out[:, :nx],
            out[:, nx:],
            dt,
            self.inputs,
            tuple(outputs),
            tuple(self.states),
        )


# ---------------------------------------------------------------------------------------------
# The block description: the controller as an ordered list of linear equations


@dataclass(frozen=True)
class Term:
    """``± coefficient · signal`` in an :class:`Equation`: ``coefficient`` names a number of
    the program (:meth:`ControllerProgram.number`; ``None`` is 1)."""

    signal: str
    coefficient: str | None = None
    negative: bool = False


@dataclass(frozen=True)
class Equation:
    """One line of the controller: ``target = scale · (Σ terms) / divisor``.

    ``scale`` and ``divisor`` name numbers of the program (``None``: 1); the sum is taken left
    to right, so every evaluation of the program (state space, the stepped controller, the
    generated C) does the same arithmetic in the same order. ``text`` is the line as a reader
    writes it, ``source`` the equation of the paper or the rule it implements, ``unit`` the
    target's unit; ``kind`` is ``"signal"`` (computed at sample k), ``"limit"`` (the torque
    the drive applies: the identity in the linear model) or ``"update"`` (the state at
    ``k + 1``, or its derivative in the ideal loop); ``integrates`` names the input of an
    integral action (a forward-Euler update ``I + T_s·e``) that anti-windup may hold.
    """

    target: str
    terms: tuple[Term, ...]
    text: str
    source: str
    unit: str
    kind: str = "signal"
    scale: str | None = None
    divisor: str | None = None
    integrates: str | None = None

    def signals(self) -> tuple[str, ...]:
        """The signals the right-hand side reads."""
        return tuple(term.signal for term in self.terms)

    def evaluate(self, value: Any, number: Any) -> Any:
        """The right-hand side with ``value(signal)`` and ``number(name)``: floats, numpy
        vectors (the state space) or anything with ``+ − * /``."""
        total: Any = None
        for term in self.terms:
            x = value(term.signal)
            if term.coefficient is not None:
                x = number(term.coefficient) * x
            if total is None:
                total = -x if term.negative else x
            else:
                total = total - x if term.negative else total + x
        if self.scale is not None:
            total = number(self.scale) * total
        if self.divisor is not None:
            total = total / number(self.divisor)
        return total


def _sum(*terms: Term | tuple[str, str | None] | str) -> tuple[Term, ...]:
    """Terms from ``"x"`` (``+x``), ``"-x"``, ``("x", "c")`` (``+c·x``), ``("-x", "c")``."""
    out = []
    for item in terms:
        if isinstance(item, Term):
            out.append(item)
            continue
        signal, coefficient = (item, None) if isinstance(item, str) else item
        negative = signal.startswith("-")
        out.append(Term(signal.lstrip("-"), coefficient, negative))
    return tuple(out)


_APPLIED = "T_M,applied = T_M limited to ±torque_limit (the linear model: T_M)"
# numbers the program reads beside the ControllerParameters fields
_DERIVED_NUMBERS = {"q_gain": "1 − a, the input gain of the Q filter"}
# numbers that are the same for every gain set of a study (the rest are a gain set's)
CONSTANT_NUMBERS = ("n", "sample_time")


@dataclass(frozen=True)
class ControllerProgram:
    """The controller as the drive runs it: the one description of its blocks.

    ``inputs``: the sampled signals (``DIGITAL_INPUTS``, or ``CONTINUOUS_INPUTS`` for the
    ideal loop); ``states``: the memory, in the order of :func:`controller_ss`; ``equations``:
    the signals at sample k in the order they are computed, then the state updates;
    ``outputs``: output name → signal (``T_M`` first, then ``e_SRC`` and ``d_hat``);
    ``bumpless``: for a switch of gains, ``(kept, solved)`` pairs — the signal ``kept`` is
    made continuous by solving its equation for the state ``solved``
    (:mod:`srcdob.runtime`); ``memory``: state → the signal it remembers (re-expressed in
    the new gains at a switch).  :func:`controller_ss` is this program evaluated on
    coefficient vectors, :class:`srcdob.runtime.DriveController` on numbers, and the C
    library of ``srcdob codegen`` is its equations printed as C.

    ``overrides``: values that replace named numbers (for instance every number rounded to
    single precision, as a ``float`` build of the C library holds them); empty by default.
    """

    parameters: ControllerParameters
    inputs: tuple[str, ...]
    states: tuple[str, ...]
    equations: tuple[Equation, ...]
    outputs: tuple[tuple[str, str], ...]
    bumpless: tuple[tuple[str, str], ...]
    memory: tuple[tuple[str, str], ...]
    overrides: Mapping[str, float] = field(default_factory=dict)

    @property
    def digital(self) -> bool:
        return self.parameters.digital

    @property
    def signal_equations(self) -> tuple[Equation, ...]:
        return tuple(eq for eq in self.equations if eq.kind != "update")

    @property
    def updates(self) -> tuple[Equation, ...]:
        return tuple(eq for eq in self.equations if eq.kind == "update")

    def equation(self, target: str) -> Equation:
        """The equation computing the signal ``target`` (not an update)."""
        for eq in self.signal_equations:
            if eq.target == target:
                return eq
        raise InputError("target", target, f"no signal of {self.parameters.name}")

    def update(self, state: str) -> Equation:
        for eq in self.updates:
            if eq.target == state:
                return eq
        raise InputError("state", state, f"no state of {self.parameters.name}")

    def number_names(self) -> tuple[str, ...]:
        """Every number the equations read, in order of first use."""
        names: list[str] = []
        for eq in self.equations:
            for name in (*(t.coefficient for t in eq.terms), eq.scale, eq.divisor):
                if name is not None and name not in names:
                    names.append(name)
        return tuple(names)

    def number(self, name: str) -> Scalar:
        """The value of a named number: a :class:`ControllerParameters` field, or ``q_gain``
        (``1 − a``, computed once so that every view multiplies by the same double), unless
        :attr:`overrides` gives it."""
        if name in self.overrides:
            return self.overrides[name]
        par = self.parameters
        if name == "q_gain":
            if par.a is None:
                raise InputError("number", name, "the ideal loop's Q filter has no pole a")
            return 1 - par.a
        if name in _DERIVED_NUMBERS or not hasattr(par, name):
            raise InputError("number", name, "not a number of the controller")
        return getattr(par, name)

    def dependencies(self, target: str) -> tuple[Equation, ...]:
        """The signal equations ``target`` needs, in evaluation order (itself last)."""
        needed = {target}
        for eq in reversed(self.signal_equations):
            if eq.target in needed:
                needed.update(eq.signals())
        return tuple(eq for eq in self.signal_equations if eq.target in needed)

    def state_space(self, extra_outputs: bool = False) -> StateSpace:
        """The program on coefficient vectors over ``[states; inputs]``: ``x[k+1] = A x + B u``
        (digital) or ``ẋ = A x + B u`` (ideal), outputs ``T_M`` (and ``e_SRC``, ``d_hat``)."""
        b = _Builder(list(self.states), self.inputs)
        values: dict[str, np.ndarray] = {}

        def value(name: str) -> np.ndarray:
            return values[name] if name in values else b[name]

        updates: dict[str, np.ndarray] = {}
        for eq in self.equations:
            result = eq.evaluate(value, self.number)
            if eq.kind == "update":
                updates[eq.target] = result
            else:
                values[eq.target] = result
        chosen = self.outputs if extra_outputs else self.outputs[:1]
        outputs = {name: values[signal] for name, signal in chosen}
        return b.build(updates, outputs, self.parameters.sample_time)


def _integrator(digital: bool, state: str, signal: str, *, source: str, unit: str) -> Equation:
    if digital:  # forward Euler I[k+1] = I[k] + T_s e[k]
        return Equation(
            state,
            _sum(state, (signal, "sample_time")),
            f"{state}[k+1] = {state}[k] + T_s·{signal}",
            f"{source}; forward Euler",
            unit,
            kind="update",
            integrates=signal,
        )
    return Equation(state, _sum(signal), f"d{state}/dt = {signal}", source, unit, kind="update")


def controller_program(par: ControllerParameters) -> ControllerProgram:
    """The program of the controller with the numbers ``par`` (see :class:`ControllerProgram`).

    The integral terms of eq. (12), ``(β e_M + δ e_L)/s``, share one integrator ``I_SRC``:
    two integrators would leave the combination ``δ I_M − β I_L`` unobservable, a spurious
    closed-loop pole at s = 0; with β = δ = 0 there is none.
    """
    digital = par.digital
    use_I = bool(par.beta or par.delta)
    observer = par.omega_Q is not None
    srcdob = par.name == "src+srcdob"
    states: list[str] = []
    if digital and observer:
        states.append("theta_M_prev")
        if srcdob:
            states.append("theta_L_prev")
    states += ["I_SRC"] * use_I + ["I_e"]
    if digital:
        states.append("e_prev")
    if observer:
        states.append("z")
    eqs: list[Equation] = []

    def signal(target: str, terms: tuple[Term, ...], text: str, source: str, unit: str,
               **extra: Any) -> None:  # fmt: skip
        eqs.append(Equation(target, terms, text, source, unit, **extra))

    e_unit = "kg·m²·rad" if par.src else "rad"
    if observer and digital:
        signal("omega_M_hat", _sum("theta_M", "-theta_M_prev"),
               "ω̂_M = (θ_M − θ_M[k−1])/T_s", "velocity estimate, backward difference",
               "rad/s", divisor="sample_time")  # fmt: skip
        if srcdob:
            signal("omega_L_hat", _sum("theta_L", "-theta_L_prev"),
                   "ω̂_L = (θ_L − θ_L[k−1])/T_s", "velocity estimate, backward difference",
                   "rad/s", divisor="sample_time")  # fmt: skip
    omega_M = "omega_M_hat" if digital else "omega_M"
    omega_L = "omega_L_hat" if digital else "omega_L"
    signal("e_M", _sum(("r", "n"), "-theta_M"), "e_M = n·θ_L^ref − θ_M",
           "motor-side error", "rad")  # fmt: skip
    if par.src:
        signal("e_L", _sum("r", "-theta_L"), "e_L = θ_L^ref − θ_L", "load-side error", "rad")
        if use_I:
            signal("e_I", _sum(("e_M", "beta"), ("e_L", "delta")), "e_I = β·e_M + δ·e_L",
                   "integral part of the SRC error, eq. (12)", "N·m·s")  # fmt: skip
        signal("e_SRC", _sum(("e_M", "alpha"), ("e_L", "gamma"), *["I_SRC"] * use_I),
               "e_SRC = α·e_M + γ·e_L" + " + I_SRC" * use_I, "SRC error, eq. (12)",
               e_unit)  # fmt: skip
        if observer:
            signal("p", _sum((omega_M, "alpha"), ("theta_M", "beta"), (omega_L, "gamma"),
                             ("theta_L", "delta")),
                   "p = α·ω̂_M + β·θ_M + γ·ω̂_L + δ·θ_L", "SRC momentum θ̇_SRC, eq. (14)",
                   "N·m·s")  # fmt: skip
        error = "e_SRC"
    else:
        error = "e_M"
        if observer:
            signal("p", _sum((omega_M, "J")), "p = J_t·ω̂_M", "DOB momentum", "N·m·s")
    rate = f"de_{error[2:]}"
    if digital:
        signal(rate, _sum(error, "-e_prev"), f"d{error}/dt ≈ ({error} − {error}[k−1])/T_s",
               "derivative by backward difference", f"{e_unit}/s",
               divisor="sample_time")  # fmt: skip
    elif par.src:
        signal("de_M", _sum(("r_dot", "n"), f"-{omega_M}"), "de_M/dt = n·ṙ − ω_M",
               "derivative of e_M", "rad/s")  # fmt: skip
        signal("de_L", _sum("r_dot", f"-{omega_L}"), "de_L/dt = ṙ − ω_L",
               "derivative of e_L", "rad/s")  # fmt: skip
        signal(rate, _sum(("de_M", "alpha"), ("de_L", "gamma"), ("e_M", "beta"),
                          ("e_L", "delta")),
               "de_SRC/dt = α·de_M + γ·de_L + β·e_M + δ·e_L", "derivative of eq. (12)",
               f"{e_unit}/s")  # fmt: skip
    else:
        signal(rate, _sum(("r_dot", "n"), f"-{omega_M}"), "de_M/dt = n·ṙ − ω_M",
               "derivative of e_M", "rad/s")  # fmt: skip
    signal("T_fb", _sum((error, "kp"), ("I_e", "ki"), (rate, "kd")),
           f"T' = k_p·{error} + k_i·I_e + k_d·d{error}/dt", "C_FB, section IV",
           "N·m")  # fmt: skip
    if observer:
        signal("d_hat", _sum("z", ("-p", "w")), "d̂ = z − w·p",
               "disturbance estimate, eq. (16) in velocity form", "N·m")  # fmt: skip
        signal("T_M", _sum("T_fb", "d_hat"), "T_M = T' + d̂", "torque command, Fig. 7", "N·m")
        signal("T_M_applied", _sum("T_M"), _APPLIED, "the torque the drive applies", "N·m",
               kind="limit")  # fmt: skip
        signal("v", _sum("T_M_applied", ("p", "w")), "v = T_M,applied + w·p",
               "input of Q, eq. (16)", "N·m")  # fmt: skip
    else:
        signal("T_M", _sum("T_fb"), "T_M = T'", "torque command", "N·m")
        signal("T_M_applied", _sum("T_M"), _APPLIED, "the torque the drive applies", "N·m",
               kind="limit")  # fmt: skip
    # state updates: each reads only signals, inputs and its own state
    if observer:
        if digital:
            eqs.append(Equation("z", _sum(("z", "a"), ("v", "q_gain")),
                                "z[k+1] = a·z[k] + (1 − a)·v", "Q, eq. (21), exact for a held "
                                "input (a = exp(−ω_Q T_s))", "N·m", kind="update"))  # fmt: skip
        else:
            eqs.append(Equation("z", _sum("v", "-z"), "dz/dt = ω_Q·(v − z)", "Q, eq. (21)",
                                "N·m", kind="update", scale="omega_Q"))  # fmt: skip
    if use_I:
        eqs.append(_integrator(digital, "I_SRC", "e_I", source="eq. (12)", unit="kg·m²·rad"))
    eqs.append(
        _integrator(digital, "I_e", error, source="integral action of C_FB", unit=f"{e_unit}·s")
    )
    memory: list[tuple[str, str]] = []
    if digital:
        eqs.append(Equation("e_prev", _sum(error), f"{error}[k]", "memory", e_unit,
                            kind="update"))  # fmt: skip
        memory.append(("e_prev", error))
        for name in ("theta_M", "theta_L"):
            if f"{name}_prev" in states:
                eqs.append(Equation(f"{name}_prev", _sum(name), f"{name}[k]", "memory", "rad",
                                    kind="update"))  # fmt: skip
    outputs = [("T_M", "T_M"), ("e_SRC", error)] + [("d_hat", "d_hat")] * observer
    bumpless = [("d_hat", "z")] * observer + [("T_fb", "I_e")]
    return ControllerProgram(
        par,
        DIGITAL_INPUTS if digital else CONTINUOUS_INPUTS,
        tuple(states),
        tuple(eqs),
        tuple(outputs),
        tuple(bumpless),
        tuple(memory),
    )
