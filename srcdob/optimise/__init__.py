"""Tuning (casadi), certificates and fits (cvxpy): imported as ``srcdob.optimise``."""
