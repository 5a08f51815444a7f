"""Output helpers: deterministic JSON and all-or-nothing writes into an output directory."""

from __future__ import annotations

import json
import math
import os
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

__all__ = ["StagedOutput", "atomic_write_bytes", "dumps_json", "staged_output"]


def _clean(value: Any) -> Any:
    """JSON-safe copy: numpy scalars to Python, non-finite floats to strings."""
    if isinstance(value, dict):
        return {str(k): _clean(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_clean(v) for v in value]
    if hasattr(value, "item") and not isinstance(value, str):  # numpy scalar
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return "inf" if value > 0 else "-inf" if value < 0 else "nan"
    return value


def dumps_json(data: Any) -> str:
    """Deterministic, readable JSON (sorted keys, two-space indent, trailing newline)."""
    return json.dumps(_clean(data), indent=2, sort_keys=True, ensure_ascii=False) + "\n"


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    """Write to a temporary file beside ``path`` and rename it into place."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


class StagedOutput:
    """Files collected in memory and written only when the whole job has succeeded."""

    def __init__(self, root: Path) -> None:
        self.root = root
        self._files: dict[str, bytes] = {}

    def write_bytes(self, name: str, payload: bytes) -> None:
        self._files[name] = payload

    def write_text(self, name: str, text: str) -> None:
        self._files[name] = text.encode("utf-8")

    def write_json(self, name: str, data: Any) -> None:
        self.write_text(name, dumps_json(data))

    @property
    def names(self) -> list[str]:
        return sorted(self._files)

    def commit(self) -> list[Path]:
        written = []
        for name in sorted(self._files):
            target = self.root / name
            atomic_write_bytes(target, self._files[name])
            written.append(target)
        return written


@contextmanager
def staged_output(root: str | Path) -> Iterator[StagedOutput]:
    """Collect outputs; on success rename each into ``root``; on error write nothing."""
    stage = StagedOutput(Path(root))
    yield stage
    stage.commit()
