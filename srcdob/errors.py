"""Error types shared by every part of srcdob."""

from __future__ import annotations

__all__ = ["CheckFailed", "InputError"]


class InputError(ValueError):
    """Bad user input: names the field and the value.

    The CLI turns it into one line on stderr and exit code 2.

    >>> str(InputError("plant.J_M", -1.0, "must be > 0"))
    'plant.J_M = -1.0: must be > 0'
    """

    def __init__(self, field: str, value: object, problem: str) -> None:
        self.field = field
        self.value = value
        self.problem = problem
        super().__init__(f"{field} = {value!r}: {problem}")


class CheckFailed(RuntimeError):
    """A verification failed or a specification is infeasible (CLI exit code 1)."""
