"""Frequency analysis data: plant Bode (Fig. 4), P_SRC (Fig. 8), sensitivities (Figs. 9, 10),
compliances and the plant summary.  Functions return data objects; figures are in srcdob/reports/.

Definitions (section IV-B; disturbances oppose the drive, see :mod:`srcdob.params`):

* motor-side sensitivity ``S_M``: from the motor-side disturbance ``d_M`` to the total torque
  on the motor ``u_M = T_M − d_M``, sign-normalised, ``S_M = −u_M/d_M``.  ``d_M`` enters
  exactly where the loop is broken for the margins (the plant input), so ``S_M = 1/(1 + L)``:
  1 where the controller does nothing, small where it rejects the disturbance.
* load-side sensitivity ``S_L``: from the load-side disturbance ``d_L`` to the net torque on
  the load ``u_L = n K (θ_M − n θ_L) − d_L`` (spring torque through the gear minus the
  disturbance), sign-normalised, ``S_L = −u_L/d_L``.  It is 1 above the bandwidth (the
  disturbance meets only the load inertia) and small where the drive, through the spring,
  cancels ``d_L``; it is not ``1/(1 + L)`` of any loop broken at the plant input.  Since
  ``u_L = J_L θ̈_L + B_L θ̇_L``, ``S_L = −(J_L s² + B_L s)·θ_L/d_L``: a controller that leaves a
  steady load-angle error (PID + DOB) has ``S_L ∝ s`` at low frequency, one with integral
  action on ``e_L`` (SRC + SRCDOB, B_Mn = 0) ``S_L ∝ s²``.  The *digital* ``S_L`` is read at the
  sample instants just after the held ``d_L`` has stepped while the spring torque follows
  continuously; this half-sample mismatch gives a floor ``|S_L| ≈ ω T_s/2`` at low frequency
  that is a property of sampling the signals, not of the controller.
* compliances: ``θ_L/d_M``, ``θ_L/d_L``, ``θ_M/d_M`` (rad/(N·m)), signed as simulated.

Digital responses (``impl`` given) are those of the sampled loop (ZOH plant, sampled
disturbances) and stop at the Nyquist frequency ``π/T_s``; continuous ones are of the ideal loop.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from srcdob.arrays import ComplexArray, FloatArray
from srcdob.controllers import Controller
from srcdob.digital import ControllerParameters
from srcdob.errors import InputError
from srcdob.frequency import controller_blocks, frequency_variable
from srcdob.loops import closed_loop, loop_transfer, plant_response
from srcdob.params import Implementation, TwoInertiaParams
from srcdob.plant import (
    StateSpace,
    antiresonance,
    frequency_grid,
    plant_ss,
    resonance,
    zoh,
)

__all__ = [
    "BodeSet",
    "Curve",
    "ModeSummary",
    "PlantSummary",
    "compliances",
    "open_loop",
    "plant_bode",
    "plant_summary",
    "psrc_bode",
    "psrc_times_s2",
    "sensitivities",
]


@dataclass(frozen=True, eq=False)
class Curve:
    """One frequency response: ``response`` (complex) at ``omega`` (rad/s).

    ``group`` is what the curve belongs to (a controller name, "plant", "nominal"), which
    fixes its colour in the figures; ``discrete`` marks a sampled-data response (solid lines,
    stops at Nyquist) against the ideal continuous one (dashed).
    """

    label: str
    omega: FloatArray
    response: ComplexArray
    group: str
    discrete: bool

    def __post_init__(self) -> None:
        omega = np.array(self.omega, dtype=float, copy=True)
        response = np.array(self.response, dtype=complex, copy=True)
        if omega.ndim != 1 or omega.shape != response.shape:
            raise InputError("response", response.shape, f"must match omega {omega.shape}")
        if np.any(omega <= 0):
            raise InputError("omega", float(omega.min()), "frequencies must be > 0")
        omega.setflags(write=False)
        response.setflags(write=False)
        object.__setattr__(self, "omega", omega)
        object.__setattr__(self, "response", response)

    @property
    def hz(self) -> FloatArray:
        return np.asarray(self.omega / (2 * math.pi), dtype=float)

    @property
    def magnitude_db(self) -> FloatArray:
        with np.errstate(divide="ignore"):
            return np.asarray(20 * np.log10(np.abs(self.response)), dtype=float)

    @property
    def phase_deg(self) -> FloatArray:
        return np.asarray(np.degrees(np.unwrap(np.angle(self.response))), dtype=float)


@dataclass(frozen=True)
class BodeSet:
    """The curves of one figure, with its title and the transfer's name and unit;
    ``ylim_db`` is a suggested magnitude range for the figure (``None``: automatic)."""

    key: str
    title: str
    quantity: str
    curves: tuple[Curve, ...]
    ylim_db: tuple[float, float] | None = None

    def curve(self, label: str) -> Curve:
        for c in self.curves:
            if c.label == label:
                return c
        raise InputError("label", label, f"no such curve in {self.key}")

    def rows(self) -> list[dict[str, float | str]]:
        """Long-format rows (curve, discrete, f_Hz, omega, |H| dB, phase deg, Re, Im) for CSV."""
        out: list[dict[str, float | str]] = []
        for c in self.curves:
            for w, f, m, ph, h in zip(
                c.omega, c.hz, c.magnitude_db, c.phase_deg, c.response, strict=True
            ):
                out.append(
                    {
                        "curve": c.label,
                        "discrete": int(c.discrete),
                        "f_Hz": float(f),
                        "omega_rad_s": float(w),
                        "magnitude_dB": float(m),
                        "phase_deg": float(ph),
                        "re": float(h.real),
                        "im": float(h.imag),
                    }
                )
        return out


def _grids(p: TwoInertiaParams, impl: Implementation | None) -> tuple[FloatArray, FloatArray]:
    """(continuous grid, digital grid to Nyquist) from :func:`srcdob.plant.frequency_grid`."""
    continuous = frequency_grid(p)
    digital = frequency_grid(p, impl) if impl is not None else continuous[:0]
    return continuous, digital


def _variants(impl: Implementation | None) -> list[Implementation | None]:
    return [None] if impl is None else [None, impl]


def _suffix(impl: Implementation | None) -> str:
    return "digital" if impl is not None else "continuous"


def plant_bode(
    p: TwoInertiaParams, impl: Implementation | None = None, true: TwoInertiaParams | None = None
) -> BodeSet:
    """Fig. 4: ``P_MM = θ_M/T_M`` (eq. (1)) of the nominal plant, and of ``true`` if given;
    continuous and, with ``impl``, ZOH-sampled (to Nyquist)."""
    plants = [("nominal", p)] + ([("true", true)] if true is not None else [])
    w_c, w_d = _grids(p, impl)
    curves = []
    for name, plant in plants:
        sys = plant_ss(plant).select(["T_M"], ["theta_M"])
        for variant in _variants(impl):
            if variant is None:
                h, w = sys.freqresp(w_c)[0, 0], w_c
            else:
                h, w = zoh(sys, variant.sample_time).freqresp(w_d)[0, 0], w_d
            curves.append(Curve(f"{name} ({_suffix(variant)})", w, h, name, variant is not None))
    return BodeSet("fig04_plant", "Plant T_M → θ_M (Fig. 4)", "θ_M/T_M [rad/(N·m)]", tuple(curves))


def psrc_bode(ctrl: Controller, true: TwoInertiaParams, impl: Implementation | None) -> BodeSet:
    """Fig. 8: ``1/s²`` (eq. (10)), ``P_SRC`` of the true plant (eq. (13)), and ``P_SRC``
    nominalised by the SRCDOB: ``(θ̇_SRC/T'_M)·(1/s)`` with the observer loop closed.

    Continuous: with ``G = s P_SRC`` (eq. (14)) and ``d̂ = Q(T_M − s θ_SRC)`` (eq. (16)),
    ``θ̇_SRC/T' = G/((1 − Q)(1 + ω_Q G))``, which is ``1/s`` for ``G = 1/s`` (eq. (20)).
    Digital: the same from the blocks of the controller's frequency model
    (:func:`srcdob.frequency.controller_blocks`): ``G`` is the momentum the controller computes
    from the sampled angles of the ZOH plant, the observer sees the torque of the same sample
    and the plant the torque ``delay_samples`` later, with the implemented ``Q`` and observer
    gain ``w``; the result is divided by ``jω``.
    """
    if ctrl.alpha is None or ctrl.omega_Q is None:
        raise InputError("controller", ctrl.name, "P_SRC nominalisation needs src+srcdob")
    w_c, w_d = _grids(true, impl)
    sys = plant_ss(true).select(["T_M"], ["theta_M", "theta_L"])
    double_integrator = np.asarray(-1.0 / w_c**2, dtype=complex)  # 1/s² at s = jω
    curves = [Curve("1/s² (nominal)", w_c, double_integrator, "nominal", False)]
    for variant in _variants(impl):
        par = ControllerParameters.of(ctrl, variant)
        if variant is None:
            w = w_c
            H = sys.freqresp(w)
        else:  # the batched ZOH response: accurate to z = −1 (srcdob.loops.plant_response)
            w = w_d
            H = plant_response([true], w, variant)[0][:, None, :]
        blocks = controller_blocks(par, frequency_variable(w, par.sample_time))
        G = blocks.momentum_M * H[0, 0] + blocks.momentum_L * H[1, 0]  # eq. (14)
        delayed = G if variant is None else G * blocks.delay
        tag = _suffix(variant)
        curves.append(
            Curve(f"P_SRC, true plant ({tag})", w, np.asarray(G / (1j * w)), "plant", bool(variant))
        )
        nominalised = delayed / ((1 - blocks.Q) * (1 + par.w * delayed)) / (1j * w)
        curves.append(Curve(f"P_SRC with SRCDOB ({tag})", w, nominalised, ctrl.name, bool(variant)))
    return BodeSet("fig08_psrc", "SRC plant P_SRC (Fig. 8)", "P_SRC [rad/(N·m)]", tuple(curves))


def psrc_times_s2(data: BodeSet) -> BodeSet:
    """Fig. 8 divided by the nominal ``1/s²`` (``P_SRC·s²``; 1 = 0 dB is perfectly nominal),
    where the resonance left by the perturbation and the SRCDOB's correction are visible."""
    curves = tuple(
        Curve(c.label, c.omega, c.response * (1j * c.omega) ** 2, c.group, c.discrete)
        for c in data.curves
    )
    # ±20 dB: the ZOH zero at Nyquist would otherwise stretch the axis to −100 dB
    return BodeSet(
        "fig08b_psrc_times_s2",
        "P_SRC relative to 1/s² (Fig. 8, normalised)",
        "P_SRC·s²",
        curves,
        ylim_db=(-20.0, 20.0),
    )


def _loop_response(
    ctrl: Controller,
    plant: TwoInertiaParams,
    impl: Implementation | None,
    omega: FloatArray,
    *,
    inputs: list[str],
    outputs: list[str],
) -> ComplexArray:
    system: StateSpace = closed_loop(ctrl, plant, impl).system
    return system.select(inputs, outputs).freqresp(omega)


def sensitivities(
    ctrls: dict[str, Controller], true: TwoInertiaParams, impl: Implementation | None
) -> tuple[BodeSet, BodeSet]:
    """Figs. 9 and 10: ``S_M = −u_M/d_M`` and ``S_L = −u_L/d_L`` (module docstring) of each
    controller (keyed by label) on the true plant, continuous and digital."""
    w_c, w_d = _grids(true, impl)
    s_m: list[Curve] = []
    s_l: list[Curve] = []
    for label, ctrl in ctrls.items():
        for variant in _variants(impl):
            w = w_d if variant is not None else w_c
            # S_M = 1/(1 + L): d_M enters where the loop is broken, and 1/(1 + L) keeps full
            # relative accuracy where |S_M| is tiny (−u_M/d_M = 1 − T_M/d_M cancels to rounding)
            L = loop_transfer(ctrl, true, variant).freqresp(w)[0, 0]
            S_M = 1.0 / (1.0 + L)
            S_L = -_loop_response(ctrl, true, variant, w, inputs=["d_L"], outputs=["u_L"])[0, 0]
            tag = f"{label} ({_suffix(variant)})"
            s_m.append(Curve(tag, w, S_M, label, variant is not None))
            s_l.append(Curve(tag, w, S_L, label, variant is not None))
    return (
        BodeSet(
            "fig09_motor_sensitivity",
            "Motor-side sensitivity S_M (Fig. 9)",
            "S_M = −u_M/d_M",
            tuple(s_m),
        ),
        BodeSet(
            "fig10_load_sensitivity",
            "Load-side sensitivity S_L (Fig. 10)",
            "S_L = −u_L/d_L",
            tuple(s_l),
        ),
    )


def open_loop(
    ctrls: dict[str, Controller], plant: TwoInertiaParams, impl: Implementation | None
) -> BodeSet:
    """The loop transfer ``L`` of each controller (keyed by label) broken at the motor torque
    (:func:`srcdob.loops.loop_transfer`; ``S = 1/(1 + L)``), the digital loop of ``impl`` to
    Nyquist and the ideal continuous one: what the margins are read from
    (:func:`srcdob.reports.loop_figures.loop_figure` draws them with the margins marked).

    >>> from srcdob.controllers import paper_controllers
    >>> from srcdob.params import default_study
    >>> study = default_study()
    >>> ctrl = paper_controllers(study.plant)["src+srcdob"]
    >>> data = open_loop({"paper": ctrl}, study.plant, study.implementation)
    >>> [c.label for c in data.curves]
    ['paper (continuous)', 'paper (digital)']
    """
    from srcdob.loops import loop_transfer

    w_c, w_d = _grids(plant, impl)
    curves = []
    for label, ctrl in ctrls.items():
        for variant in _variants(impl):
            w = w_d if variant is not None else w_c
            L = loop_transfer(ctrl, plant, variant).freqresp(w).reshape(-1)
            curves.append(Curve(f"{label} ({_suffix(variant)})", w, L, label, variant is not None))
    return BodeSet("open_loop", "Loop transfer L at the motor torque", "L", tuple(curves))


_COMPLIANCES = (
    ("compliance_dM_thetaL", "d_M", "theta_L", "θ_L/d_M"),
    ("compliance_dL_thetaL", "d_L", "theta_L", "θ_L/d_L"),
    ("compliance_dM_thetaM", "d_M", "theta_M", "θ_M/d_M"),
)


def compliances(
    ctrls: dict[str, Controller], true: TwoInertiaParams, impl: Implementation | None
) -> tuple[BodeSet, ...]:
    """Disturbance-to-angle compliances ``θ_L/d_M``, ``θ_L/d_L``, ``θ_M/d_M`` (rad/(N·m))."""
    w_c, w_d = _grids(true, impl)
    sets = []
    for key, source, target, name in _COMPLIANCES:
        curves = []
        for label, ctrl in ctrls.items():
            for variant in _variants(impl):
                w = w_d if variant is not None else w_c
                h = _loop_response(ctrl, true, variant, w, inputs=[source], outputs=[target])[0, 0]
                curves.append(Curve(f"{label} ({_suffix(variant)})", w, h, label, bool(variant)))
        sets.append(BodeSet(key, f"Compliance {name}", f"{name} [rad/(N·m)]", tuple(curves)))
    return tuple(sets)


@dataclass(frozen=True)
class ModeSummary:
    """A resonance or anti-resonance (rad/s): ``omega_undamped`` of the plant without damping
    (``B_M = B_L = 0``), ``omega_natural`` ``|λ|`` and ``omega_damped`` ``|Im λ|`` of the damped
    root pair, ``zeta = −Re λ/|λ|``."""

    omega_undamped: float
    omega_natural: float
    omega_damped: float
    zeta: float

    def as_dict(self) -> dict[str, float]:
        return {
            "omega_undamped_rad_s": self.omega_undamped,
            "f_undamped_Hz": self.omega_undamped / (2 * math.pi),
            "omega_natural_rad_s": self.omega_natural,
            "f_natural_Hz": self.omega_natural / (2 * math.pi),
            "omega_damped_rad_s": self.omega_damped,
            "f_damped_Hz": self.omega_damped / (2 * math.pi),
            "zeta": self.zeta,
        }


def _mode(undamped: float, roots: ComplexArray) -> ModeSummary:
    """From a root pair: |λ|, |Im λ| and ζ = −Re λ/|λ| (overdamped: ω_d = 0)."""
    upper = roots[np.argmax(roots.imag)]
    magnitude = float(np.sqrt(np.prod(np.abs(roots))))  # = ω_n also for two real roots
    zeta = float(-np.sum(roots.real) / (2 * magnitude)) if magnitude > 0 else 1.0
    return ModeSummary(undamped, magnitude, float(abs(upper.imag)), zeta)


@dataclass(frozen=True)
class PlantSummary:
    """Resonance and anti-resonance of ``P_MM`` (eq. (1)), rigid-body inertia and damping.

    ``resonance``: the oscillatory pole pair of the plant; ``antiresonance``: the zeros of
    ``J_L s² + B_L s + K n²``; ``rigid_inertia`` ``J_M + J_L/n²``; ``rigid_body_pole`` the
    plant's real pole (besides 0), close to ``−(B_M + B_L/n²)/(J_M + J_L/n²)``;
    ``resonance_ratio`` ``ω_r/ω_a``
    (undamped) ``= sqrt(1 + J_L/(n² J_M))``.
    """

    name: str
    resonance: ModeSummary
    antiresonance: ModeSummary
    rigid_inertia: float
    rigid_body_pole: float
    resonance_ratio: float

    def as_dict(self) -> dict[str, object]:
        return {
            "resonance": self.resonance.as_dict(),
            "antiresonance": self.antiresonance.as_dict(),
            "rigid_inertia_kg_m2": self.rigid_inertia,
            "rigid_body_pole_rad_s": self.rigid_body_pole,
            "resonance_ratio": self.resonance_ratio,
            "modal_damping": {
                "resonance": self.resonance.zeta,
                "antiresonance": self.antiresonance.zeta,
            },
        }

    def table(self) -> str:
        """A fixed-width text table for stdout."""
        lines = [
            f"plant: {self.name}   (undamped: B = 0; natural |λ|; damped |Im λ|)",
            f"{'':16}{'undamped':>20}{'natural':>20}{'damped':>20}{'zeta':>9}",
        ]
        for label, mode in (("resonance", self.resonance), ("anti-resonance", self.antiresonance)):
            cells = "".join(
                f"{w / (2 * math.pi):8.3f} Hz {w:7.2f}/s"
                for w in (mode.omega_undamped, mode.omega_natural, mode.omega_damped)
            )
            lines.append(f"{label:16}{cells}{mode.zeta:9.4f}")
        lines.append(f"rigid-body inertia J_M + J_L/n^2 = {self.rigid_inertia:.6g} kg·m²")
        lines.append(f"rigid-body pole = {self.rigid_body_pole:.6g} rad/s (and 0)")
        lines.append(f"resonance ratio w_r/w_a = {self.resonance_ratio:.4f}")
        return "\n".join(lines)


def plant_summary(p: TwoInertiaParams, name: str = "nominal") -> PlantSummary:
    """The summary of a plant (see :class:`PlantSummary`)."""
    poles = plant_ss(p).poles()
    # the oscillatory pair: the two poles of largest magnitude (the others: 0 and the rigid body)
    order = np.argsort(np.abs(poles))
    pair, rest = poles[order[2:]], poles[order[:2]]
    zeros = np.roots([p.J_L, p.B_L, p.K * p.n**2]).astype(complex)
    rigid = float(rest[np.argmax(np.abs(rest))].real)
    ratio = math.sqrt(1.0 + p.J_L / (p.n**2 * p.J_M))
    return PlantSummary(
        name,
        _mode(resonance(p), pair),
        _mode(antiresonance(p), zeros),
        p.rigid_inertia,
        rigid,
        ratio,
    )


def _low_slope(c: Curve, decades: float = 1.0) -> float:
    """The slope of ``|c|`` in dB per decade over its lowest ``decades`` (least squares in log
    frequency): what a caption states as "∝ s" (20) or "∝ s²" (40)."""
    w = c.omega
    inside = w <= w[0] * 10**decades
    mag = c.magnitude_db[inside]
    x = np.log10(w[inside])
    keep = np.isfinite(mag)
    if keep.sum() < 2:
        return math.nan
    slope, _ = np.polyfit(x[keep], mag[keep], 1)
    return float(slope)


def low_frequency_slopes(data: BodeSet, decades: float = 1.0) -> dict[str, float]:
    """The low-frequency slope (dB per decade, lowest ``decades`` of each curve) of every
    curve of ``data``, keyed by the curve's label."""
    return {c.label: _low_slope(c, decades) for c in data.curves}


def loop_views(
    ctrls: dict[str, Controller], plant: TwoInertiaParams, impl: Implementation | None
) -> tuple[BodeSet, BodeSet, BodeSet]:
    """What a loop shaper reads besides ``S`` and ``L``, for each controller (keyed by label)
    on ``plant``, the loop broken at the motor torque (digital with ``impl``, to Nyquist):

    * ``T = L/(1 + L)``, the complementary sensitivity at the plant input (``T_M/d_M``: the
      torque the loop applies against a motor-side disturbance; robustness to multiplicative
      plant error, ``|T| < 1/|Δ|``);
    * ``K_M S`` and ``K_L S``, the torque per radian of noise on the motor and on the load
      encoder (N·m/rad): with ``T_M = K_M θ_M + K_L θ_L`` (the controller's response,
      :func:`srcdob.frequency.controller_response`, delay included), a measurement noise
      ``n`` on an angle reaches the torque as ``K S n``;
    * the disk margin at each frequency, ``α(ω) = 1/|S(jω) − ½|`` (as a response whose
      magnitude is α; its minimum over ω is the disk margin of :func:`srcdob.margins.margins`).
    """
    from srcdob.digital import ControllerParameters
    from srcdob.frequency import controller_response

    w_c, w_d = _grids(plant, impl)
    w = w_d if impl is not None else w_c
    T_curves, KM_curves, KL_curves = [], [], []
    alpha_curves = []
    for label, ctrl in ctrls.items():
        L = loop_transfer(ctrl, plant, impl).freqresp(w)[0, 0]
        S = 1.0 / (1.0 + L)
        par = ControllerParameters.of(ctrl, impl)
        K_M, K_L = controller_response(par, frequency_variable(w, par.sample_time))
        discrete = impl is not None
        T_curves.append(Curve(label, w, L * S, label, discrete))
        KM_curves.append(Curve(label, w, np.asarray(K_M * S), label, discrete))
        KL_curves.append(Curve(label, w, np.asarray(K_L * S), label, discrete))
        alpha_curves.append(Curve(label, w, 1.0 / (S - 0.5), label, discrete))
    return (
        BodeSet("complementary_sensitivity", "Complementary sensitivity T", "T", tuple(T_curves)),
        BodeSet(
            "noise_to_torque",
            "Encoder noise to torque K S",
            "K S [N·m/rad]",
            tuple(KM_curves)
            + tuple(
                Curve(f"{c.label} (load encoder)", c.omega, c.response, c.group, c.discrete)
                for c in KL_curves
            ),
        ),
        BodeSet("disk_margin", "Disk margin against frequency", "α(ω)", tuple(alpha_curves)),
    )


@dataclass(frozen=True, eq=False)
class PoleSweep:
    """The closed-loop poles of one controller over a range of ``J_L``: ``J_L`` (n,) in kg·m²
    and ``poles`` (n, k) as s-plane poles in rad/s (digital poles mapped by ``log(z)/T_s``; the
    poles of a pure delay, ``z = 0``, are left out as NaN), ``stable`` per sample."""

    label: str
    J_L: FloatArray
    poles: ComplexArray
    stable: tuple[bool, ...]


def poles_over_range(
    ctrl: Controller,
    plant: TwoInertiaParams,
    impl: Implementation | None,
    J_L_values: FloatArray,
    label: str = "",
) -> PoleSweep:
    """The closed-loop poles of ``ctrl`` on ``plant`` with ``J_L`` replaced by each of
    ``J_L_values`` (:class:`PoleSweep`)."""
    from srcdob.loops import Mode

    values = np.asarray(J_L_values, dtype=float)
    if values.ndim != 1 or values.size == 0 or np.any(values <= 0):
        raise InputError("J_L_values", values.shape, "must be a 1-D array of positive values")
    rows, stable = [], []
    for v in values:
        loop = closed_loop(ctrl, plant.with_values(J_L=float(v)), impl)
        dt = loop.system.dt
        s = [Mode.from_pole(p, dt).pole for p in loop.poles]
        rows.append([complex(x) if math.isfinite(x.real) else complex(math.nan) for x in s])
        stable.append(bool(loop.is_stable))
    width = max(len(r) for r in rows)
    poles = np.full((values.size, width), complex(math.nan))
    for i, r in enumerate(rows):
        poles[i, : len(r)] = r
    return PoleSweep(label or ctrl.name, values, poles, tuple(stable))
