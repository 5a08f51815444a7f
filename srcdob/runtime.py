"""The digital controller as a drive runs it: one sample at a time, from its block description.

:class:`DriveController` steps the :class:`srcdob.digital.ControllerProgram` of a controller
on numbers (Python floats, IEEE double) in the order of its equations — the arithmetic of the
C library that ``srcdob codegen`` writes, statement for statement — and adds what a drive needs
beyond the linear model that margins, tables and the linear simulations analyse:

* **Torque limit.** :meth:`DriveController.step` returns ``T_M`` limited to ``±torque_limit``
  (N·m; ``None``: no limit).
* **Anti-windup** (``anti_windup=True``, the default here and in the C library). While the
  limit acts, (i) the observer is fed the limited torque, ``v = T_M,applied + w·p``, so that
  ``d̂`` keeps estimating the disturbance rather than the torque the drive could not apply; and
  (ii) *conditional integration*: an integrator holds its value, ``I[k+1] = I[k]``, when the
  command is beyond the limit and the integrator's input would push it further (``T_M > limit``
  and input ``> 0``, or ``T_M < −limit`` and input ``< 0``). Both integral actions are held this
  way, ``I_SRC`` of eq. (12) (input ``e_I``) and ``I_e`` of C_FB (input ``e_SRC`` or ``e_M``):
  each raises the torque for a positive input, since ``k_p, k_i, k_d > 0``. With
  ``anti_windup=False`` the controller ignores the limit inside (its states see the linear
  model), which is what :func:`srcdob.simulate.simulate` does by default.
* **Bumpless gain switching.** :meth:`DriveController.switch` replaces the gains (a row of a
  binned schedule, or the interpolating schedule at a new J_L) at the next :meth:`step`, with the
  state carried over so that the torque is continuous: at the switching sample the new gains
  give the torque the old gains would have given (the applied, limited torque with
  anti-windup), and from the next sample on the new gains act from there. How
  (:attr:`ControllerProgram.bumpless`, :attr:`ControllerProgram.memory`): the measured-angle
  memory and the SRC integral ``I_SRC`` carry over unchanged; the remembered error ``e_prev`` is
  re-expressed in the new weights (so the derivative sees no step); the disturbance estimate
  ``d̂`` keeps its value (the Q-filter state ``z`` is solved from ``d̂ = z − w·p``); and the
  integral action ``I_e`` takes the difference of the proportional and derivative terms (solved
  from ``T' = k_p e + k_i I_e + k_d ė`` with ``T' = T_M − d̂``), the textbook bumpless transfer
  by the integrator. Only a controller of the same type (same states) can be switched to.
* **Start.** :meth:`DriveController.init` (construction) is the analysed state, all zero: the
  drive at rest at zero angles. :meth:`DriveController.reset` starts at the present samples
  instead: no velocity or derivative kick, ``d̂`` equal to a given holding torque (observer
  types) and the first torque equal to it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

from srcdob.controllers import Controller
from srcdob.digital import ControllerParameters, ControllerProgram, Equation, controller_program
from srcdob.errors import InputError
from srcdob.params import Implementation

__all__ = ["DriveController", "select_row", "solve_for"]

_INPUTS = ("r", "theta_M", "theta_L")


def solve_for(
    eq: Equation, unknown: str, target: Any, value: Callable[[str], Any], number: Any
) -> Any:
    """The value of the signal ``unknown`` (a term of ``eq``) that makes ``eq``'s right-hand
    side equal ``target``, the other terms taken from ``value``: ``(target − rest)/c`` (or
    ``(rest − target)/c`` for a negative term), ``rest`` summed left to right as
    :meth:`Equation.evaluate` does. Equations with a scale or divisor are not solved."""
    if eq.scale is not None or eq.divisor is not None:
        raise InputError("equation", eq.target, "only plain sums are solved")
    rest: Any = None
    chosen = None
    for term in eq.terms:
        if term.signal == unknown:
            chosen = term
            continue
        x = value(term.signal)
        if term.coefficient is not None:
            x = number(term.coefficient) * x
        if rest is None:
            rest = -x if term.negative else x
        else:
            rest = rest - x if term.negative else rest + x
    if chosen is None:
        raise InputError("unknown", unknown, f"not a term of {eq.target}")
    if rest is None:
        gap = -target if chosen.negative else target
    else:
        gap = rest - target if chosen.negative else target - rest
    if chosen.coefficient is None:
        return gap
    return gap / number(chosen.coefficient)


Real = Callable[[Any], Any]
"""The number type of the arithmetic: ``float`` (IEEE double) or ``numpy.float32``."""

Design = Controller | ControllerParameters | ControllerProgram
"""What a drive can run: a controller, its numbers, or its program (numbers overridden)."""


@dataclass(frozen=True)
class _Compiled:
    """A program with its numbers looked up once, in the arithmetic's type."""

    program: ControllerProgram
    numbers: Mapping[str, Any]

    @classmethod
    def of(cls, program: ControllerProgram, real: Real) -> _Compiled:
        numbers = {name: real(program.number(name)) for name in program.number_names()}
        return cls(program, numbers)

    def number(self, name: str) -> Any:
        return self.numbers[name]


def _program_of(ctrl: Design, impl: Implementation) -> ControllerProgram:
    if isinstance(ctrl, ControllerProgram):
        program = ctrl
    else:
        par = (
            ctrl if isinstance(ctrl, ControllerParameters) else ControllerParameters.of(ctrl, impl)
        )
        program = controller_program(par)
    if not program.digital:
        raise InputError("impl", None, "the drive runs the digital controller: give one")
    return program


class DriveController:
    """The digital controller ``ctrl`` under ``impl``, stepped sample by sample (see the module
    docstring for the limit, anti-windup, switching and start).

    ``ctrl``: a controller, its :class:`ControllerParameters` or its
    :class:`ControllerProgram` (whose ``overrides`` may give other numbers, e.g. the single-
    precision values of a ``float`` build). ``torque_limit``: N·m (default
    ``impl.torque_limit``; ``math.inf``, or ``None`` in both, for none). ``real``: the
    arithmetic, ``float`` (double) or ``numpy.float32`` (single precision, every operation
    rounded as a C ``float`` build without contraction rounds it).

    >>> from srcdob.controllers import paper_controllers
    >>> from srcdob.params import Implementation, knee_params
    >>> drive = DriveController(paper_controllers(knee_params())["pid+dob"], Implementation())
    >>> round(drive.step(r=0.0, theta_M=-1e-3, theta_L=0.0), 6)  # k_p·1e-3 + kd·10 + J·w·10
    0.344209
    """

    def __init__(
        self,
        ctrl: Design,
        impl: Implementation,
        *,
        torque_limit: float | None = None,
        anti_windup: bool = True,
        real: Real = float,
    ) -> None:
        if not isinstance(impl, Implementation):
            raise InputError("impl", impl, "must be an Implementation")
        self.impl = impl
        self.real = real
        self._code = _Compiled.of(_program_of(ctrl, impl), real)
        limit = impl.torque_limit if torque_limit is None else torque_limit
        if limit is not None and not limit > 0:
            raise InputError("torque_limit", limit, "must be > 0 (math.inf for no limit)")
        self.torque_limit: Any = real(math.inf if limit is None else limit)
        self.anti_windup = bool(anti_windup)
        self._zero = real(0.0)
        self._pending: _Compiled | None = None
        self.state: dict[str, Any] = {}
        self.previous: dict[str, Any] = {}
        self.signals: dict[str, Any] = {}
        self.init()

    # -- the program -------------------------------------------------------------------------

    @property
    def program(self) -> ControllerProgram:
        return self._code.program

    @property
    def parameters(self) -> ControllerParameters:
        return self._code.program.parameters

    def _limited(self, torque: Any) -> Any:
        limit = self.torque_limit
        return limit if torque > limit else (-limit if torque < -limit else torque)

    def _evaluate(
        self, code: _Compiled, inputs: Mapping[str, Any], state: Mapping[str, Any]
    ) -> dict[str, Any]:
        """Every signal at this sample (the equations before the updates), in order."""
        values: dict[str, Any] = {}

        def value(name: str) -> Any:
            if name in values:
                return values[name]
            if name in state:
                return state[name]
            return inputs[name]

        for eq in code.program.signal_equations:
            result = eq.evaluate(value, code.number)
            if eq.kind == "limit" and self.anti_windup:
                result = self._limited(result)
            values[eq.target] = result
        return values

    def _held(self, command: Any, rate: Any) -> bool:
        """Conditional integration: hold while the limit acts and ``rate`` pushes further."""
        limit, zero = self.torque_limit, self._zero
        return self.anti_windup and bool(
            (command > limit and rate > zero) or (command < -limit and rate < zero)
        )

    # -- start -------------------------------------------------------------------------------

    def init(self) -> None:
        """The analysed initial state: every state zero (at rest at zero angles)."""
        self.state = dict.fromkeys(self.program.states, self._zero)
        self.previous = dict.fromkeys(_INPUTS, self._zero)
        self.signals = {}
        self._pending = None

    def reset(self, r: float, theta_M: float, theta_L: float, torque: float = 0.0) -> None:
        """Start at the present samples: the memory holds them (the first step sees no
        velocity and no derivative), ``I_SRC = 0``, ``d̂ = torque`` (observer types) and the
        first step's torque equal to ``torque`` (N·m) — see the module docstring."""
        self.init()
        inputs = self._inputs(r, theta_M, theta_L)
        for name in self.program.states:
            if name.endswith("_prev") and name[: -len("_prev")] in inputs:
                self.state[name] = inputs[name[: -len("_prev")]]
        self.previous = dict(inputs)
        for state, signal in self.program.memory:
            self.state[state] = self._remembered(self._code, signal, inputs)
        self._match(self._code, inputs, self.real(torque), self.real(torque))

    def _inputs(self, r: float, theta_M: float, theta_L: float) -> dict[str, Any]:
        real = self.real
        return {"r": real(r), "theta_M": real(theta_M), "theta_L": real(theta_L)}

    def _remembered(self, code: _Compiled, signal: str, inputs: Mapping[str, Any]) -> Any:
        """``signal`` at ``inputs`` with every state zero (its part that depends on gains)."""
        zero = dict.fromkeys(code.program.states, self._zero)
        values: dict[str, Any] = {}

        def value(name: str) -> Any:
            if name in values:
                return values[name]
            return zero[name] if name in zero else inputs[name]

        for eq in code.program.dependencies(signal):
            values[eq.target] = eq.evaluate(value, code.number)
        return values[signal]

    def _match(self, code: _Compiled, inputs: Mapping[str, Any], torque: Any, d_hat: Any) -> None:
        """Solve the bumpless states so that, with ``code``'s gains, ``d̂ = d_hat`` and the
        torque at this sample is ``torque`` (:attr:`ControllerProgram.bumpless`)."""
        program = code.program
        for kept, solved in program.bumpless:
            values = self._evaluate(code, inputs, self.state)

            def value(name: str, values: dict[str, Any] = values) -> Any:
                if name in values:
                    return values[name]
                if name in self.state:
                    return self.state[name]
                return inputs[name]

            if kept == "T_fb":  # T' that makes T_M the torque: T_M's equation solved for T'
                target = solve_for(program.equation("T_M"), "T_fb", torque, value, code.number)
            else:
                target = d_hat
            self.state[solved] = solve_for(
                program.equation(kept), solved, target, value, code.number
            )

    # -- switching -----------------------------------------------------------------------------

    def switch(self, ctrl: Design) -> None:
        """Switch to the gains of ``ctrl`` (same type of controller) at the next :meth:`step`,
        bumplessly (module docstring)."""
        code = _Compiled.of(_program_of(ctrl, self.impl), self.real)
        mine, theirs = self.program, code.program
        if (theirs.parameters.name, theirs.states) != (mine.parameters.name, mine.states):
            raise InputError(
                "ctrl",
                theirs.parameters.name,
                f"a switch needs a controller of the same type and states as "
                f"{mine.parameters.name} {mine.states}",
            )
        fixed = ("n", "sample_time", "delay_samples", "observer")
        for name in fixed:
            if getattr(theirs.parameters, name) != getattr(mine.parameters, name):
                raise InputError(
                    name, getattr(theirs.parameters, name), "differs from the gains in use"
                )
        self._pending = code

    def _transfer(self, inputs: Mapping[str, Any]) -> None:
        new = self._pending
        assert new is not None
        old = self._code
        before = self._evaluate(old, inputs, self.state)
        for state, signal in old.program.memory:
            delta = self._remembered(new, signal, self.previous) - self._remembered(
                old, signal, self.previous
            )
            self.state[state] = self.state[state] + delta
        torque = before["T_M_applied"]
        self._match(new, inputs, torque, before.get("d_hat", self._zero))
        self._code, self._pending = new, None

    # -- one sample ----------------------------------------------------------------------------

    def step(self, r: float, theta_M: float, theta_L: float) -> Any:
        """One sample: the torque (N·m, limited) from the sampled reference θ_L^ref and angles
        (rad), to be applied ``impl.delay_samples`` samples after they were sampled; a
        ``float`` (or ``numpy.float32`` with that arithmetic)."""
        inputs = self._inputs(r, theta_M, theta_L)
        if self._pending is not None:
            self._transfer(inputs)
        code = self._code
        values = self._evaluate(code, inputs, self.state)
        command = values["T_M"]
        state = self.state

        def value(name: str) -> Any:
            if name in values:
                return values[name]
            if name in state:
                return state[name]
            return inputs[name]

        new_state = {}
        for eq in code.program.updates:
            if eq.integrates is not None and self._held(command, values[eq.integrates]):
                new_state[eq.target] = state[eq.target]
            else:
                new_state[eq.target] = eq.evaluate(value, code.number)
        self.state = new_state
        self.previous = inputs
        self.signals = values
        return self._limited(command)

    def run(
        self, r: Iterable[float], theta_M: Iterable[float], theta_L: Iterable[float]
    ) -> list[Any]:
        """:meth:`step` over sequences of samples (from the present state)."""
        return [self.step(a, b, c) for a, b, c in zip(r, theta_M, theta_L, strict=True)]


def select_row(
    ranges: Sequence[tuple[float, float]],
    J_L: float,
    current: int | None = None,
    hysteresis: float = 0.0,
) -> int:
    """The binned schedule's row for the load inertia ``J_L``: the index of the first range
    ``[lo, hi]`` with ``J_L <= hi`` (the last one above every range, the first below), except
    that the ``current`` row is kept while ``J_L`` stays within its range widened by the
    relative ``hysteresis`` (``[lo/(1+h), hi·(1+h)]``), so that a J_L hovering at a bin edge
    does not switch back and forth.

    >>> select_row([(0.05, 0.1), (0.1, 0.2), (0.2, 0.3)], 0.1)
    0
    >>> select_row([(0.05, 0.1), (0.1, 0.2), (0.2, 0.3)], 0.101, current=0, hysteresis=0.02)
    0
    """
    if not ranges:
        raise InputError("ranges", list(ranges), "needs at least one row")
    if not (hysteresis >= 0.0 and math.isfinite(hysteresis)):
        raise InputError("hysteresis", hysteresis, "must be >= 0")
    if current is not None:
        lo, hi = ranges[current]
        if lo / (1.0 + hysteresis) <= J_L <= hi * (1.0 + hysteresis):
            return current
    for index, (_, high) in enumerate(ranges):
        if high >= J_L:
            return index
    return len(ranges) - 1
