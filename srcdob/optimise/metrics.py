"""The worst-case metrics of a design over a load-inertia range: one definition of their keys.

Each metric is a field of a gain-table row (:class:`srcdob.optimise.tables.GainRow`), a column
of the sweep and comparison tables and a record of the robustness report, always under the key
listed here, with the ``J_L`` where the worst case occurs under :func:`worst_where`.

>>> WORST_KEYS[:2]
('worst_Ms', 'worst_disk_margin')
>>> worst_where("worst_gain_margin_dB")
'worst_gain_margin_J_L'
"""

from __future__ import annotations

__all__ = ["METRICS", "WORST_KEYS", "worst_where"]

# gain-table field -> (the robustness sample's attribute, True when larger is worse)
METRICS: dict[str, tuple[str, bool]] = {
    "worst_Ms": ("Ms", True),
    "worst_disk_margin": ("disk_margin", False),
    "worst_gain_margin_dB": ("gain_margin_dB", False),
    "worst_phase_margin_deg": ("phase_margin_deg", False),
    "worst_decay_rate": ("decay_rate", False),
    "worst_damping": ("damping", False),
}
WORST_KEYS: tuple[str, ...] = tuple(METRICS)


def worst_where(key: str) -> str:
    """The field that holds the ``J_L`` of the worst case ``key``."""
    return f"{key.removesuffix('_dB').removesuffix('_deg')}_J_L"
