"""Symbolic derivations (sympy, exact) and identity checks: imported as ``srcdob.symbolic``."""
