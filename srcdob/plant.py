"""The two-inertia plant in state space, named LTI systems, ZOH discretisation, frequency grids.

The equations of motion are those of :mod:`srcdob.params` (motor-side spring, disturbances
opposing the drive)::

    J_M θ̈_M + B_M θ̇_M = T_M − d_M − K (θ_M − n θ_L)
    J_L θ̈_L + B_L θ̇_L = n K (θ_M − n θ_L) − d_L

With ``B_M = B_L = 0`` the motor-side transfer ``P_MM = θ_M/T_M`` has the anti-resonance
``ω_a = sqrt(n² K / J_L)`` and the resonance ``ω_r = ω_a sqrt(1 + J_L/(n² J_M))`` (Fig. 4).
"""

from __future__ import annotations

import contextlib
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import numpy as np
import scipy.linalg
from numpy.typing import ArrayLike

from srcdob import validate
from srcdob.arrays import ComplexArray, FloatArray
from srcdob.errors import InputError
from srcdob.params import Implementation, TwoInertiaParams

__all__ = [
    "PLANT_INPUTS",
    "PLANT_OUTPUTS",
    "PLANT_STATES",
    "StateSpace",
    "antiresonance",
    "frequency_grid",
    "plant_matrices",
    "plant_ss",
    "resonance",
    "resonance_damping",
    "sampled_plant",
    "zoh",
]

PLANT_STATES = ("theta_M", "omega_M", "theta_L", "omega_L")
PLANT_INPUTS = ("T_M", "d_M", "d_L")
PLANT_OUTPUTS = ("theta_M", "theta_L", "omega_M", "omega_L")


@dataclass(frozen=True, eq=False)
class StateSpace:
    """A named LTI system ``x' = A x + B u, y = C x + D u``.

    ``dt`` is ``None`` for continuous time (``x' = dx/dt``) or the sample time in s
    (``x' = x[k+1]``). ``inputs``, ``outputs`` and ``states`` name the signals.

    >>> sys = StateSpace([[0.0]], [[1.0]], [[1.0]], [[0.0]], None, ("u",), ("y",), ("x",))
    >>> complex(sys.freqresp([1.0])[0, 0, 0])
    -1j
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    dt: float | None
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    states: tuple[str, ...]

    def __post_init__(self) -> None:
        nx, nu, ny = len(self.states), len(self.inputs), len(self.outputs)
        object.__setattr__(self, "A", validate.array("A", self.A, shape=(nx, nx)))
        object.__setattr__(self, "B", validate.array("B", self.B, shape=(nx, nu)))
        object.__setattr__(self, "C", validate.array("C", self.C, shape=(ny, nx)))
        object.__setattr__(self, "D", validate.array("D", self.D, shape=(ny, nu)))
        for label in ("inputs", "outputs", "states"):
            names = tuple(getattr(self, label))
            if len(set(names)) != len(names):
                raise InputError(label, names, "names must be unique")
            object.__setattr__(self, label, names)
        if self.dt is not None:
            why = "must be > 0 and finite (None: continuous)"
            object.__setattr__(self, "dt", validate.positive("dt", self.dt, reason=why))

    @property
    def is_discrete(self) -> bool:
        return self.dt is not None

    def to_control(self) -> Any:
        """The same system as a ``control.StateSpace`` (dt = 0 for continuous time)."""
        import control

        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            0 if self.dt is None else self.dt,
            inputs=list(self.inputs),
            outputs=list(self.outputs),
            states=list(self.states),
        )

    def frequency_variable(self, omega: ArrayLike) -> ComplexArray:
        """``s = jω`` (continuous) or ``z = exp(jω dt)`` (discrete) for angular frequencies."""
        w = np.asarray(omega, dtype=float)
        if self.dt is None:
            return 1j * w
        return np.exp(1j * w * self.dt)

    def freqresp(self, omega: ArrayLike) -> ComplexArray:
        """Frequency response, complex array of shape ``(n_out, n_in, n_freq)``; NaN at a
        frequency that is exactly a pole (an undamped mode on the axis).

        >>> undamped = StateSpace([[0.0, 1.0], [-4.0, 0.0]], [[0.0], [1.0]], [[1.0, 0.0]],
        ...                       [[0.0]], None, ("u",), ("y",), ("x", "v"))
        >>> [complex(h) for h in undamped.freqresp([1.0, 2.0])[0, 0]]
        [(0.3333333333333333+0j), (nan+nanj)]
        """
        s = np.atleast_1d(self.frequency_variable(omega))
        nx = self.A.shape[0]
        if nx == 0:
            return np.repeat(self.D[:, :, None].astype(complex), s.size, axis=2)
        # batched solve of (sI − A) X = B over all frequencies
        M = s[:, None, None] * np.eye(nx) - self.A[None, :, :]
        rhs = np.broadcast_to(self.B.astype(complex), (s.size, *self.B.shape))
        try:
            X = np.linalg.solve(M, rhs)
        except np.linalg.LinAlgError:  # a frequency on a pole (an undamped mode): no response
            X = np.full(rhs.shape, complex(math.nan, math.nan))
            for k in range(s.size):
                with contextlib.suppress(np.linalg.LinAlgError):
                    X[k] = np.linalg.solve(M[k], rhs[k])
        H = np.einsum("ij,fjk->ikf", self.C, X) + self.D[:, :, None]
        return np.asarray(H, dtype=complex)

    def _index(self, label: str, names: Sequence[str] | None) -> list[int]:
        available: tuple[str, ...] = getattr(self, label)
        if names is None:
            return list(range(len(available)))
        if isinstance(names, str):
            names = [names]
        missing = [name for name in names if name not in available]
        if missing:
            raise InputError(label, missing[0], f"unknown; available: {', '.join(available)}")
        return [available.index(name) for name in names]

    def select(
        self, inputs: Sequence[str] | None = None, outputs: Sequence[str] | None = None
    ) -> StateSpace:
        """The sub-system from the named inputs to the named outputs (same states)."""
        iu, iy = self._index("inputs", inputs), self._index("outputs", outputs)
        return StateSpace(
            self.A,
            self.B[:, iu],
            self.C[iy, :],
            self.D[np.ix_(iy, iu)],
            self.dt,
            tuple(self.inputs[i] for i in iu),
            tuple(self.outputs[i] for i in iy),
            self.states,
        )

    def poles(self) -> ComplexArray:
        """Eigenvalues of ``A`` (s-plane or z-plane according to ``dt``)."""
        return np.asarray(np.linalg.eigvals(self.A), dtype=complex)

    def is_stable(self, tol: float | None = None, poles: ArrayLike | None = None) -> bool:
        """Asymptotic stability: all poles in the open left half plane / open unit disk,
        by a margin ``tol`` (default ``1e-12 ‖A_b‖_F`` with ``A_b`` the balanced ``A``: above the
        eigenvalues' rounding level, so that a pole that is exactly at s = 0 / z = 1 in theory
        never counts as stable).  ``poles``: :meth:`poles`, if the caller has them already."""
        poles = self.poles() if poles is None else np.asarray(poles, dtype=complex)
        if poles.size == 0:
            return True
        if tol is None:
            balanced, _ = scipy.linalg.matrix_balance(self.A, permute=False)
            margin = 1e-12 * max(float(np.linalg.norm(balanced)), 1.0)
        else:
            margin = tol
        if self.dt is None:
            return bool(np.all(poles.real < -margin))
        return bool(np.all(np.abs(poles) < 1 - margin))


def plant_matrices(p: TwoInertiaParams) -> tuple[FloatArray, FloatArray, FloatArray]:
    """``(A, B, C)`` of the two-inertia plant (states :data:`PLANT_STATES`, inputs
    :data:`PLANT_INPUTS`, outputs :data:`PLANT_OUTPUTS`)."""
    J_M, B_M, J_L, B_L, K, n = p.J_M, p.B_M, p.J_L, p.B_L, p.K, p.n
    A = np.array(
        [
            [0.0, 1.0, 0.0, 0.0],
            [-K / J_M, -B_M / J_M, n * K / J_M, 0.0],
            [0.0, 0.0, 0.0, 1.0],
            [n * K / J_L, 0.0, -(n**2) * K / J_L, -B_L / J_L],
        ]
    )
    B = np.array(
        [
            [0.0, 0.0, 0.0],
            [1.0 / J_M, -1.0 / J_M, 0.0],  # d_M opposes T_M
            [0.0, 0.0, 0.0],
            [0.0, 0.0, -1.0 / J_L],
        ]
    )
    C = np.array(
        [
            [1.0, 0.0, 0.0, 0.0],
            [0.0, 0.0, 1.0, 0.0],
            [0.0, 1.0, 0.0, 0.0],
            [0.0, 0.0, 0.0, 1.0],
        ]
    )
    return A, B, C


def plant_ss(p: TwoInertiaParams) -> StateSpace:
    """The continuous two-inertia plant from [T_M, d_M, d_L] to [θ_M, θ_L, ω_M, ω_L]."""
    A, B, C = plant_matrices(p)
    return StateSpace(A, B, C, np.zeros((4, 3)), None, PLANT_INPUTS, PLANT_OUTPUTS, PLANT_STATES)


def zoh(sys: StateSpace, Ts: float) -> StateSpace:
    """Exact zero-order-hold discretisation at sample time ``Ts`` (matrix exponential of the
    augmented matrix ``M = [[A, B], [0, 0]] Ts``).

    ``M`` is balanced first (a diagonal similarity ``D⁻¹MD`` by powers of two, exact in floating
    point) and ``exp(M) = D exp(D⁻¹MD) D⁻¹``: on the knee, whose entries span ten decades, the
    unbalanced exponential got the small load-angle entries of Γ right to only 5e-8 relative;
    balanced, every entry is right to about 1e-15 (checked against 50-digit mpmath)."""
    if sys.dt is not None:
        raise InputError("sys", f"dt={sys.dt}", "is already discrete")
    Ts = validate.positive("sample_time", Ts, reason="must be > 0")
    nx, nu = sys.B.shape
    M = np.zeros((nx + nu, nx + nu))
    M[:nx, :nx], M[:nx, nx:] = sys.A, sys.B
    _, (scale, _) = scipy.linalg.matrix_balance(M * Ts, permute=False, separate=True)
    balanced = (M * Ts) / scale[:, None] * scale[None, :]
    E = scipy.linalg.expm(balanced) * scale[:, None] / scale[None, :]
    return StateSpace(
        E[:nx, :nx], E[:nx, nx:], sys.C, sys.D, Ts, sys.inputs, sys.outputs, sys.states
    )


@lru_cache(maxsize=1024)
def sampled_plant(p: TwoInertiaParams, sample_time: float) -> StateSpace:
    """The ZOH plant ``zoh(plant_ss(p), sample_time)``, cached on ``(p, sample_time)``.

    The matrix exponential costs ~10 ms on the knee (its stiff mode needs many squarings) and
    the closed loop, the loop transfer, the fixed modes and the tuner ask for the same plant
    again and again.  Safe to share: ``TwoInertiaParams`` is frozen and hashable and the
    matrices of a :class:`StateSpace` are read-only.
    """
    if not isinstance(p, TwoInertiaParams):
        raise InputError("plant", p, "must be TwoInertiaParams")
    return zoh(plant_ss(p), float(sample_time))


def antiresonance(p: TwoInertiaParams) -> float:
    """Undamped anti-resonance of ``P_MM`` in rad/s, ``sqrt(n² K / J_L)``."""
    return math.sqrt(p.n**2 * p.K / p.J_L)


def resonance(p: TwoInertiaParams) -> float:
    """Undamped resonance in rad/s, ``ω_a sqrt(1 + J_L / (n² J_M))``."""
    return antiresonance(p) * math.sqrt(1.0 + p.J_L / (p.n**2 * p.J_M))


def frequency_grid(
    p: TwoInertiaParams, impl: Implementation | None = None, n: int = 800
) -> FloatArray:
    """A log frequency grid in rad/s adapted to the plant (and the sample time).

    Covers three decades below the anti-resonance (further down to a decade below the
    rigid-body and damping corners ``B/J`` when they are not negligible) to two decades above the
    resonance, with about ``n`` log-spaced points, plus a dense band (``n/2`` points) around the
    anti-resonance and resonance whose spacing resolves the modal damping. With ``impl`` the grid
    ends at the Nyquist frequency ``π/T_s`` (included) instead.
    """
    validate.integer("n", n, minimum=10, reason="must be an integer >= 10")
    w_a, w_r = antiresonance(p), resonance(p)
    corners = [p.B_M / p.J_M, p.B_L / p.J_L, p.rigid_damping / p.rigid_inertia]
    # corners far below the mechanics (almost no damping) would only waste points
    relevant = [c for c in corners if c > w_a * 1e-5]
    lo = min([w_a / 1e3, *[c / 10 for c in relevant]])
    hi = w_r * 1e2
    if impl is not None:  # a digital response is wanted up to Nyquist, and not beyond
        hi = math.pi / impl.sample_time
        lo = min(lo, hi / 1e3)
    base = np.geomspace(lo, hi, n)
    # dense band: the resonance peak's half-power width is about 2ζω; resolve it with ~8 points
    zeta = resonance_damping(p)
    band_lo, band_hi = w_a / 1.4, w_r * 1.4
    width = max(2 * zeta, 1e-4)
    n_band = int(min(max(n // 2, 8 * math.log(band_hi / band_lo) / width), 20 * n))
    band = np.geomspace(band_lo, band_hi, n_band)
    grid = np.unique(np.concatenate([base, band, [w_a, w_r]]))
    grid = grid[(grid >= lo) & (grid <= hi)]
    return np.asarray(grid, dtype=float)


def resonance_damping(p: TwoInertiaParams) -> float:
    """Damping ratio of the plant's oscillatory pole pair; 1.0 when there is none (an
    overdamped plant: its ζ ≥ 1, and 1 is what the tuner's damping limits compare with)."""
    A, _, _ = plant_matrices(p)
    poles = np.linalg.eigvals(A)
    complex_poles = poles[poles.imag > 0]
    if complex_poles.size == 0:
        return 1.0
    pole = complex_poles[np.argmax(np.abs(complex_poles))]
    return float(-pole.real / abs(pole))
