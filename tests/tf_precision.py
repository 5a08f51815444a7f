"""Test helper: the digital loop as transfer functions in mpmath high precision (issue 3, item 7).

An independent route to the closed-loop poles of :func:`srcdob.loops.closed_loop` (digital):

* the ZOH plant from the *continuous* matrices of :func:`srcdob.plant.plant_matrices`, its
  matrix exponential taken in mpmath (``Φ``, ``Γ`` from ``expm([[A, B], [0, 0]] T_s)``), and the
  transfers ``T_M → θ_M, θ_L`` as ``C adj(zI − Φ) Γ / det(zI − Φ)`` by Faddeev–LeVerrier;
* the controller from the *blocks* of :func:`srcdob.digital.difference_equations` (velocity
  estimates, ``I_SRC``, ``C_FB``, ``Q``, the weights), combined by polynomial arithmetic with the
  denominators kept as products of known factors so that equal factors merge exactly (a
  least common denominator, no spurious pole-zero pairs), and the observer's implicit equation
  ``T_M = T' + Q(T_M + ω_Q p) − ω_Q p`` solved as ``T_M = T'/(1 − Q) − ω_Q p``;
* the closed-loop characteristic polynomial ``z^d D(z) d_K(z) − (k_M N_M + k_L N_L)`` (the loop
  ``T_M = K y``, ``y = P z^(−d) T_M``) and its roots by :func:`mpmath.polyroots`.

It shares no matrix with the state-space loop: only the float coefficients the drive would use
(block coefficients, gains) and the continuous plant matrices. Precision is
:data:`DIGITS` significant digits: the float64 polynomial route fails on these loops because
they cluster up to ~9 poles near ``z = 1`` (integrators, slow plant modes, the triple root at
``−ω_C`` mapped by ``exp(s T_s)``), whose polynomial coefficients cancel to far below 1e-16.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import mpmath
from mpmath import mp

from srcdob.controllers import Controller
from srcdob.digital import difference_equations
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import PLANT_INPUTS, PLANT_OUTPUTS, plant_matrices

__all__ = [
    "DIGITS",
    "Poly",
    "TFLoop",
    "controller_tf",
    "plant_tf",
    "polyval",
    "tf_loop",
]

DIGITS = 60

Poly = tuple[Any, ...]  # mpf coefficients, highest power of z first (mpmath's order)
Factor = Poly  # a monic factor of a denominator


def _trim(p: Iterable[Any]) -> Poly:
    """Drop leading exact zeros (keep at least one coefficient)."""
    q = list(p)
    while len(q) > 1 and q[0] == 0:
        q.pop(0)
    return tuple(q)


def _add(p: Poly, q: Poly) -> Poly:
    n = max(len(p), len(q))
    p2 = (mp.zero,) * (n - len(p)) + p
    q2 = (mp.zero,) * (n - len(q)) + q
    return _trim(a + b for a, b in zip(p2, q2, strict=True))


def _mul(p: Poly, q: Poly) -> Poly:
    out = [mp.zero] * (len(p) + len(q) - 1)
    for i, a in enumerate(p):
        for j, b in enumerate(q):
            out[i + j] += a * b
    return _trim(out)


def _scale(p: Poly, c: Any) -> Poly:
    return _trim(c * a for a in p)


def _power(p: Poly, k: int) -> Poly:
    out: Poly = (mp.one,)
    for _ in range(k):
        out = _mul(out, p)
    return out


def polyval(p: Poly, x: Any) -> Any:
    """``p(x)`` by Horner (mp arithmetic)."""
    acc = mp.zero
    for c in p:
        acc = acc * x + c
    return acc


def _from_z_inverse(b: list[float], a: list[float]) -> tuple[Poly, Poly]:
    """``b(z⁻¹)/a(z⁻¹)`` as polynomials in ``z`` (both multiplied by ``z^m``)."""
    m = max(len(b), len(a)) - 1
    num = [mp.mpf(c) for c in b] + [mp.zero] * (m + 1 - len(b))
    den = [mp.mpf(c) for c in a] + [mp.zero] * (m + 1 - len(a))
    return _trim(num), _trim(den)


def _factors(den: Poly) -> dict[Factor, int]:
    """A denominator as monic factors: powers of ``z`` split off exactly, then one linear
    factor or the rest as one factor (the blocks here have degree ≤ 2, so this is exact)."""
    lead = den[0]
    q = [c / lead for c in den]
    out: dict[Factor, int] = {}
    zeros = 0
    while len(q) > 1 and q[-1] == 0:
        q.pop()
        zeros += 1
    if zeros:
        out[(mp.one, mp.zero)] = zeros
    if len(q) > 1:
        out[tuple(q)] = 1
    return out


@dataclass(frozen=True)
class _Signal:
    """A signal ``(Σ_i num[i] u_i) / Π f^k`` of the inputs ``u_i`` (θ_M, θ_L), the denominator
    kept factored (``den``: factor → multiplicity) so that sums use the least common one."""

    num: Mapping[str, Poly]
    den: Mapping[Factor, int] = field(default_factory=dict)

    def times(self, c: Any) -> _Signal:
        return _Signal({k: _scale(v, mp.mpf(c)) for k, v in self.num.items()}, self.den)

    def through(self, num: Poly, den: Poly) -> _Signal:
        """The signal filtered by ``num/den``."""
        merged = dict(self.den)
        for f, k in _factors(den).items():
            merged[f] = merged.get(f, 0) + k
        lead = den[0]
        return _Signal({k: _scale(_mul(v, num), 1 / lead) for k, v in self.num.items()}, merged)

    def __add__(self, other: _Signal) -> _Signal:
        den = {
            f: max(self.den.get(f, 0), other.den.get(f, 0)) for f in set(self.den) | set(other.den)
        }
        num: dict[str, Poly] = {}
        for part in (self, other):
            extra: Poly = (mp.one,)
            for f, k in den.items():
                extra = _mul(extra, _power(f, k - part.den.get(f, 0)))
            for name, p in part.num.items():
                num[name] = _add(num.get(name, (mp.zero,)), _mul(p, extra))
        return _Signal(num, den)

    def denominator(self) -> Poly:
        out: Poly = (mp.one,)
        for f, k in sorted(self.den.items()):
            out = _mul(out, _power(f, k))
        return out


def _linear(terms: Iterable[tuple[float, _Signal]]) -> _Signal:
    total: _Signal | None = None
    for c, s in terms:
        total = s.times(c) if total is None else total + s.times(c)
    if total is None:
        raise ValueError("empty combination")
    return total


def controller_tf(ctrl: Controller, impl: Implementation) -> tuple[Poly, Poly, Poly]:
    """``(k_M, k_L, d_K)``: the computed torque ``T_M = (k_M θ_M + k_L θ_L)/d_K`` (reference
    zero, delay excluded), from the blocks of :func:`difference_equations` (call inside
    ``mp.workdps``)."""
    de = difference_equations(ctrl, impl)
    blocks = de["blocks"]

    def block(name: str, signal: _Signal) -> _Signal:
        return signal.through(*_from_z_inverse(blocks[name]["b"], blocks[name]["a"]))

    signals = {
        "theta_M": _Signal({"theta_M": (mp.one,), "theta_L": (mp.zero,)}),
        "theta_L": _Signal({"theta_M": (mp.zero,), "theta_L": (mp.one,)}),
    }
    signals["e_M"] = signals["theta_M"].times(-1)  # e_M = n r − θ_M with r = 0
    signals["e_L"] = signals["theta_L"].times(-1)
    if de["integrator_weights"]:  # (β e_M + δ e_L)/s of eq. (12), forward Euler
        e_I = _linear((w, signals[k]) for k, w in de["integrator_weights"].items())
        signals["I_SRC"] = block("I_SRC", e_I)
    e_SRC = _linear((w, signals[k]) for k, w in de["error_weights"].items() if w)
    T_fb = block("C_FB", e_SRC)
    if "Q" not in blocks:
        T_M = T_fb
    else:
        for name in ("omega_M_hat", "omega_L_hat"):
            if name in blocks:
                signals[name] = block(name, signals[blocks[name]["input"]])
        p = _linear((w, signals[k]) for k, w in de["momentum_weights"].items() if w)
        q_num, q_den = _from_z_inverse(blocks["Q"]["b"], blocks["Q"]["a"])
        # T_M = T' + Q(T_M + ω_Q p) − ω_Q p  ⇔  T_M = T'/(1 − Q) − ω_Q p
        T_M = T_fb.through(q_den, _add(q_den, _scale(q_num, -1))) + p.times(-de["observer_gain"])
    return T_M.num["theta_M"], T_M.num["theta_L"], T_M.denominator()


def _expm_zoh(A: Any, b: Any, Ts: Any) -> tuple[Any, Any]:
    nx = A.rows
    M = mp.zeros(nx + 1, nx + 1)
    for i in range(nx):
        for j in range(nx):
            M[i, j] = A[i, j] * Ts
        M[i, nx] = b[i] * Ts
    E = mp.expm(M)
    Phi = mp.matrix(nx, nx)
    Gamma = mp.matrix(nx, 1)
    for i in range(nx):
        for j in range(nx):
            Phi[i, j] = E[i, j]
        Gamma[i] = E[i, nx]
    return Phi, Gamma


def plant_tf(p: TwoInertiaParams, sample_time: float) -> tuple[Poly, Poly, Poly]:
    """``(N_M, N_L, D)``: the ZOH plant ``T_M → θ_M = N_M/D``, ``T_M → θ_L = N_L/D`` with
    ``D = det(zI − Φ)`` monic (Faddeev–LeVerrier; call inside ``mp.workdps``)."""
    A_f, B_f, C_f = plant_matrices(p)
    A = mp.matrix(A_f.tolist())
    b = mp.matrix(B_f[:, PLANT_INPUTS.index("T_M")].tolist())
    Phi, Gamma = _expm_zoh(A, b, mp.mpf(sample_time))
    n = Phi.rows
    rows = {
        name: mp.matrix([C_f[PLANT_OUTPUTS.index(name)].tolist()])
        for name in ("theta_M", "theta_L")
    }
    # adj(zI − Φ) = Σ_k M_k z^(n−k), det(zI − Φ) = Σ c_j z^j (Faddeev–LeVerrier)
    Mk = mp.eye(n)
    char = [mp.one]
    nums: dict[str, list[Any]] = {name: [] for name in rows}
    for k in range(1, n + 1):
        for name, c in rows.items():
            nums[name].append((c * Mk * Gamma)[0])
        AM = Phi * Mk
        ck = -sum(AM[i, i] for i in range(n)) / k
        char.append(ck)
        Mk = AM + ck * mp.eye(n)
    return _trim(nums["theta_M"]), _trim(nums["theta_L"]), tuple(char)


@dataclass(frozen=True)
class TFLoop:
    """The closed-loop characteristic polynomial (``char``, mp coefficients, highest first) and
    its roots (``roots``, mpc), with the Durand–Kerner error estimate ``root_error``."""

    char: Poly
    roots: tuple[Any, ...]
    root_error: Any

    @property
    def max_abs(self) -> float:
        return float(max(abs(r) for r in self.roots))

    @property
    def is_stable(self) -> bool:
        return bool(max(abs(r) for r in self.roots) < 1)

    def roots_complex(self) -> list[complex]:
        return [complex(r) for r in self.roots]


def tf_loop(
    ctrl: Controller, p: TwoInertiaParams, impl: Implementation, digits: int = DIGITS
) -> TFLoop:
    """The digital loop of ``ctrl`` on the true plant ``p`` by transfer functions at ``digits``
    significant digits (see the module docstring)."""
    with mp.workdps(digits):
        N_M, N_L, D = plant_tf(p, impl.sample_time)
        k_M, k_L, d_K = controller_tf(ctrl, impl)
        delay: Poly = (mp.one,) + (mp.zero,) * impl.delay_samples
        # T = z^(−d) (k_M N_M + k_L N_L)/(d_K D) T  ⇒  z^d d_K D − (k_M N_M + k_L N_L) = 0
        char = _add(_mul(delay, _mul(d_K, D)), _scale(_add(_mul(k_M, N_M), _mul(k_L, N_L)), -1))
        coeffs = list(char)
        zeros = 0
        while len(coeffs) > 1 and coeffs[-1] == 0:  # exact roots at z = 0
            coeffs.pop()
            zeros += 1
        roots: list[Any] = [mp.mpc(0)] * zeros
        error = mp.zero
        if len(coeffs) > 1:
            found, error = mpmath.polyroots(coeffs, maxsteps=400, extraprec=4 * digits, error=True)
            roots += list(found)
        return TFLoop(char, tuple(roots), error)
