"""What every section of the report reads: the results, the study, and the JSON of the output
files whose numbers the report quotes (so that each quoted number is that file's number)."""

from __future__ import annotations

import json
from collections.abc import Iterable
from typing import TYPE_CHECKING, Any

from srcdob.io import dumps_json

if TYPE_CHECKING:
    from srcdob.pipeline import StudyResults
    from srcdob.reports.codegen.library import Library
    from srcdob.reports.document import Block

__all__ = ["Context"]


class Context:
    """The results being reported and the sections built so far."""

    def __init__(self, results: StudyResults, codegen: Library | None = None) -> None:
        self.r = results
        self.codegen = codegen
        self.study = results.study
        self.sections: list[dict[str, Any]] = []
        self.gains: dict[str, Any] | None = None
        self.certs: dict[str, Any] | None = None
        self.summary: dict[str, Any] | None = None
        if results.tuning is not None:
            from srcdob.optimise.tables import to_json

            self.gains = json.loads(to_json(results.tuning.table))
        if results.certificates is not None:
            self.certs = json.loads(dumps_json(results.certificates.as_dict()))
        if results.analysis is not None:
            self.summary = json.loads(dumps_json(results.analysis.summary()))

    @property
    def analysed(self) -> str:
        """Whose gains the analysed controllers have: paper, tuned or given."""
        return str((self.summary or {}).get("label", "paper"))

    @property
    def analysed_whose(self) -> str:
        return {"paper": "paper's", "tuned": "tuned", "given": "given"}.get(
            self.analysed, self.analysed
        )

    def name(self, key: str) -> str:
        """The name a reader sees for a design of the results, by its key (the analysed
        ``"src+srcdob"``, ``"pid+dob"``, the tuned robust design, the tuned baseline, an ideal
        loop's ``"… (continuous)"``): the controller and whose gains."""
        from srcdob.pipeline import BASELINE, TUNED
        from srcdob.reports.report.text import design_name

        base = key.removesuffix(" (continuous)")
        suffix = ", continuous" if base != key else ""
        if base == TUNED:
            return design_name("src+srcdob", "tuned") + suffix
        if base == BASELINE:
            return design_name("pid+dob", "tuned") + suffix
        return design_name(base, self.analysed) + suffix

    def style_key(self, key: str) -> str:
        """The key a design is drawn under (its colour, marker and line style): the analysed
        designs are drawn as the tuned ones where they are the tuned designs."""
        from srcdob.pipeline import BASELINE, TUNED

        if self.analysed != "tuned":
            return key
        return {"src+srcdob": TUNED, "pid+dob": BASELINE}.get(key, key)

    def names(self, keys: Iterable[str]) -> dict[str, str]:
        return {key: self.name(key) for key in keys}

    @property
    def tuned_apart(self) -> bool:
        """Whether the tuned robust design is shown beside the analysed controllers (not when
        they are the tuned designs already: the paper's gains unstable on this study)."""
        tuned = self.r.tuned
        if tuned is None or tuned.controller is None:
            return False
        a = self.r.analysis
        return a is None or not any(
            c.name == tuned.controller.name
            and c.omega_C == tuned.controller.omega_C
            and c.omega_Q == tuned.controller.omega_Q
            for c in a.controllers.values()
        )

    @property
    def true_J_L(self) -> float | None:
        """J_L of the true plant of analysis and simulation (``None``: neither ran)."""
        if self.r.analysis is not None:
            return float(self.r.analysis.true_plant.J_L)
        if self.r.simulation is not None:
            return float(self.r.simulation.true_plant.J_L)
        return None

    @property
    def true_rule(self) -> str:
        if self.r.analysis is not None:
            return self.r.analysis.true_plant_rule
        if self.r.simulation is not None:
            return self.r.simulation.true_plant_rule
        return "paper"

    def section(self, ident: str, title: str, blocks: list[Block], level: int = 1) -> None:
        self.sections.append({"id": ident, "title": title, "level": level, "blocks": blocks})
