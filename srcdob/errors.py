"""Error types shared by every part of srcdob."""

from __future__ import annotations

import re
from collections.abc import Mapping

__all__ = ["CheckFailed", "InputError"]


class InputError(ValueError):
    """Bad user input: names the field and the value.

    A library function names its Python parameter (``workers``, ``n``) or the study field
    (``plant.J_M``); the CLI renames parameters to its flags (:meth:`renamed`) and turns the
    error into one line on stderr and exit code 2.

    >>> str(InputError("plant.J_M", -1.0, "must be > 0"))
    'plant.J_M = -1.0: must be > 0'
    >>> str(InputError("workers", 0, "must be >= 1").renamed({"workers": "--workers"}))
    '--workers = 0: must be >= 1'
    """

    def __init__(self, field: str, value: object, problem: str) -> None:
        self.field = field
        self.value = value
        self.problem = problem
        super().__init__(f"{field} = {value!r}: {problem}")

    def renamed(self, names: Mapping[str, str]) -> InputError:
        """The same error with the field's first name (before any ``.`` or ``[``) replaced
        through ``names``; itself when ``names`` has no entry for it."""
        head = re.split(r"[.\[]", self.field, maxsplit=1)[0]
        if head not in names:
            return self
        return InputError(names[head] + self.field[len(head) :], self.value, self.problem)


class CheckFailed(RuntimeError):
    """A verification failed or a specification is infeasible (CLI exit code 1)."""
