"""The paper's hand-picked settings, written once (sections IV and VI, and the conclusion).

Section IV gives ω_C = 50π rad/s (read as "25 Hz") for SRC+SRCDOB, the conclusion 50·2π; both
with ω_Q = 600·2π rad/s. The PID+DOB baseline has ω_C = 30·2π and ω_Q = 25·2π rad/s. The true
plant of the paper's simulations has twice the nominal load inertia.

>>> [s.key for s in PAPER_SETTINGS]
['src+srcdob', 'src+srcdob (conclusion)', 'pid+dob']
>>> paper_setting("pid+dob").omega_C == 60 * math.pi
True
"""

from __future__ import annotations

import math
from dataclasses import dataclass

__all__ = ["PAPER_SETTINGS", "PAPER_TRUE_J_L_FACTOR", "PaperSetting", "paper_setting"]

_TWO_PI = 2 * math.pi


@dataclass(frozen=True)
class PaperSetting:
    """One hand-picked design of the paper: a ``key``, the controller type, ``ω_C`` and ``ω_Q``
    in rad/s, and the ``label`` under which tables show it."""

    key: str
    controller: str
    omega_C: float
    omega_Q: float
    label: str


PAPER_SETTINGS: tuple[PaperSetting, ...] = (
    PaperSetting(
        "src+srcdob", "src+srcdob", 50 * math.pi, 600 * _TWO_PI, "paper, section IV (omega_C = 50π)"
    ),
    PaperSetting(
        "src+srcdob (conclusion)",
        "src+srcdob",
        50 * _TWO_PI,
        600 * _TWO_PI,
        "paper, conclusion (omega_C = 50·2π)",
    ),
    PaperSetting(
        "pid+dob", "pid+dob", 30 * _TWO_PI, 25 * _TWO_PI, "paper (omega_C = 30·2π, omega_Q = 25·2π)"
    ),
)

# the true plant of the paper's simulations: J_L = 2 J_Ln
PAPER_TRUE_J_L_FACTOR = 2.0


def paper_setting(key: str) -> PaperSetting:
    """The setting with this ``key`` (``KeyError`` if none)."""
    for setting in PAPER_SETTINGS:
        if setting.key == key:
            return setting
    raise KeyError(key)
