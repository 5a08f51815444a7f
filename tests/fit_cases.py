"""An independent generator of identification data for the fit's tests (no srcdob code).

The two-inertia joint is written here from its equations of motion (spring on the motor side of
the gear, as the README states them), in state space ``x = (θ_M, ω_M, θ_L, ω_L)``:

    J_M ω̇_M = T_M − B_M ω_M − K (θ_M − n θ_L) − T_C sign(ω_M)
    J_L ω̇_L = n K (θ_M − n θ_L) − B_L ω_L

Frequency responses: ``C (jωI − A)⁻¹ B`` (continuous) or the response of the zero-order-hold
discretisation (matrix exponential of the augmented matrix, ``scipy.linalg.expm``; not the
project's own ``zoh``). Time logs: the commanded torque held over each sample and applied
``delay`` samples late, integrated over ``substeps`` exact linear steps per sample with the
Coulomb friction held over each substep (evaluated on the true motor velocity), an optional PD
position loop closed on the measured angle (encoder quantisation and white noise), the
excitation a multisine (random phases, lines on the log's frequency grid) or a chirp.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.linalg
import scipy.signal
from numpy.typing import NDArray

FloatArray = NDArray[np.float64]
ComplexArray = NDArray[np.complex128]


@dataclass(frozen=True)
class Joint:
    J_M: float
    B_M: float
    J_L: float
    B_L: float
    K: float
    n: float

    def matrices(self) -> tuple[FloatArray, FloatArray]:
        J_M, B_M, J_L, B_L, K, n = self.J_M, self.B_M, self.J_L, self.B_L, self.K, self.n
        A = np.array(
            [
                [0.0, 1.0, 0.0, 0.0],
                [-K / J_M, -B_M / J_M, n * K / J_M, 0.0],
                [0.0, 0.0, 0.0, 1.0],
                [n * K / J_L, 0.0, -(n**2) * K / J_L, -B_L / J_L],
            ]
        )
        B = np.array([0.0, 1.0 / J_M, 0.0, 0.0])
        return A, B

    def resonance_Hz(self) -> float:
        JL = self.J_L / self.n**2
        return math.sqrt(self.K * (1 / self.J_M + 1 / JL)) / (2 * math.pi)


KNEE = Joint(J_M=4e-5, B_M=1e-5, J_L=0.1, B_L=10.0, K=1.05, n=120.0)


def joint_with_resonance(f_res: float, n: float = 50.0, ratio: float = 2.0) -> Joint:
    """A joint whose resonance is at ``f_res`` Hz, ``J_L/n² = ratio · J_M``, damped ~5 %."""
    J_M = 2e-4
    JL = ratio * J_M
    w_r = 2 * math.pi * f_res
    K = w_r**2 / (1 / J_M + 1 / JL)
    w_a = math.sqrt(K / JL)
    return Joint(J_M, 0.02 * J_M * w_a, JL * n**2, 0.1 * JL * w_a * n**2, K, n)


def discretise(joint: Joint, T: float, h: float | None = None) -> tuple[FloatArray, FloatArray]:
    """``(Φ, Γ)`` of the exact zero-order hold over ``h`` (default ``T``)."""
    A, B = joint.matrices()
    step = T if h is None else h
    M = np.zeros((5, 5))
    M[:4, :4], M[:4, 4] = A * step, B * step
    E = scipy.linalg.expm(M)
    return E[:4, :4], E[:4, 4]


def frf(
    joint: Joint,
    freq_Hz: FloatArray,
    *,
    delay: float = 0.0,
    sample_time: float | None = None,
) -> ComplexArray:
    """θ_M/T_M at ``freq_Hz``: continuous, or sampled through a zero-order hold."""
    A, B = joint.matrices()
    C = np.array([1.0, 0.0, 0.0, 0.0])
    w = 2 * np.pi * np.asarray(freq_Hz, dtype=float)
    out = np.empty(w.size, dtype=complex)
    if sample_time is None:
        for k, wk in enumerate(w):
            out[k] = C @ np.linalg.solve(1j * wk * np.eye(4) - A, B)
    else:
        Phi, Gam = discretise(joint, sample_time)
        for k, wk in enumerate(w):
            z = np.exp(1j * wk * sample_time)
            out[k] = C @ np.linalg.solve(z * np.eye(4) - Phi, Gam)
    return np.asarray(out * np.exp(-1j * w * delay), dtype=complex)


def noisy(H: ComplexArray, mag_pct: float, phase_deg: float, seed: int) -> ComplexArray:
    rng = np.random.default_rng(seed)
    m = H.size
    factor = (1 + mag_pct / 100 * rng.standard_normal(m)) * np.exp(
        1j * np.deg2rad(phase_deg) * rng.standard_normal(m)
    )
    return np.asarray(H * factor, dtype=complex)


def frf_text(freq_Hz: FloatArray, H: ComplexArray, phase_unit: str = "deg") -> str:
    """CSV ``freq_Hz, mag_dB, phase_deg`` (``phase_unit="rad"`` writes radians into the
    degree column: the mistake of a user)."""
    phase = np.unwrap(np.angle(H))
    if phase_unit == "deg":
        phase = np.rad2deg(phase)
    rows = [
        f"{float(f)!r},{float(20 * np.log10(abs(h)))!r},{float(p)!r}"
        for f, h, p in zip(freq_Hz, H, phase, strict=True)
    ]
    return "freq_Hz,mag_dB,phase_deg\n" + "\n".join(rows) + "\n"


def multisine(
    T: float, duration: float, band_Hz: tuple[float, float], rms: float, seed: int
) -> FloatArray:
    """A multisine of period ``duration``: every line of the grid ``1/duration`` in the band,
    equal amplitudes, random phases, scaled to ``rms``."""
    steps = round(duration / T)
    spectrum = np.zeros(steps // 2 + 1, dtype=complex)
    f = np.fft.rfftfreq(steps, T)
    lines = (f >= band_Hz[0]) & (f <= band_Hz[1])
    rng = np.random.default_rng(seed)
    spectrum[lines] = np.exp(2j * np.pi * rng.random(int(lines.sum())))
    u = np.fft.irfft(spectrum, steps)
    return np.asarray(u * rms / np.sqrt(np.mean(u**2)), dtype=float)


def chirp(T: float, duration: float, band_Hz: tuple[float, float], amplitude: float) -> FloatArray:
    steps = round(duration / T)
    t = np.arange(steps) * T
    u = amplitude * scipy.signal.chirp(t, band_Hz[0], t[-1], band_Hz[1], method="logarithmic")
    return np.asarray(u * scipy.signal.windows.tukey(steps, 0.04), dtype=float)


@dataclass(frozen=True)
class Log:
    t: FloatArray
    T_M: FloatArray  # the torque command as logged
    theta_M: FloatArray
    theta_L: FloatArray
    excitation: FloatArray

    def text(self, columns: tuple[str, ...] = ("t", "T_M", "theta_M")) -> str:
        data = [getattr(self, c) for c in columns]
        rows = [",".join(repr(float(x)) for x in row) for row in zip(*data, strict=True)]
        return ",".join(columns) + "\n" + "\n".join(rows) + "\n"


def simulate(
    joint: Joint,
    excitation: FloatArray,
    *,
    T: float = 1e-4,
    delay: int = 1,
    counts: int | None = 65536,
    angle_noise: float = 0.0,
    coulomb: float = 0.0,
    pd: tuple[float, float] | None = None,
    clip: float | None = None,
    substeps: int = 4,
    seed: int = 0,
) -> Log:
    """A test log. ``pd = (K_p, K_d)``: the torque command is ``r − K_p y − K_d (y_k −
    y_{k−1})/T`` on the measured angle ``y`` (``r`` the excitation), else the excitation itself;
    ``clip``: the drive saturates the applied torque at ±clip while the log keeps the command."""
    steps = excitation.size
    h = T / substeps
    Phi, Gam = discretise(joint, T, h)
    P = [[float(Phi[i, j]) for j in range(4)] for i in range(4)]
    G = [float(g) for g in Gam]
    rng = np.random.default_rng(seed)
    noise = rng.normal(0.0, angle_noise, steps) if angle_noise > 0 else np.zeros(steps)
    q = None if counts is None else 2 * math.pi / counts
    x = [0.0, 0.0, 0.0, 0.0]
    command = np.zeros(steps)
    theta_M = np.zeros(steps)
    theta_L = np.zeros(steps)
    pending = [0.0] * delay
    y_prev = 0.0
    for k in range(steps):
        th = x[0] if q is None else round(x[0] / q) * q
        y = th + float(noise[k])
        thl = x[2] if q is None else round(x[2] / q) * q
        theta_M[k], theta_L[k] = y, thl
        u = float(excitation[k])
        if pd is not None:
            u -= pd[0] * y + pd[1] * (y - y_prev) / T
        y_prev = y
        command[k] = u
        pending.append(u)
        applied = pending.pop(0)
        if clip is not None:
            applied = max(-clip, min(clip, applied))
        for _ in range(substeps):
            w = x[1]
            tq = applied - (coulomb * (1.0 if w > 0 else -1.0 if w < 0 else 0.0))
            x = [
                P[i][0] * x[0] + P[i][1] * x[1] + P[i][2] * x[2] + P[i][3] * x[3] + G[i] * tq
                for i in range(4)
            ]
    t = np.arange(steps) * T
    return Log(
        np.asarray(t, dtype=float), command, theta_M, theta_L, np.asarray(excitation, dtype=float)
    )
