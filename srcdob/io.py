"""Output helpers: deterministic JSON and all-or-nothing writes into an output directory."""

from __future__ import annotations

import json
import math
import os
import shutil
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

from srcdob.errors import InputError

__all__ = [
    "GAINS_FILE_LIMIT",
    "MANIFEST",
    "STUDY_FILE_LIMIT",
    "TRAJECTORY_FILE_LIMIT",
    "StagedOutput",
    "atomic_write_bytes",
    "check_output_folder",
    "dumps_json",
    "read_text_file",
    "staged_output",
]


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


# the largest input files read (bytes): a study, a gains.json, a trajectory CSV
STUDY_FILE_LIMIT = 1 << 20
GAINS_FILE_LIMIT = 16 << 20
TRAJECTORY_FILE_LIMIT = 256 << 20


def read_text_file(path: str | Path, field: str, limit: int, what: str = "file") -> str:
    """The text of a UTF-8 file (a byte-order mark is allowed), or an :class:`InputError`
    naming ``field`` and the path: unreadable, larger than ``limit`` bytes (checked while
    reading, so ``/dev/zero`` is no problem), or not UTF-8.

    >>> read_text_file("/dev/zero", "--config", 1024, "study")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: --config = '/dev/zero': larger than 1024 bytes, the limit for a study
    """
    text_path = str(path)
    try:
        with open(path, "rb") as handle:
            payload = handle.read(limit + 1)
    except OSError as err:
        raise InputError(field, text_path, err.strerror or "cannot be read") from None
    if len(payload) > limit:
        raise InputError(field, text_path, f"larger than {limit} bytes, the limit for a {what}")
    try:
        return payload.decode("utf-8-sig")
    except UnicodeDecodeError as err:
        raise InputError(
            field,
            text_path,
            f"not UTF-8 text (byte {err.start}: {payload[err.start : err.start + 1]!r})",
        ) from None


MANIFEST = ".srcdob-output"  # in every folder srcdob writes: the files it wrote there


def atomic_write_bytes(path: Path, payload: bytes) -> None:
    """Write to a temporary file beside ``path`` and rename it into place (mode from the
    umask, as for any file the user creates)."""
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as handle:
            handle.write(payload)
        os.chmod(tmp, 0o666 & ~_umask())
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def check_output_folder(root: str | Path, field: str = "out") -> Path:
    """``root`` as a folder srcdob may (re)write as a whole, or an :class:`InputError` naming
    ``field``: it must not be a file or lie under one, and if it exists it must be empty or
    hold a :data:`MANIFEST` (a folder srcdob wrote before: it is replaced as a whole, so stale
    files of an older run go with it; a folder with other files is never touched).

    >>> check_output_folder("/dev/null")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: out = '/dev/null': is not a folder
    """
    path = Path(root)
    text = str(root)
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise InputError(field, text, "is not a folder")
        try:
            entries = [p.name for p in path.iterdir()]
        except OSError as err:
            raise InputError(field, text, err.strerror or "cannot be read") from None
        if entries and MANIFEST not in entries:
            raise InputError(
                field,
                text,
                f"holds files srcdob did not write (no {MANIFEST}); choose a new or empty "
                "folder, so that nothing of yours is replaced",
            )
        parent = path.resolve().parent
    else:
        parent = path.absolute().parent
        while not parent.exists():
            parent = parent.parent
        if not parent.is_dir():
            raise InputError(field, text, f"lies under {parent}, which is not a folder")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InputError(field, text, f"cannot write into {parent}: permission denied")
    return path


class StagedOutput:
    """Files collected in memory and written only when the whole job has succeeded:
    :meth:`commit` builds them in a temporary folder beside ``root`` and moves that folder
    into place as a whole (an error or Ctrl-C at any point leaves the previous results
    intact). :meth:`folder` gives a view that writes into a subfolder."""

    def __init__(self, root: Path, field: str = "out") -> None:
        self.root = root
        self.field = field
        self._files: dict[str, bytes] = {}
        self._prefix = ""

    def folder(self, name: str) -> StagedOutput:
        """A view of this stage whose names are relative to the subfolder ``name``."""
        view = StagedOutput(self.root / name, self.field)
        view._files = self._files
        view._prefix = f"{self._prefix}{name}/"
        return view

    def write_bytes(self, name: str, payload: bytes) -> None:
        self._files[self._prefix + name] = payload

    def write_text(self, name: str, text: str) -> None:
        self.write_bytes(name, text.encode("utf-8"))

    def write_json(self, name: str, data: Any) -> None:
        self.write_text(name, dumps_json(data))

    @property
    def names(self) -> list[str]:
        """The names staged in this view (relative to it), sorted."""
        n = len(self._prefix)
        return sorted(k[n:] for k in self._files if k.startswith(self._prefix))

    def commit(self) -> list[Path]:
        """Write every file into a new folder beside the root, then swap it in."""
        if self._prefix:
            raise RuntimeError("commit the root stage, not a folder view")
        if not self._files:
            return []
        root = check_output_folder(self.root, self.field)
        parent = root.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        mode = 0o777 & ~_umask()
        tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}.", suffix=".new", dir=parent))
        try:
            os.chmod(tmp, mode)
            folders: dict[Path, list[str]] = {tmp: []}
            for name in sorted(self._files):
                target = tmp / name
                for level in reversed(target.relative_to(tmp).parents[:-1]):
                    folder = tmp / level
                    if folder not in folders:
                        folder.mkdir(mode=mode)
                        folders[folder] = []
                        folders[folder.parent].append(folder.name + "/")
                target.write_bytes(self._files[name])
                folders[target.parent].append(target.name)
            for folder, entries in folders.items():
                (folder / MANIFEST).write_text("\n".join(sorted(entries)) + "\n", "utf-8")
            _swap(tmp, root)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return [root / name for name in sorted(self._files)]


def _swap(new: Path, root: Path) -> None:
    """Put the folder ``new`` where ``root`` is (``root`` replaced as a whole)."""
    if not root.exists():
        os.rename(new, root)
        return
    old = Path(tempfile.mkdtemp(prefix=f".{root.name}.", suffix=".old", dir=new.parent))
    os.rmdir(old)
    os.rename(root, old)
    try:
        os.rename(new, root)
    except BaseException:
        os.rename(old, root)  # put the previous results back
        raise
    shutil.rmtree(old, ignore_errors=True)


@contextmanager
def staged_output(root: str | Path, field: str = "out") -> Iterator[StagedOutput]:
    """Collect outputs; on success move them into ``root`` as a whole; on error write nothing.
    The folder is checked first (:func:`check_output_folder`)."""
    stage = StagedOutput(check_output_folder(root, field), field)
    yield stage
    stage.commit()
