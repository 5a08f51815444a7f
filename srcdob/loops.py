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

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike, NDArray

from srcdob.controllers import Controller
from srcdob.digital import controller_ss
from srcdob.errors import InputError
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
    plant: StateSpace, ctrl: StateSpace, p: TwoInertiaParams, delay: int, closed: bool
) -> StateSpace:
    """Plant, controller and a ``delay``-sample shift register, loop closed or broken at the
    plant input (then the external input ``u`` replaces the applied torque, output ``L``).

    ``plant``: :func:`srcdob.plant.plant_ss` of ``p`` (ideal loop) or its ZOH
    (:func:`srcdob.plant.sampled_plant`, digital loop); ``ctrl``:
    :func:`srcdob.digital.controller_ss` without the delay (``extra_outputs=True`` for the
    closed loop's ``e_SRC`` and ``d_hat``).  :func:`closed_loop` and :func:`loop_transfer` are
    this with the plant and controller built for you; the tuner calls it directly to reuse a
    controller over many plant samples.
    """
    nxp, nxc = plant.A.shape[0], ctrl.A.shape[0]
    nX = nxp + nxc + delay
    externals = (["r", "d_M", "d_L"] + ["r_dot"] * ("r_dot" in ctrl.inputs)) if closed else ["u"]
    N = nX + len(externals)
    Xp, Xc, W = _rows(nxp, 0, N), _rows(nxc, nxp, N), _rows(delay, nxp + nxc, N)
    V = {name: _rows(len(externals), nX, N)[i] for i, name in enumerate(externals)}
    zero = np.zeros(N)
    Yp = plant.C @ Xp  # the plant has no feedthrough
    Uc = np.array(
        [
            Yp[plant.outputs.index(name)] if name in plant.outputs else V.get(name, zero)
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
    open_poles = plant_ss(plant).poles()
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


def _measured(impl: Implementation | None) -> tuple[str, ...]:
    return (
        ("theta_M", "theta_L") if impl is not None else ("theta_M", "theta_L", "omega_M", "omega_L")
    )


def _zoh_batch(
    A: NDArray[np.float64], b: NDArray[np.float64], Ts: float
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """ZOH of a stack of single-input systems: ``expm([[A, b], [0, 0]] T_s)`` for all at once,
    by scaling and squaring a degree-18 Taylor polynomial (truncation below 1e-22 once scaled
    to norm ½), so many small matrices do not pay one scipy call each."""
    nv, nx = b.shape
    M = np.zeros((nv, nx + 1, nx + 1))
    M[:, :nx, :nx], M[:, :nx, nx] = A * Ts, b * Ts
    # balance each matrix first (as plant.zoh does): exact powers-of-two similarity that keeps
    # the small load-angle entries accurate and lowers the norm (fewer squarings)
    scale = np.array(
        [scipy.linalg.matrix_balance(m, permute=False, separate=True)[1][0] for m in M]
    )
    M = M / scale[:, :, None] * scale[:, None, :]
    norms = np.abs(M).sum(axis=2).max(axis=1)
    squarings = np.maximum(0, np.ceil(np.log2(np.maximum(norms, 1e-300) / 0.5))).astype(int)
    M = M / (2.0**squarings)[:, None, None]
    E = np.broadcast_to(np.eye(nx + 1), M.shape).copy()
    for k in range(18, 0, -1):  # Horner: I + M/1 (I + M/2 (I + ...))
        E = np.eye(nx + 1) + (M @ E) / k
    for i in range(int(squarings.max(initial=0))):
        todo = squarings > i
        E[todo] = E[todo] @ E[todo]
    E = E * scale[:, :, None] / scale[:, None, :]
    return E[:, :nx, :nx], E[:, :nx, nx]


def plant_response(
    plants: Sequence[TwoInertiaParams],
    omega: ArrayLike,
    impl: Implementation | None,
    outputs: Sequence[str] = ("theta_M", "theta_L"),
) -> NDArray[np.complex128]:
    """Responses from ``T_M`` to ``outputs`` of many plants at once, ``(n_plants, n_out, n_freq)``.

    Per plant: the (ZOH) matrices and their complex Schur form ``A = U T Uᴴ``; then, for all
    plants and frequencies at once, a back substitution with the triangular ``xI − T``
    (backward stable, unlike a sum of partial fractions, which loses the small high-frequency
    responses of the load angle to cancellation).
    """

    from srcdob.plant import PLANT_OUTPUTS, plant_matrices

    w = np.asarray(omega, dtype=float)
    idx = [PLANT_OUTPUTS.index(name) for name in outputs]
    nv, nx = len(plants), 4
    T = np.empty((nv, nx, nx), dtype=complex)
    g = np.empty((nv, nx), dtype=complex)
    cu = np.empty((nv, len(idx), nx), dtype=complex)
    mats = [plant_matrices(p) for p in plants]
    A = np.array([m[0] for m in mats])
    b = np.array([m[1][:, 0] for m in mats])
    C = mats[0][2][idx]  # the same output map for every plant
    if impl is not None:
        A, b = _zoh_batch(A, b, impl.sample_time)
    for k in range(nv):
        T[k], U = scipy.linalg.schur(A[k], output="complex")
        g[k] = U.conj().T @ b[k]
        cu[k] = C @ U
    x = (1j * w if impl is None else np.exp(1j * w * impl.sample_time))[None, :]
    y: list[NDArray[np.complex128]] = [np.empty(0, dtype=complex)] * nx
    for i in range(nx - 1, -1, -1):
        acc = np.broadcast_to(g[:, i, None], (nv, w.size)).copy()
        for j in range(i + 1, nx):
            acc += T[:, i, j, None] * y[j]
        y[i] = acc / (x - T[:, i, i, None])
    H = np.zeros((nv, len(idx), w.size), dtype=complex)
    for o in range(len(idx)):
        for i in range(nx):
            H[:, o] += cu[:, o, i, None] * y[i]
    return H


def loop_response(
    ctrl: Controller,
    plants: Sequence[TwoInertiaParams],
    omega: ArrayLike,
    impl: Implementation | None,
) -> NDArray[np.complex128]:
    """``L(jω)`` for many plant variants at once, shape ``(n_plants, n_freq)``.

    The controller's response is computed once; the plants' responses are vectorised by
    :func:`plant_response`. Equals :func:`loop_transfer` evaluated plant by plant.
    """
    w = np.asarray(omega, dtype=float)
    measured = _measured(impl)
    K = controller_ss(ctrl, impl).select(list(measured), ["T_M"]).freqresp(w)[0]  # (n_in, f)
    if impl is not None:
        K = K * np.exp(-1j * w * impl.sample_time * impl.delay_samples)
    P = plant_response(plants, w, impl, measured)
    return np.asarray(-np.einsum("vof,of->vf", P, K))
