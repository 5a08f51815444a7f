"""The NLP of one J_L range for :func:`srcdob.optimise.tune.tune_range`: the loop model's
constraints and objectives as casadi expressions of the scaled ``(ln ω_C, ln ω_Q)``, solved by
IPOPT from several starts (steps 1–5 of :mod:`srcdob.optimise.tune`), and the design rule's
goal terms."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any

import casadi as ca
import numpy as np

from srcdob import interrupt
from srcdob.arrays import FloatArray
from srcdob.optimise.config import TuningSpec
from srcdob.optimise.objective import LoopModel
from srcdob.params import Study

__all__ = ["GoalTerms", "Problem", "caps_terms"]

_RHO = 100.0  # sharpness of the soft minimum over frequency (in ln|·|² units)
_ACTIVE = 1e-4  # a soft constraint with less slack (ln units) counts as active
_TIE = 1e-3  # weight of the sum of the normalised goals beside the largest (ln units)


def caps_terms(
    spec: TuningSpec, study: Study, limits: dict[str, float], samples: int, cycle: int
) -> GoalTerms:
    """The ε-constraints ``g ≤ limit`` (in the goal's unit) as goal terms ``ln(g / limit)``."""
    capped = replace(spec, goals=tuple(limits), goal_targets=tuple(limits.items()), goal_weights=())
    return GoalTerms.of(capped, study, samples, cycle)


@dataclass(frozen=True)
class GoalTerms:
    """The design rule's terms in the NLP: per soft goal, ``ln(w · g_v / target)`` on every
    plant sample ``v`` from the loop model's surrogates (SI values; ``offset`` holds
    ``ln w − ln target`` and the goal's constant factors: step heights, the horizon, the
    cycle's length)."""

    terms: tuple[str, ...]
    offset: tuple[float, ...]
    samples: int
    limits: tuple[float, ...] = ()  # the targets the offsets were made with (goal's unit)

    @classmethod
    def of(cls, spec: TuningSpec, study: Study, samples: int, cycle: int) -> GoalTerms:
        from srcdob.optimise.goals import GOALS

        offsets = []
        for goal in spec.goals:
            target = spec.target(goal)
            if target is None:
                raise ValueError(f"no target for the goal {goal}")
            base = math.log(spec.weight(goal)) - math.log(target / GOALS[goal].scale)
            if goal == "load_step":
                base += math.log(spec.load_step_height(study.plant.n)) - 0.5 * math.log(
                    spec.horizon
                )
            elif goal == "motor_step":
                base += math.log(spec.motor_step_torque) - 0.5 * math.log(spec.horizon)
            elif goal == "tracking":
                base -= 0.5 * math.log(cycle)
            offsets.append(base)
        limits = tuple(float(spec.target(g) or math.nan) for g in spec.goals)
        return cls(tuple(spec.goals), tuple(offsets), samples, limits)

    def logs(self, surrogates: Sequence[Any]) -> list[Any]:
        """Per soft goal, the vector over the samples of ``ln(w g_v / target)``, from the loop
        model's surrogates ``(ise_load, ise_motor, track_energy, noise_variance)``."""
        ise_load, ise_motor, track, noise = surrogates
        source = {
            "load_step": ise_load,
            "motor_step": ise_motor,
            "tracking": track,
            "torque_noise": noise,
        }
        return [
            0.5 * ca.log(ca.fmax(source[goal], 1e-300)) + offset
            for goal, offset in zip(self.terms, self.offset, strict=True)
        ]

    @staticmethod
    def log_noise_variance(surrogates: Sequence[Any]) -> Any:
        return ca.log(ca.fmax(surrogates[3], 1e-300))

    def per_goal(self, logs: Any) -> list[float]:
        """The largest term over the samples, per goal, from :meth:`logs` stacked."""
        flat = np.asarray(logs, dtype=float).ravel()
        n = self.samples
        return [float(flat[i * n : (i + 1) * n].max()) for i in range(len(self.terms))]


class Problem:
    """The NLP of one range, built once and re-solved from several starts.

    Objectives ``"disturbance"``, ``"bandwidth"``, ``"mix"``: the variables are the scaled
    ``u`` and the epigraph ``t`` of the worst ``ln J``.  Objective ``"goals"`` (the design
    rule of :mod:`srcdob.optimise.rule`): the variables are ``u``, ``τ`` and one ``τ_i`` per soft
    goal with ``τ_i ≥ ln(w_i g_i,v / target_i)`` on every plant sample ``v`` and ``τ ≥ τ_i``;
    the objective is ``τ + ρ Σ τ_i`` (the largest normalised goal, and, with the small ``ρ``,
    the others as low as that allows: an augmented Chebyshev rule, whose optimum is Pareto
    optimal); the torque noise's hard limit is one more constraint per sample. ``g_i,v``: the
    surrogates of :class:`optimise.objective.LoopModel` (``goals``).

    ``anchor = (s_a, τ_max)`` (goals only): the nearest design to the scaled point ``s_a``
    (squared distance in the scaled box) whose largest normalised goal is at most
    ``exp(τ_max)``, under the same hard goals: a schedule bin kept near the robust design."""

    def __init__(
        self,
        model: LoopModel,
        spec: TuningSpec,
        Ms: float,
        disk: float,
        *,
        goal: GoalTerms | None = None,
        noise_limit: float = math.inf,
        cap: GoalTerms | None = None,
        anchor: tuple[tuple[float, float], float] | None = None,
    ) -> None:
        if anchor is not None and goal is None:
            raise ValueError("an anchor needs the goals' terms")
        self.model, self.spec, self.goal = model, spec, goal
        self.Ms, self.disk, self.cap = Ms, disk, cap
        lo = np.log([spec.omega_C_bounds[0], spec.omega_Q_bounds[0]])
        hi = np.log([spec.omega_C_bounds[1], spec.omega_Q_bounds[1]])
        self.lo, self.hi = lo, hi
        k = len(goal.terms) if goal is not None else 0
        self.nx = 3 + k
        x = ca.MX.sym("x", self.nx)  # scaled u in [0, 1]², then t (or τ, τ_i)
        u = ca.DM(lo) + ca.DM(hi - lo) * x[:2]
        surrogates: list[Any] = []
        if goal is not None:  # one call: the loop and the goals share the controller response
            assert model.combined is not None
            one_plus, one_minus, J, *surrogates = model.combined(u)
        else:
            one_plus, one_minus, J = model.function(u)
        band = 0.5 * (u[0] + u[1])
        t = x[2]
        w = spec.mix_weight
        # per plant sample, a soft minimum over frequency of each constraint (log-sum-exp;
        # never above the true minimum, so conservative by at most ln(n_f)/ρ); ``shift``
        # calibrates it against the true minimum at a previous solution
        ms_c = ca.log(one_plus) + 2 * math.log(Ms)
        disk_c = ca.log(4 * one_plus) - ca.log(one_minus) - 2 * math.log(max(disk, 1e-12))
        soft = []
        for c in (ms_c, disk_c):
            for a, b in itertools.pairwise(model.segments):
                part = c[a:b]
                soft.append(-ca.logsumexp(-_RHO * part) / _RHO)
        self.shift = ca.MX.sym("shift", len(soft))
        if goal is None:
            f = {"disturbance": t, "bandwidth": -band, "mix": (1 - w) * t - w * band}[
                spec.objective
            ]
            g = [ca.vertcat(*soft) + self.shift, t - ca.log(J)]
        else:
            logs = goal.logs(surrogates)
            tau = x[3:]
            f = t + _TIE * ca.sum1(tau)
            g = [ca.vertcat(*soft) + self.shift]
            if anchor is not None:
                target, ceiling = anchor
                f = ca.sumsqr(x[:2] - ca.DM(target)) + _TIE * _TIE * (t + _TIE * ca.sum1(tau))
                g.append(ceiling - t)
            for i, log_i in enumerate(logs):
                g += [tau[i] - log_i, t - tau[i]]
            if math.isfinite(noise_limit):
                g.append(2 * math.log(noise_limit) - goal.log_noise_variance(surrogates))
            if cap is not None:  # ε-constraints: ln(g_v / cap) ≤ 0 on every sample
                g += [-log_i for log_i in cap.logs(surrogates)]
        self.nsoft = len(soft)
        # every constraint of the NLP (feasible where all are >= 0, as lbg = 0 says)
        self.constraints = ca.Function("constraints", [x, self.shift], [ca.vertcat(*g)])
        self.soft = ca.Function("soft", [x], [ca.vertcat(*soft)])
        self.hard = ca.Function(
            "hard",
            [x],
            [
                ca.vertcat(
                    *[
                        ca.mmin(c[a:b])
                        for c in (ms_c, disk_c)
                        for a, b in itertools.pairwise(model.segments)
                    ]
                )
            ],
        )
        opts: dict[str, Any] = {
            "ipopt.print_level": 0,
            "print_time": 0,
            "ipopt.sb": "yes",
            "ipopt.max_iter": 200,
            "show_eval_warnings": False,  # IPOPT steps back from a NaN: no need to print it
            "ipopt.tol": 1e-9,
            "ipopt.acceptable_tol": 1e-7,
            # PID+DOB's objective is nearly flat (its steady-state error dominates): 5
            # acceptable iterations instead of 15 change its optimum by 1e-11 relative
            "ipopt.acceptable_iter": 5,
            "ipopt.hessian_approximation": "limited-memory",
        }
        # IPOPT is set up on the first solve: a problem asked only whether a point is
        # feasible (:meth:`feasible_at`, an anchored bin) never needs it
        self._nlp: tuple[dict[str, Any], dict[str, Any]] = (
            {"x": x, "f": f, "g": ca.vertcat(*g), "p": self.shift},
            opts,
        )
        self._solver: Any = None
        self.values = ca.Function("values", [x], [one_plus, one_minus, J])
        self.goal_values = (
            ca.Function("goal_values", [x], [ca.vertcat(*goal.logs(surrogates))])
            if goal is not None
            else None
        )
        self.cap_values = (
            ca.Function("cap_values", [x], [ca.vertcat(*cap.logs(surrogates))])
            if cap is not None
            else None
        )
        # the scan's values in one function (one controller response per point)
        extra = [ca.vertcat(*goal.logs(surrogates))] if goal is not None else []
        extra += [ca.vertcat(*cap.logs(surrogates))] if cap is not None else []
        self.scan_values = ca.Function("scan_values", [x], [one_plus, one_minus, J, *extra])
        self.noise_limit = noise_limit

    def scan_point(self, s: Any) -> tuple[float, float, float]:
        """(violation, objective surrogate, epigraph start) at scaled ``s``."""
        return self.scan_points([s])[0]

    def scan_points(self, points: Sequence[Any]) -> list[tuple[float, float, float]]:
        """:meth:`scan_point` of many points, the loop model evaluated for all in one call
        (``map``: the same function on each column, so the same numbers)."""
        if not points:
            return []
        X = np.array([[*s, *[0.0] * (self.nx - 2)] for s in points], dtype=float).T
        one_plus, one_minus, J, *extra = (np.array(v) for v in self.scan_values.map(len(points))(X))
        logs = extra.pop(0) if self.goal_values is not None else None
        caps = extra.pop(0) if self.cap_values is not None else None
        scores = []
        for k, s in enumerate(points):
            violation, f, t = self._score(
                s, one_plus[:, k], one_minus[:, k], J[:, k], None if logs is None else logs[:, k]
            )
            if caps is not None:  # an ε-constraint broken counts like a broken margin
                violation = max(violation, math.expm1(max(float(caps[:, k].max()), 0.0)))
            scores.append((violation, f, t))
        return scores

    def _score(
        self,
        s: Any,
        one_plus: FloatArray,
        one_minus: FloatArray,
        J: FloatArray,
        logs: FloatArray | None,
    ) -> tuple[float, float, float]:
        Ms = 1 / math.sqrt(one_plus.min())
        disk = float(np.min(2 * np.sqrt(one_plus / one_minus)))
        violation = max(Ms / self.spec.max_Ms - 1, self.spec.min_disk_margin / disk - 1, 0.0)
        if logs is not None and self.goal is not None:
            per_goal = self.goal.per_goal(logs)
            worst = float(max(per_goal))
            return violation, worst + _TIE * float(sum(per_goal)), worst
        t = math.log(J.max())
        u = self.lo + (self.hi - self.lo) * np.asarray(s)
        band = 0.5 * (u[0] + u[1])
        w = self.spec.mix_weight
        f = {"disturbance": t, "bandwidth": -band, "mix": (1 - w) * t - w * band}[
            self.spec.objective
        ]
        return violation, f, t

    def start(self, s: Any) -> FloatArray:
        """The NLP's start at scaled ``s``: the epigraph variables at their values there."""
        if self.goal_values is None:
            return np.array([*s, self.scan_point(s)[2]], dtype=float)
        logs = np.array(self.goal_values([*s, *[0.0] * (self.nx - 2)])).ravel()
        per_goal = self.goal.per_goal(logs) if self.goal is not None else []
        return np.array([*s, max(per_goal), *per_goal], dtype=float)

    def feasible_at(self, s: Any) -> bool:
        """Whether scaled ``s``, with the epigraph variables at their values there
        (:meth:`start`), meets every constraint of the NLP, its soft minima calibrated to the
        true minima at ``s`` (as :meth:`solve`'s second solve calibrates them at its first
        solution)."""
        x = self.start(s)
        shift = np.array(self.hard(x), dtype=float).ravel() - np.array(self.soft(x)).ravel()
        values = np.array(self.constraints(x, shift), dtype=float)
        return bool(np.all(values >= 0))

    @property
    def solver(self) -> Any:
        """The IPOPT solver of the NLP (``casadi.nlpsol``), made on first use."""
        if self._solver is None:
            nlp, opts = self._nlp
            self._solver = ca.nlpsol("tune", "ipopt", nlp, opts)
        return self._solver

    def solve(self, s: Any, calibrate: bool = True) -> tuple[FloatArray, str]:
        """IPOPT from scaled ``s``; with ``calibrate``, once more with the soft minima shifted
        to the true minima at the first solution (removes the log-sum-exp conservatism).  The
        second solve is skipped when no soft constraint is active at the first solution: a
        shift only relaxes inactive constraints, so the point stays a KKT point."""
        shift = np.zeros(self.nsoft)
        x: FloatArray = self.start(s)
        lbx = [0, 0, *[-ca.inf] * (self.nx - 2)]
        ubx = [1, 1, *[ca.inf] * (self.nx - 2)]
        for attempt in range(2 if calibrate else 1):
            res = self.solver(x0=x, p=shift, lbx=lbx, ubx=ubx, lbg=0, ubg=ca.inf)
            interrupt.check()  # IPOPT stops on Ctrl-C and returns as if done: not a result
            x = np.array(res["x"], dtype=float).ravel()
            soft = np.array(self.soft(x), dtype=float).ravel()
            if attempt == 0 and soft.min() > _ACTIVE:
                break
            shift = np.array(self.hard(x), dtype=float).ravel() - soft
        status = str(self.solver.stats()["return_status"])
        return x[:2], status

    def omega(self, s: Any) -> tuple[float, float]:
        u = self.lo + (self.hi - self.lo) * np.asarray(s)
        return float(math.exp(u[0])), float(math.exp(u[1]))

    def scaled(self, omega_C: float, omega_Q: float) -> tuple[float, float]:
        """The scaled point of ``(ω_C, ω_Q)``, clipped into the box."""
        u = (np.log([omega_C, omega_Q]) - self.lo) / (self.hi - self.lo)
        clipped = np.clip(u, 0.0, 1.0)
        return float(clipped[0]), float(clipped[1])
