"""Closed loops and loop transfers of a controller on a (true) plant, continuous or digital.

The digital loop is the ZOH plant at ``T_s`` (disturbances held over a sample too), the digital
controller of :mod:`srcdob.digital` and ``delay_samples`` delay states between the computed and
the applied torque. The ideal loop is the continuous plant with the ideal controller.

Closed-loop signals (:attr:`ClosedLoop.system`):

* inputs ``r`` (load-angle reference θ_L^ref; the motor reference is ``n r``), ``d_M``, ``d_L``
  and, for the ideal loop only, ``r_dot`` (the reference derivative used by the PID derivative;
  :meth:`ClosedLoop.freqresp` folds it in as ``jω r``);
* outputs ``theta_M``, ``theta_L``, ``omega_M``, ``omega_L`` (true plant signals), ``T_M``
  (torque applied to the plant), ``u_M = T_M − d_M`` (total motor torque; ``d_M → u_M`` is the
  motor-side sensitivity of Fig. 9), ``u_L = n K (θ_M − n θ_L) − d_L`` (total load torque
  besides damping; ``d_L → u_L`` is the load-side sensitivity of Fig. 10), ``e_L = r − θ_L``,
  ``e_M = n r − θ_M``, ``e_SRC`` (the PID's error), ``d_hat`` (observer types) and, for the digital
  loop, ``T_M_cmd`` (the torque computed at the sample, before the delay).

The loop transfer ``L`` is broken at the plant input (motor torque) with the sign that makes
``S = 1/(1 + L)`` the sensitivity at that point.
"""

from __future__ import annotations

import cmath
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
from numpy.typing import ArrayLike, NDArray

from srcdob.controllers import Controller
from srcdob.digital import ControllerParameters, controller_ss
from srcdob.errors import InputError
from srcdob.frequency import controller_response, frequency_variable
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import StateSpace, plant_ss, sampled_plant

__all__ = [
    "FIXED_MODE_TOL",
    "ClosedLoop",
    "Mode",
    "closed_loop",
    "fixed_poles",
    "interconnect",
    "loop_response",
    "loop_transfer",
    "plant_response",
]


@dataclass(frozen=True)
class Mode:
    """A pole as a mode: ``pole`` in the s-plane (discrete poles mapped by ``log(z)/T_s``;
    ``z`` keeps the z-plane pole, ``None`` for continuous), natural ``frequency`` ``|s|`` in
    rad/s, ``damping`` ratio ``−Re s/|s|`` and ``decay_rate`` ``−Re s`` in 1/s. A pole at
    ``z = 0`` (a pure delay) has ``pole = −inf``, infinite frequency and decay, damping 1."""

    pole: complex
    frequency: float
    damping: float
    decay_rate: float
    z: complex | None = None

    @classmethod
    def from_pole(cls, pole: complex, dt: float | None = None) -> Mode:
        if dt is None:
            s, z = complex(pole), None
        else:
            z = complex(pole)
            if abs(z) < 1e-300:
                return cls(complex(-math.inf), math.inf, 1.0, math.inf, z)
            s = cmath.log(z) / dt
        w = abs(s)
        damping = -s.real / w if w > 0 else 1.0
        return cls(s, w, damping, -s.real, z)


def _rows(n: int, offset: int, size: int) -> NDArray[np.float64]:
    block = np.zeros((n, size))
    block[:, offset : offset + n] = np.eye(n)
    return block


def interconnect(
    plant: StateSpace,
    ctrl: StateSpace,
    p: TwoInertiaParams,
    delay: int,
    closed: bool,
    *,
    noise: bool = False,
) -> StateSpace:
    """Plant, controller and a ``delay``-sample shift register, loop closed or broken at the
    plant input (then the external input ``u`` replaces the applied torque, output ``L``).

    ``plant``: :func:`srcdob.plant.plant_ss` of ``p`` (ideal loop) or its ZOH
    (:func:`srcdob.plant.sampled_plant`, digital loop); ``ctrl``:
    :func:`srcdob.digital.controller_ss` without the delay (``extra_outputs=True`` for the
    closed loop's ``e_SRC`` and ``d_hat``).  :func:`closed_loop` and :func:`loop_transfer` are
    this with the plant and controller built for you; the tuner calls it directly to reuse a
    controller over many plant samples. ``noise`` (closed loop) adds the inputs ``n_M``,
    ``n_L``: measurement noise added to the angles the controller samples (the encoders'
    quantisation), not to the plant's.
    """
    nxp, nxc = plant.A.shape[0], ctrl.A.shape[0]
    nX = nxp + nxc + delay
    externals = (["r", "d_M", "d_L"] + ["r_dot"] * ("r_dot" in ctrl.inputs)) if closed else ["u"]
    if closed and noise:
        externals += ["n_M", "n_L"]
    N = nX + len(externals)
    Xp, Xc, W = _rows(nxp, 0, N), _rows(nxc, nxp, N), _rows(delay, nxp + nxc, N)
    V = {name: _rows(len(externals), nX, N)[i] for i, name in enumerate(externals)}
    zero = np.zeros(N)
    Yp = plant.C @ Xp  # the plant has no feedthrough
    sensed = {"theta_M": V.get("n_M", zero), "theta_L": V.get("n_L", zero)}
    Uc = np.array(
        [
            Yp[plant.outputs.index(name)] + sensed.get(name, zero)
            if name in plant.outputs
            else V.get(name, zero)
            for name in ctrl.inputs
        ]
    )
    Yc = ctrl.C @ Xc + ctrl.D @ Uc
    T_cmd = Yc[0]
    T_app = W[delay - 1] if delay else T_cmd
    # closed: the applied torque and the disturbances; open: the external torque u
    Up = np.array([T_app, V["d_M"], V["d_L"]] if closed else [V["u"], zero, zero])
    nxt = [plant.A @ Xp + plant.B @ Up, ctrl.A @ Xc + ctrl.B @ Uc]
    if delay:
        nxt.append(np.vstack([T_cmd, W[:-1]]))
    M = np.vstack(nxt).reshape(nX, N)
    states = plant.states + ctrl.states + tuple(f"T_M_delay{i + 1}" for i in range(delay))
    if closed:
        th_M, th_L = Yp[plant.outputs.index("theta_M")], Yp[plant.outputs.index("theta_L")]
        outputs = {name: Yp[i] for i, name in enumerate(plant.outputs)}
        outputs |= {
            "T_M": T_app,
            "u_M": T_app - V["d_M"],
            "u_L": p.n * p.K * (th_M - p.n * th_L) - V["d_L"],
            "e_L": V["r"] - th_L,
            "e_M": p.n * V["r"] - th_M,
        }
        outputs |= {name: Yc[i] for i, name in enumerate(ctrl.outputs) if i > 0}
        if plant.dt is not None:
            outputs["T_M_cmd"] = T_cmd
    else:
        outputs = {"L": -T_app}
    Y = np.array(list(outputs.values())).reshape(len(outputs), N)
    return StateSpace(
        M[:, :nX],
        M[:, nX:],
        Y[:, :nX],
        Y[:, nX:],
        plant.dt,
        tuple(externals),
        tuple(outputs),
        states,
    )


def _plant_for(p: TwoInertiaParams, impl: Implementation | None) -> StateSpace:
    return plant_ss(p) if impl is None else sampled_plant(p, impl.sample_time)


@lru_cache(maxsize=1024)
def _plant_poles(plant: TwoInertiaParams) -> NDArray[np.complex128]:
    """The continuous plant's poles, cached (read-only)."""
    poles = plant_ss(plant).poles()
    poles.setflags(write=False)
    return poles


# relative distance in the s-plane under which a closed-loop pole counts as the plant's own
FIXED_MODE_TOL = 1e-2


def fixed_poles(
    poles: ArrayLike, plant: TwoInertiaParams, dt: float | None, tol: float = FIXED_MODE_TOL
) -> NDArray[np.complex128]:
    """The closed-loop ``poles`` (z-plane when ``dt`` is given) that lie within ``tol``
    (relative, in the s-plane) of a pole of the continuous ``plant``.

    A digital loop's poles are mapped by ``s = ln z / T_s`` (poles at ``z = 0``, pure delays,
    never match); comparing them with the continuous plant poles ``p`` is comparing ``z`` with
    ``exp(p T_s)``, the poles of the ZOH plant, on a scale that does not depend on ``T_s``.
    """
    z = np.asarray(poles, dtype=complex).ravel()
    open_poles = _plant_poles(plant)
    scale = tol * np.maximum(np.abs(open_poles), 1e-12)
    keep = []
    for pole in z:
        if dt is None:
            s = pole
        elif abs(pole) < 1e-300:
            continue
        else:
            s = cmath.log(pole) / dt
        if np.any(np.abs(open_poles - s) <= scale):
            keep.append(pole)
    return np.asarray(keep, dtype=complex)


@dataclass(frozen=True)
class ClosedLoop:
    """A controller closed around a true plant (signals: see the module docstring)."""

    system: StateSpace
    controller: Controller
    plant: TwoInertiaParams
    impl: Implementation | None

    @property
    def poles(self) -> NDArray[np.complex128]:
        return self.system.poles()

    @property
    def is_stable(self) -> bool:
        return self.system.is_stable()

    def modes(self) -> list[Mode]:
        """The closed-loop poles as modes, sorted by frequency then by imaginary part."""
        modes = [Mode.from_pole(pole, self.system.dt) for pole in self.poles]
        return sorted(modes, key=lambda m: (m.frequency, m.pole.imag))

    def fixed_modes(self, tol: float = FIXED_MODE_TOL) -> list[Mode]:
        """Closed-loop modes within ``tol`` (relative, s-plane) of a plant pole: modes the
        controller does not move, e.g. the resonance pair that SRC cancels from its apparent
        plant (eq. (13)) instead of damping it (:func:`fixed_poles`).

        Default 1 %: under SRC on its nominal plant the pair moves by ~5e-5 (ideal loop) and
        ~5e-4 (digital loop: sampling, delay) relative to its modulus, while a mode the
        feedback really acts on moves by several per cent (3–18 % for the knee's resonance
        at J_L = 0.5–3 J_Ln under SRC, more under PID+DOB).
        """
        fixed = fixed_poles(self.poles, self.plant, self.system.dt, tol)
        return sorted(
            (Mode.from_pole(pole, self.system.dt) for pole in fixed),
            key=lambda m: (m.frequency, m.pole.imag),
        )

    def freqresp(self, omega: ArrayLike, input: str, output: str) -> NDArray[np.complex128]:
        """Closed-loop frequency response from one input to one output, shape ``(n_freq,)``.

        For the ideal loop the input ``r`` includes its derivative channel (``r_dot = jω r``).
        """
        w = np.asarray(omega, dtype=float)
        if input == "r" and "r_dot" in self.system.inputs:
            H = self.system.select(["r", "r_dot"], [output]).freqresp(w)
            return np.asarray(H[0, 0] + 1j * w * H[0, 1])
        return np.asarray(self.system.select([input], [output]).freqresp(w)[0, 0])


def closed_loop(
    ctrl: Controller, plant: TwoInertiaParams, impl: Implementation | None
) -> ClosedLoop:
    """The closed loop of ``ctrl`` (designed on its nominal plant) around the true ``plant``;
    digital with ``impl``, ideal continuous with ``None``."""
    if not isinstance(plant, TwoInertiaParams):
        raise InputError("plant", plant, "must be TwoInertiaParams")
    delay = impl.delay_samples if impl is not None else 0
    system = interconnect(
        _plant_for(plant, impl),
        controller_ss(ctrl, impl, extra_outputs=True),
        plant,
        delay,
        closed=True,
    )
    return ClosedLoop(system, ctrl, plant, impl)


def loop_transfer(
    ctrl: Controller, plant: TwoInertiaParams, impl: Implementation | None
) -> StateSpace:
    """SISO loop transfer ``L`` from ``u`` (the torque at the plant input) to ``L``, broken at
    the plant input with reference and disturbances zero; ``S = 1/(1 + L)``."""
    delay = impl.delay_samples if impl is not None else 0
    return interconnect(_plant_for(plant, impl), controller_ss(ctrl, impl), plant, delay, False)


_Poly = list[NDArray[np.float64]]  # coefficients, ascending powers, one value per plant


def _padd(*polys: _Poly) -> _Poly:
    out: list[Any] = [0.0] * max(len(p) for p in polys)
    for p in polys:
        for i, c in enumerate(p):
            out[i] = out[i] + c
    return out


def _pmul(p: _Poly, q: _Poly) -> _Poly:
    out: list[Any] = [0.0] * (len(p) + len(q) - 1)
    for i, a in enumerate(p):
        for j, b in enumerate(q):
            out[i + j] = out[i + j] + a * b
    return out


def _expm1(M: NDArray[np.float64]) -> NDArray[np.float64]:
    """``expm(M) − I`` of a stack of matrices, without the cancellation of forming ``expm``
    first: scaled by ``2^−s`` to norm ≤ ½, a degree-18 Taylor polynomial of ``e^x − 1``
    (truncation below 1e-22) and ``s`` squarings ``F ← 2F + F²`` (``(I + F)² − I``).

    No balancing: in the coordinates of :func:`_plant_polynomials` the entries are of
    comparable size, and balancing (tried) changed the error against 50-digit mpmath by less
    than a factor 10 either way, on the knee family and on random plants."""
    N = M.shape[1]
    B = M
    norms = np.abs(B).sum(axis=2).max(axis=1)
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.5))).astype(int)
    B = B / (2.0**squarings)[:, None, None]
    eye = np.eye(N)
    G = np.broadcast_to(eye, B.shape).copy()
    for k in range(18, 1, -1):  # Horner: (e^x − 1)/x = I + x/2 (I + x/3 (I + ...))
        G = eye + (B @ G) / k
    F = B @ G
    for i in range(int(squarings.max(initial=0))):
        todo = squarings > i
        F[todo] = 2 * F[todo] + F[todo] @ F[todo]
    return np.asarray(F, dtype=float)


@dataclass(frozen=True)
class _PlantPolynomials:
    """The responses ``T_M → θ_M, θ_L`` of many plants as ratios of polynomials in
    ``w = z − 1`` (ZOH plant) or ``w = s`` (continuous), coefficients ascending, one value per
    plant: ``θ_M/T_M = num_M(w)/den(w)``, ``θ_L/T_M = num_L(w)/den(w)``."""

    num_M: _Poly
    num_L: _Poly
    den: _Poly

    @staticmethod
    def variable(omega: NDArray[np.float64], sample_time: float | None) -> NDArray[np.complex128]:
        """``w`` at the angular frequencies: ``e^{jωT_s} − 1`` (by ``expm1``, exact near
        ``z = 1``) or ``jω``."""
        if sample_time is None:
            return np.asarray(1j * omega)
        return np.asarray(np.expm1(1j * omega * sample_time))

    @staticmethod
    def horner(p: _Poly, w: NDArray[np.complex128]) -> NDArray[np.complex128]:
        """``p(w)`` for every plant (rows) and frequency (columns), in place."""
        acc = np.empty((p[0].shape[0], w.size), dtype=complex)
        acc[...] = p[-1][:, None]
        for c in p[-2::-1]:
            acc *= w[None, :]
            acc += c.astype(complex)[:, None]
        return acc


def _plant_polynomials(
    plants: Sequence[TwoInertiaParams], sample_time: float | None
) -> _PlantPolynomials:
    """:class:`_PlantPolynomials` of the plants (ZOH at ``sample_time``, or continuous).

    Coordinates ``x = (q, θ_L, ω_M, ω_L)`` with the spring deflection ``q = θ_M − n θ_L``, so
    that no state depends on ``θ_L`` and the rigid-body integrator is exact: the ``θ_L``
    column of ``A`` is zero, hence that of ``F = Φ − I`` too.  The ZOH gives ``F`` and ``Γ``
    from ``expm1([[A, b], [0, 0]] T_s)`` (:func:`_expm1`); ``(zI − Φ) x = Γ`` is
    ``(w I − F) x = Γ``, ``w = z − 1``, a form without the cancellation of ``z − Φ_ii`` near
    ``z = 1``.  With angles ``a = (q, θ_L)`` and velocities ``v`` (``F_av ≈ T_s [[1, −n],
    [0, 1]]``, invertible, ``G = F_av⁻¹``), the angle rows give ``v = G((wI − F_aa) a − Γ_a)``
    and the velocity rows then ``R(w) a = Γ_v + (wI − F_vv) G Γ_a`` with
    ``R = (wI − F_vv) G (wI − F_aa) − F_va`` — the discrete analogue of the second-order form
    ``(M s² + B s + K) θ = b T`` — whose ``θ_L`` column is exactly ``w (wI − F_vv) G e_θL``.
    Cramer's rule on this 2 × 2 system gives every response as polynomials of degree ≤ 4 in
    ``w`` (continuous: ``F = A``, ``Γ = b``, ``w = s``).
    """
    nv = len(plants)
    A = np.zeros((nv, 4, 4))
    b = np.zeros((nv, 4))
    n = np.array([p.n for p in plants], dtype=float)
    for k, p in enumerate(plants):
        A[k, 0, 2], A[k, 0, 3], A[k, 1, 3] = 1.0, -p.n, 1.0  # q̇ = ω_M − n ω_L, θ̇_L = ω_L
        A[k, 2, 0], A[k, 2, 2] = -p.K / p.J_M, -p.B_M / p.J_M
        A[k, 3, 0], A[k, 3, 3] = p.n * p.K / p.J_L, -p.B_L / p.J_L
        b[k, 2] = 1.0 / p.J_M
    if sample_time is None:
        F, Gam = A, b
    else:
        M = np.zeros((nv, 5, 5))
        M[:, :4, :4], M[:, :4, 4] = A * sample_time, b * sample_time
        E = _expm1(M)
        F, Gam = E[:, :4, :4], E[:, :4, 4]
    Fav, Fva, Fvv = F[:, :2, 2:], F[:, 2:, :2], F[:, 2:, 2:]
    det = Fav[:, 0, 0] * Fav[:, 1, 1] - Fav[:, 0, 1] * Fav[:, 1, 0]
    G = (
        np.stack(
            [
                np.stack([Fav[:, 1, 1], -Fav[:, 0, 1]], 1),
                np.stack([-Fav[:, 1, 0], Fav[:, 0, 0]], 1),
            ],
            1,
        )
        / det[:, None, None]
    )
    m = G[:, :, 1]  # G e_θL
    k = np.einsum("vij,vj->vi", G, Gam[:, :2])  # G Γ_a
    h = np.einsum("vij,vj->vi", G, F[:, :2, 0])  # G F_aa e_q
    one = np.ones(nv)
    u = [[[-Fvv[:, 0, 0], one], [-Fvv[:, 0, 1]]], [[-Fvv[:, 1, 0]], [-Fvv[:, 1, 1], one]]]
    c = [[-h[:, 0], G[:, 0, 0]], [-h[:, 1], G[:, 1, 0]]]  # G (w e_q − F_aa e_q)
    Rt = [_padd(_pmul(u[i][0], [m[:, 0]]), _pmul(u[i][1], [m[:, 1]])) for i in range(2)]
    R0 = [_padd(_pmul(u[i][0], c[0]), _pmul(u[i][1], c[1]), [-Fva[:, i, 0]]) for i in range(2)]
    r = [
        _padd([Gam[:, 2 + i]], _pmul(u[i][0], [k[:, 0]]), _pmul(u[i][1], [k[:, 1]]))
        for i in range(2)
    ]
    neg = [-1.0 * one]
    D = _padd(_pmul(R0[0], Rt[1]), _pmul(neg, _pmul(Rt[0], R0[1])))
    N_q = _padd(_pmul(Rt[1], r[0]), _pmul(neg, _pmul(Rt[0], r[1])))
    N_L = _padd(_pmul(R0[0], r[1]), _pmul(neg, _pmul(R0[1], r[0])))
    w = [0.0 * one, one]
    return _PlantPolynomials(
        num_M=[np.asarray(x, dtype=float) for x in _padd(_pmul(w, N_q), _pmul([n], N_L))],
        num_L=[np.asarray(x, dtype=float) for x in N_L],
        den=[np.asarray(x, dtype=float) for x in _pmul(w, D)],
    )


def plant_response(
    plants: Sequence[TwoInertiaParams],
    omega: ArrayLike,
    impl: Implementation | None,
    outputs: Sequence[str] = ("theta_M", "theta_L"),
) -> NDArray[np.complex128]:
    """Responses from ``T_M`` to ``outputs`` (``theta_M``, ``theta_L``) of many plants at
    once, ``(n_plants, n_out, n_freq)``: the ZOH plants with ``impl``, else the continuous ones.

    Equal to the state-space responses (:func:`srcdob.plant.sampled_plant`) up to rounding, but
    more accurate: against 50-digit mpmath (exact physics of the parameters) the knee family is
    right to ~6e-11 relative at every frequency from 0.01 rad/s to Nyquist (worst at
    ``z = −1``, where the ZOH zero near −1 makes ``θ_M`` small by cancellation: the error is
    that of ``Γ``'s rounding, ``|Γ_q| ε / |θ_M(−1)|``), the continuous plants to ~1e-15 — see
    :func:`_plant_polynomials` for the formulation.  (The previous route, a complex Schur
    form and back substitution, was normwise backward stable only: the unitary basis mixes the
    tiny ``θ_L`` state with the others, 3.8e-6 at ``z = −1`` and 5.7e-5 in ``θ_L``.)  Limit: a
    motor without damping (``B_M = 0``) puts the ZOH zero within ~1e-12 of ``z = −1``, where
    ``θ_M(−1) ≈ 4e-16`` is then right to ~4e-5 relative only (4e-5·4e-16 absolute).
    """
    w = np.asarray(omega, dtype=float)
    for name in outputs:
        if name not in ("theta_M", "theta_L"):
            raise InputError("outputs", name, "plant_response gives theta_M and theta_L")
    Ts = impl.sample_time if impl is not None else None
    polys = _polynomials(plants, Ts)
    x = polys.variable(w, Ts)
    inv = 1.0 / polys.horner(polys.den, x)
    H = np.empty((len(plants), len(outputs), w.size), dtype=complex)
    for o, name in enumerate(outputs):
        H[:, o] = polys.horner(polys.num_M if name == "theta_M" else polys.num_L, x)
        H[:, o] *= inv
    return H


@lru_cache(maxsize=1024)
def _one_plant_polynomials(p: TwoInertiaParams, sample_time: float | None) -> _PlantPolynomials:
    """:func:`_plant_polynomials` of one plant, cached (robustness asks for the same plant
    samples design after design; the arrays are never written to)."""
    return _plant_polynomials([p], sample_time)


def _polynomials(
    plants: Sequence[TwoInertiaParams], sample_time: float | None
) -> _PlantPolynomials:
    if len(plants) == 1:
        return _one_plant_polynomials(plants[0], sample_time)
    return _plant_polynomials(plants, sample_time)


def loop_response(
    ctrl: Controller | ControllerParameters,
    plants: Sequence[TwoInertiaParams],
    omega: ArrayLike,
    impl: Implementation | None,
) -> NDArray[np.complex128]:
    """``L`` at the plant input (r = 0, d = 0) for many plant variants at once, shape
    ``(n_plants, n_freq)``: the controller's frequency model
    (:func:`srcdob.frequency.controller_response`, computed once; ``ctrl`` may be given as its
    :class:`srcdob.digital.ControllerParameters` for ``impl``) times the plants' responses
    (the polynomials of :func:`plant_response`).  Equals :func:`loop_transfer` evaluated plant
    by plant."""
    w = np.asarray(omega, dtype=float)
    Ts = impl.sample_time if impl is not None else None
    par = ctrl if isinstance(ctrl, ControllerParameters) else ControllerParameters.of(ctrl, impl)
    if par.sample_time != Ts:
        raise InputError("ctrl", par.name, "parameters of another implementation")
    K_M, K_L = controller_response(par, frequency_variable(w, Ts))
    polys = _polynomials(plants, Ts)
    x = polys.variable(w, Ts)
    L = polys.horner(polys.num_M, x)
    L *= -np.asarray(K_M)[None, :]
    theta_L = polys.horner(polys.num_L, x)
    theta_L *= np.asarray(K_L)[None, :]
    L -= theta_L
    L /= polys.horner(polys.den, x)
    return L
