"""Output helpers: deterministic JSON and all-or-nothing writes into an output directory."""

from __future__ import annotations

import ctypes
import errno
import fcntl
import hashlib
import json
import math
import os
import select
import shutil
import stat
import tempfile
import time
from collections.abc import Iterator, Mapping, Sequence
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
    "add_to_output",
    "atomic_write_bytes",
    "check_output_folder",
    "clean_staging",
    "dumps_json",
    "foreign_entries",
    "journal_write",
    "list_in_manifest",
    "read_manifest",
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


STREAM_SECONDS = 10.0  # how long a FIFO, socket or device may take to deliver its text


def _read_stream(path: str | Path, field: str, limit: int, what: str) -> bytes:
    """The bytes of a FIFO, socket or character device, read without blocking forever: at
    most ``STREAM_SECONDS`` in all, at most ``limit`` bytes."""
    text_path = str(path)
    fd = os.open(path, os.O_RDONLY | os.O_NONBLOCK)
    chunks: list[bytes] = []
    size = 0
    deadline = time.monotonic() + STREAM_SECONDS
    try:
        while True:
            try:
                chunk = os.read(fd, 1 << 16)  # b"" at once: the end, or a FIFO with no writer
            except BlockingIOError:  # a writer that has not written yet: wait, bounded
                left = deadline - time.monotonic()
                ready, _, _ = select.select([fd], [], [], max(left, 0.0))
                if not ready:
                    raise InputError(
                        field,
                        text_path,
                        f"delivered no end of its text within {STREAM_SECONDS:g} s",
                    ) from None
                continue
            if not chunk:
                break
            chunks.append(chunk)
            size += len(chunk)
            if size > limit:
                raise InputError(
                    field, text_path, f"larger than {limit} bytes, the limit for a {what}"
                )
    finally:
        os.close(fd)
    if not size:
        raise InputError(field, text_path, "is empty (a FIFO or device nobody writes to?)")
    return b"".join(chunks)


def read_text_file(path: str | Path, field: str, limit: int, what: str = "file") -> str:
    """The text of a UTF-8 file (a byte-order mark is allowed), or an :class:`InputError`
    naming ``field`` and the path: unreadable, larger than ``limit`` bytes (checked while
    reading, so ``/dev/zero`` is no problem), or not UTF-8. A FIFO, socket or character
    device (``/dev/stdin``, a pipe) is read once, without waiting more than
    ``STREAM_SECONDS`` for it (a FIFO with no writer is empty, never a hang); a folder or
    a block device is refused.

    >>> read_text_file("/dev/zero", "--config", 1024, "study")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: --config = '/dev/zero': larger than 1024 bytes, the limit for a study
    """
    text_path = str(path)
    try:
        mode = os.stat(path).st_mode
        if stat.S_ISDIR(mode):
            raise IsADirectoryError(errno.EISDIR, os.strerror(errno.EISDIR), text_path)
        if stat.S_ISREG(mode):
            with open(path, "rb") as handle:
                payload = handle.read(limit + 1)
        elif stat.S_ISFIFO(mode) or stat.S_ISCHR(mode) or stat.S_ISSOCK(mode):
            payload = _read_stream(path, field, limit, what)
        else:
            raise InputError(field, text_path, "is not a regular file, a pipe or a device")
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
_MANIFEST_HEAD = "# srcdob output 2: the files srcdob wrote into this folder (sha256 name)"
_FOLDER = "-"  # the digest column of a subfolder's line
_STAGING = ".srcdob-"  # staging folders beside an output: .<name>.srcdob-<random>


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


def _manifest_text(entries: Mapping[str, Sequence[str] | None]) -> str:
    """A folder's manifest: per file its accepted digests (``sha256`` hex, comma-separated),
    per subfolder ``-`` and the name with a trailing ``/``."""
    lines = [_MANIFEST_HEAD]
    for name in sorted(entries):
        digests = entries[name]
        if digests is None:
            lines.append(f"{_FOLDER} {name}/")
        else:
            lines.append(f"{','.join(digests)} {name}")
    return "\n".join(lines) + "\n"


def _parse_manifest(text: str) -> dict[str, tuple[str, ...] | None] | None:
    lines = text.splitlines()
    if not lines or lines[0] != _MANIFEST_HEAD:
        return None
    out: dict[str, tuple[str, ...] | None] = {}
    for line in lines[1:]:
        digest, sep, name = line.partition(" ")
        if not sep or not name or "/" in name.rstrip("/") or name in (".", "..", "./", "../"):
            return None
        if digest == _FOLDER and name.endswith("/"):
            out[name[:-1]] = None
            continue
        digests = tuple(digest.split(","))
        if name.endswith("/") or not all(len(d) == 64 and _is_hex(d) for d in digests):
            return None
        out[name] = digests
    return out


def read_manifest(folder: Path) -> dict[str, tuple[str, ...] | None] | None:
    """The entries of ``folder``'s manifest (file name → accepted digests, subfolder name →
    ``None``), or ``None`` when there is no manifest srcdob wrote (missing, unreadable,
    another format: a manifest alone does not make a folder srcdob's)."""
    try:
        return _parse_manifest((folder / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError):
        return None


def _is_hex(text: str) -> bool:
    return all(c in "0123456789abcdef" for c in text)


def _digest_at(fd: int, name: str) -> str | None:
    """The sha256 of the file ``name`` in the folder ``fd`` (``None``: it is gone)."""
    try:
        handle = os.open(name, os.O_RDONLY | os.O_NOFOLLOW, dir_fd=fd)
    except FileNotFoundError:
        return None
    digest = hashlib.sha256()
    with os.fdopen(handle, "rb") as stream:
        for block in iter(lambda: stream.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _foreign_at(fd: int, prefix: str) -> list[str]:
    try:
        text = _digest_text_at(fd)
    except OSError:
        text = None
    manifest = _parse_manifest(text) if text is not None else None
    found: list[str] = []
    with os.scandir(fd) as listing:
        entries = sorted(listing, key=lambda e: e.name)
    for entry in entries:
        name = entry.name
        if name == MANIFEST and manifest is not None:
            continue
        shown = f"{prefix}{name}"
        listed = manifest.get(name, "absent") if manifest is not None else "absent"
        try:
            if entry.is_symlink() or listed == "absent":
                found.append(shown)
            elif listed is None:
                if not entry.is_dir(follow_symlinks=False):
                    found.append(shown)
                    continue
                sub = os.open(name, os.O_RDONLY | os.O_DIRECTORY | os.O_NOFOLLOW, dir_fd=fd)
                try:
                    found += _foreign_at(sub, f"{shown}/")
                finally:
                    os.close(sub)
            elif not entry.is_file(follow_symlinks=False):
                found.append(shown)
            else:
                digest = _digest_at(fd, name)
                if digest is not None and digest not in listed:
                    found.append(f"{shown} (changed since srcdob wrote it)")
        except FileNotFoundError:
            continue  # removed meanwhile (an older set of a concurrent run going away)
    return found


def _digest_text_at(fd: int) -> str | None:
    try:
        handle = os.open(MANIFEST, os.O_RDONLY | os.O_NOFOLLOW, dir_fd=fd)
    except (FileNotFoundError, OSError):
        return None
    with os.fdopen(handle, "rb") as stream:
        try:
            return stream.read(1 << 24).decode("utf-8")
        except UnicodeDecodeError:
            return None


def foreign_entries(folder: Path) -> list[str]:
    """What in ``folder`` srcdob did not write, as paths relative to it: every entry its
    manifest does not list (all of them without a valid manifest), a file whose content is not
    one srcdob wrote (changed since), a link, anything but a file or a folder; subfolders
    checked the same way. Empty: the folder is srcdob's to replace as a whole. The folder is
    read through one handle, so a concurrent run swapping it meanwhile cannot mix two sets."""
    try:
        fd = os.open(folder, os.O_RDONLY | os.O_DIRECTORY)
    except OSError:
        return ["."]
    try:
        return _foreign_at(fd, "")
    finally:
        os.close(fd)


def _target(root: str | Path) -> Path:
    """Where output for ``root`` goes: through a symbolic link, the folder it points to."""
    path = Path(root)
    return path.resolve() if path.is_symlink() else path


def check_output_folder(root: str | Path, field: str = "out") -> Path:
    """``root`` as a folder srcdob may (re)write as a whole, or an :class:`InputError` naming
    ``field``: it must not be a file or lie under one, and if it exists it must be empty or
    hold only what srcdob wrote there (:func:`foreign_entries`: every file listed in its
    manifest with the content srcdob wrote); a folder holding anything else is never touched.
    A symbolic link is followed: the output goes where it points. The folder to write.

    >>> check_output_folder("/dev/null")
    Traceback (most recent call last):
    ...
    srcdob.errors.InputError: out = '/dev/null': is not a folder
    """
    text = str(root)
    path = _target(root)
    if path.exists() or path.is_symlink():
        if not path.is_dir():
            raise InputError(field, text, "is not a folder")
        if not os.access(path, os.R_OK | os.X_OK):
            raise InputError(field, text, "cannot be read: permission denied")
        foreign = foreign_entries(path)
        if foreign:
            shown = ", ".join(foreign[:3]) + (
                f" and {len(foreign) - 3} more" if len(foreign) > 3 else ""
            )
            raise InputError(
                field,
                text,
                f"holds what srcdob did not write ({shown}); move it out or choose a new or "
                "empty folder: nothing of yours is replaced",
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


def _check_file_target(path: Path, field: str) -> Path:
    target = path.resolve() if path.is_symlink() else path
    if (target.exists() or target.is_symlink()) and not target.is_file():
        kind = "a folder" if target.is_dir() else "not a regular file (a device, FIFO or socket)"
        raise InputError(field, str(path), f"is {kind}: srcdob writes a file only over a file")
    return target


def atomic_write_bytes(path: Path, payload: bytes, field: str = "out") -> None:
    """Write to a temporary file beside ``path`` and rename it into place (mode from the
    umask, as for any file the user creates). Never over a folder, a device, a FIFO or a
    socket (an :class:`InputError` naming ``field``); through a link, where it points."""
    path = _check_file_target(Path(path), field)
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


def add_to_output(root: Path, files: Mapping[str, bytes], field: str = "out") -> list[Path]:
    """Replace or add ``files`` (names relative to ``root``, ``/`` for a subfolder) in a folder
    srcdob wrote, keeping each manifest true at every instant: the manifest first accepts the
    old and the new content of a file, then the file is replaced atomically, then the
    manifest keeps only the new content (``srcdob report --from DIR`` rewriting the report of
    a finished run)."""
    root = check_output_folder(root, field)
    written = []
    for name in sorted(files):
        folder = root
        parts = name.split("/")
        for part in parts[:-1]:
            list_in_manifest(folder, part, folder_entry=True)
            folder = folder / part
        journal_write(folder, parts[-1], files[name], field)
        written.append(root / name)
    return written


def list_in_manifest(folder: Path, name: str, folder_entry: bool = False) -> None:
    """Add the subfolder (``folder_entry``) or file ``name`` to ``folder``'s manifest,
    creating the folder and the manifest, so that what srcdob writes there next (a running
    sweep's journal) is recognised as srcdob's."""
    folder.mkdir(parents=True, exist_ok=True)
    entries: dict[str, tuple[str, ...] | None] = dict(read_manifest(folder) or {})
    if folder_entry and name in entries and entries[name] is None:
        return
    entries[name] = None if folder_entry else entries.get(name) or ()
    atomic_write_bytes(folder / MANIFEST, _manifest_text(entries).encode())


def journal_write(folder: Path, name: str, payload: bytes, field: str = "out") -> None:
    """Write the file ``name`` into ``folder`` (srcdob's), its manifest true at every instant:
    first listed with its old and new digests, then written atomically, then listed with the
    new digest alone; a kill at any point leaves a folder srcdob recognises as its own."""
    folder.mkdir(parents=True, exist_ok=True)
    entries: dict[str, tuple[str, ...] | None] = dict(read_manifest(folder) or {})
    digest = hashlib.sha256(payload).hexdigest()
    entries[name] = (*(entries.get(name) or ()), digest)
    atomic_write_bytes(folder / MANIFEST, _manifest_text(entries).encode(), field)
    atomic_write_bytes(folder / name, payload, field)
    entries[name] = (digest,)
    atomic_write_bytes(folder / MANIFEST, _manifest_text(entries).encode(), field)


class StagedOutput:
    """Files collected in memory and written only when the whole job has succeeded:
    :meth:`commit` builds them in a staging folder beside ``root`` and puts that folder in
    place as a whole (an error, Ctrl-C or a kill at any point leaves the previous results).
    :meth:`folder` gives a view that writes into a subfolder."""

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
        """Write every file into a new staging folder beside the root, then swap it in."""
        if self._prefix:
            raise RuntimeError("commit the root stage, not a folder view")
        if not self._files:
            return []
        root = check_output_folder(self.root, self.field)  # again: it may have changed
        parent = root.absolute().parent
        parent.mkdir(parents=True, exist_ok=True)
        mode = 0o777 & ~_umask()
        lock = _lock_staging(root)  # shared while this commit stages (clean_staging)
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{root.name}{_STAGING}", dir=parent))
            try:
                os.chmod(tmp, mode)
                folders: dict[Path, dict[str, tuple[str, ...] | None]] = {tmp: {}}
                for name in sorted(self._files):
                    target = tmp / name
                    for level in reversed(target.relative_to(tmp).parents[:-1]):
                        folder = tmp / level
                        if folder not in folders:
                            folder.mkdir(mode=mode)
                            folders[folder] = {}
                            folders[folder.parent][folder.name] = None
                    payload = self._files[name]
                    target.write_bytes(payload)
                    folders[target.parent][target.name] = (hashlib.sha256(payload).hexdigest(),)
                for folder, entries in folders.items():
                    (folder / MANIFEST).write_text(_manifest_text(entries), "utf-8")
                _swap(tmp, root, self.field)
            except BaseException:
                shutil.rmtree(tmp, ignore_errors=True)
                raise
        finally:
            os.close(lock)
        return [root / name for name in sorted(self._files)]


def _is_staging(entry: Path, root: Path) -> bool:
    name = entry.name
    if name.startswith(f".{root.name}{_STAGING}") and name != _lock_name(root):
        return entry.is_dir() and not entry.is_symlink()
    # the staging folders of earlier srcdob versions: .<name>.<random>.new / .old
    legacy = name.startswith(f".{root.name}.") and name.endswith((".new", ".old"))
    return legacy and entry.is_dir() and (entry / MANIFEST).exists()


def _lock_name(root: Path) -> str:
    return f".{root.name}{_STAGING}lock"


def _lock_staging(root: Path) -> int:
    """The staging lock of ``root`` (a file beside it), held shared by every commit while
    it stages; first, when no commit holds it, the stale staging folders are removed."""
    fd = os.open(root.absolute().parent / _lock_name(root), os.O_RDWR | os.O_CREAT, 0o666)
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except OSError:
            pass  # another commit is staging: its folders are not stale
        else:
            clean_staging(root)
        fcntl.flock(fd, fcntl.LOCK_SH)
    except BaseException:
        os.close(fd)
        raise
    return fd


def clean_staging(root: Path) -> list[Path]:
    """Remove the staging folders beside ``root`` (left by a run that was killed while it
    committed); the removed paths. Called by a commit that holds the staging lock
    exclusively, so that no other commit is staging."""
    parent = root.absolute().parent
    try:
        candidates = sorted(parent.iterdir())
    except OSError:
        return []
    removed = []
    for entry in candidates:
        if _is_staging(entry, root):
            shutil.rmtree(entry, ignore_errors=True)
            removed.append(entry)
    return removed


_SWAP_TRIES = 8  # looks at the output's place while concurrent commits keep changing it
_AT_FDCWD = -100
_RENAME_EXCHANGE = 2


def _exchange(a: Path, b: Path) -> bool:
    """Exchange the paths ``a`` and ``b`` atomically (Linux ``renameat2`` with
    ``RENAME_EXCHANGE``); ``False`` where the system or the file system cannot."""
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        renameat2 = libc.renameat2
    except (OSError, AttributeError):
        return False
    result = renameat2(_AT_FDCWD, os.fsencode(a), _AT_FDCWD, os.fsencode(b), _RENAME_EXCHANGE)
    if result == 0:
        return True
    err = ctypes.get_errno()
    if err in (errno.ENOSYS, errno.EINVAL, errno.EOPNOTSUPP):
        return False
    raise OSError(err, os.strerror(err), str(b))


def _removable(moved: Path) -> bool:
    """Whether ``moved``, just moved out of the output's place, may be removed: a real
    folder, empty or holding only what srcdob wrote (:func:`foreign_entries`)."""
    return moved.is_dir() and not moved.is_symlink() and not foreign_entries(moved)


def _not_ours(root: Path, field: str) -> InputError:
    return InputError(
        field, str(root), "something srcdob did not write appeared there while the results "
        "were staged; it is left as it was: move it out or choose a new or empty folder",
    )  # fmt: skip


def _swap(new: Path, root: Path, field: str = "out") -> None:
    """Put the folder ``new`` where ``root`` is, ``root`` replaced as a whole: at every instant
    ``root`` is either the old set or the new one (an atomic exchange, then the old set
    removed from where ``new`` was). Without an atomic exchange (not Linux), two renames:
    between them ``root`` is briefly missing, the old set beside it.

    Concurrent commits into one folder: another commit's set may arrive between the look and
    the rename, or leave between the look and the exchange; this one looks again and replaces
    what is there, whole (the later wins). What arrived is removed only when it is srcdob's
    (:func:`_removable`): anything else is put back and an :class:`InputError` names
    ``field``."""
    for _ in range(_SWAP_TRIES):
        if not (root.exists() or root.is_symlink()):
            try:
                os.rename(new, root)
                return
            except OSError as err:  # another commit's set arrived meanwhile: replace it
                if err.errno == errno.ENOTDIR:  # a file arrived: not srcdob's
                    raise _not_ours(root, field) from None
                if err.errno not in (errno.ENOTEMPTY, errno.EEXIST):
                    raise
                continue
        try:
            exchanged = _exchange(new, root)
        except FileNotFoundError:  # it went away meanwhile: look again
            continue
        if exchanged:
            if not _removable(new):  # not srcdob's (it arrived after the folder's check)
                _exchange(new, root)
                raise _not_ours(root, field)
            shutil.rmtree(new, ignore_errors=True)  # the old set now
            return
        old = Path(tempfile.mkdtemp(prefix=f".{root.name}{_STAGING}", dir=new.parent))
        os.rmdir(old)
        try:
            os.rename(root, old)
        except FileNotFoundError:  # it went away meanwhile: look again
            continue
        if not _removable(old):
            os.rename(old, root)
            raise _not_ours(root, field)
        try:
            os.rename(new, root)
        except OSError as err:
            if err.errno in (errno.ENOTEMPTY, errno.EEXIST):  # a newer set arrived between
                shutil.rmtree(old, ignore_errors=True)  # the two renames: replace it in turn
                continue
            os.rename(old, root)  # put the previous results back
            raise
        shutil.rmtree(old, ignore_errors=True)
        return
    raise OSError(errno.EBUSY, "other commits kept replacing it meanwhile", str(root))


@contextmanager
def staged_output(root: str | Path, field: str = "out") -> Iterator[StagedOutput]:
    """Collect outputs; on success move them into ``root`` as a whole; on error write nothing.
    The folder is checked first (:func:`check_output_folder`)."""
    stage = StagedOutput(check_output_folder(root, field), field)
    yield stage
    stage.commit()
