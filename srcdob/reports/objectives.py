"""What the tuned objective (a study's ``[tuning] objective``) is, in words and as a column or
axis heading: ``"goals"`` is the largest normalised goal (no unit), ``"disturbance"`` the
worst-case integrated squared load-angle error (rad²·s), ``"bandwidth"`` and ``"mix"``
logarithms (:func:`srcdob.optimise.tune.objective_value`). Lower is better for every one."""

from __future__ import annotations

from collections.abc import Sequence

__all__ = ["objective_heading", "objective_label"]

# short forms (axis labels, column headings)
_AXES = {
    "goals": "largest normalised goal",
    "disturbance": "worst-case disturbance [rad²·s]",
    "bandwidth": "bandwidth objective −½ ln(ω_C ω_Q)",
    "mix": "mixed objective",
}
# what it means, in a sentence
_MEANINGS = {
    "goals": "the largest normalised goal; 1: as good as the paper's gains of that controller",
    "disturbance": "the worst-case disturbance objective, rad²·s",
    "bandwidth": "−½ ln(ω_C ω_Q), ω in rad/s",
    "mix": "(1 − w) ln J_v − w ½ ln(ω_C ω_Q), w the mix_weight",
}
# a table column's heading, unit in parentheses
_HEADINGS = {
    "goals": "objective (normalised)",
    "disturbance": "objective (rad²·s)",
    "bandwidth": "objective (−½ ln ω_C ω_Q)",
    "mix": "objective (mixed)",
}


def objective_label(kinds: Sequence[str], *, axis: bool = False) -> str:
    """What the tuned objective ``kinds`` is (several: a generic text); ``axis``: the short
    form of an axis label.

    >>> objective_label(["goals"], axis=True)
    'largest normalised goal'
    """
    if len(kinds) == 1:
        table = _AXES if axis else _MEANINGS
        return table.get(kinds[0], f"the {kinds[0]} objective")
    return "tuned objective" + (" (each front its own)" if kinds else "")


def objective_heading(kind: str) -> str:
    """A table column's heading for the value of objective ``kind``, with its unit.

    >>> objective_heading("disturbance")
    'objective (rad²·s)'
    """
    return _HEADINGS.get(kind, f"objective ({kind})")
