"""What every stage of the pipeline shares: read-only mappings and the study check."""

from __future__ import annotations

from collections.abc import Iterator, Mapping
from typing import TYPE_CHECKING, Any

from srcdob.errors import InputError
from srcdob.params import Study

if TYPE_CHECKING:
    from srcdob.optimise.config import TuningSpec

__all__ = ["FrozenMapping", "check_study", "frozen", "tuning_spec"]


class FrozenMapping(Mapping[str, Any]):
    """A read-only mapping of a result object; unlike ``types.MappingProxyType`` it pickles,
    so that results can come back from worker processes (a robot's joints run in parallel).

    >>> m = FrozenMapping({"a": 1})
    >>> m["a"], dict(m) == {"a": 1}, m == {"a": 1}
    (1, True, True)
    """

    __slots__ = ("_data",)

    def __init__(self, data: Mapping[str, Any]) -> None:
        self._data = dict(data)

    def __getitem__(self, key: str) -> Any:
        return self._data[key]

    def __iter__(self) -> Iterator[str]:
        return iter(self._data)

    def __len__(self) -> int:
        return len(self._data)

    def __repr__(self) -> str:
        return f"FrozenMapping({self._data!r})"


def frozen(mapping: Mapping[str, Any]) -> Mapping[str, Any]:
    return FrozenMapping(mapping)


def tuning_spec(study: Study, controller: str | None = None) -> TuningSpec:
    """The study's ``[tuning]`` settings (``controller`` overrides ``[tuning].controller``)."""
    from srcdob.optimise.config import TuningSpec

    return TuningSpec.from_study(study, controller)


def check_study(study: object) -> TuningSpec:
    """A :class:`Study` whose every section is valid, ``[tuning]`` included (a stage that does
    not tune still rejects a malformed one; light: no casadi is imported); its tuning spec."""
    if not isinstance(study, Study):
        raise InputError("study", study, "must be a Study (srcdob.load_study)")
    return tuning_spec(study)
