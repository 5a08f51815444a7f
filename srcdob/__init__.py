"""srcdob: robust resonance suppression for two-inertia servo joints (SRC + SRCDOB)."""

from srcdob.errors import CheckFailed, InputError
from srcdob.params import Implementation, Study, TwoInertiaParams, default_study, load_study

__all__ = [
    "CheckFailed",
    "Implementation",
    "InputError",
    "Study",
    "TwoInertiaParams",
    "default_study",
    "load_study",
]
__version__ = "0.1.0"
