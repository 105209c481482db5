"""Atomic outputs and the temporaries an interrupted run leaves behind.

Every output file or directory is first written under a hidden temporary name beside its target,
``.<target>.astrosins-<pid>-<token>.tmp``, and renamed over the target only once complete, so a
reader never sees half a file. A run killed with ``kill -9`` cannot remove its temporary; the next
run that writes into the same directory recognises such leftovers by that name and removes them
(:func:`sweep_stale`): the pid in the name is no longer alive, or it now belongs to a process that
started after the temporary was last written (the pid was reused). Temporaries of a live run are
never touched, so two runs writing into one directory do not disturb each other.
"""

from __future__ import annotations

import contextlib
import os
import re
import secrets
import shutil
import time
from collections.abc import Iterator
from pathlib import Path

TAG = "astrosins"
_STALE = re.compile(rf"^\..+\.{TAG}-(\d+)-[0-9a-f]+\.tmp$")
# Names of the earlier ``tempfile.mkstemp`` scheme (``.<target>.<8 random chars>.tmp``, no pid): removed
# when older than the current process, which cannot have written them.
_LEGACY = re.compile(r"^\.(.+)\.[a-z0-9_]{8}\.tmp$")
# A process start time is known to ~10 ms (clock ticks) and a file time to 1 ns; a margin of 1 s
# separates "started after the file was written" (pid reused) from rounding.
PID_REUSE_MARGIN_S = 1.0
_PROCESS_START_S = time.time()
_swept: set[Path] = set()


class OutputPathError(ValueError):
    """An output path that cannot be written (a directory where a file is wanted, a file in the way
    of a directory, no permission); raised before any work is done, so nothing is left behind."""


def default_mode(directory: bool = False) -> int:
    """The permissions a plain ``open``/``mkdir`` would give (0666 or 0777 less the umask)."""
    mask = os.umask(0)
    os.umask(mask)
    return (0o777 if directory else 0o666) & ~mask


def temporary_name(target: Path) -> Path:
    """A fresh temporary name beside ``target`` carrying this process's pid."""
    return target.with_name(f".{target.name}.{TAG}-{os.getpid()}-{secrets.token_hex(4)}.tmp")


def _process_started_after(pid: int, t_s: float) -> bool | None:
    """Whether process ``pid`` started after ``t_s`` (epoch seconds); None if that cannot be told."""
    try:
        import psutil  # a dependency of dask.distributed

        return bool(psutil.Process(pid).create_time() > t_s + PID_REUSE_MARGIN_S)
    except ImportError:
        return None
    except Exception:  # psutil.NoSuchProcess and friends: gone between the two checks
        return True


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, owned by another user
        return True
    return True


def is_stale(entry: Path) -> bool:
    """True for a temporary of an earlier run that can no longer complete (see the module doc)."""
    try:
        mtime = entry.lstat().st_mtime
    except OSError:
        return False
    m = _STALE.match(entry.name)
    if m:
        pid = int(m.group(1))
        if not _pid_alive(pid):
            return True
        return bool(_process_started_after(pid, mtime))
    return bool(_LEGACY.match(entry.name)) and mtime < _PROCESS_START_S - PID_REUSE_MARGIN_S


def _remove(entry: Path) -> None:
    with contextlib.suppress(OSError):  # another run may be removing it too
        if entry.is_dir() and not entry.is_symlink():
            shutil.rmtree(entry)
        else:
            entry.unlink()


def sweep_stale(directory: Path, target_name: str | None = None, force: bool = False) -> list[Path]:
    """Removes the stale temporaries in ``directory`` (once per process per directory unless
    ``force``); legacy names are only considered for ``target_name``. Returns what was removed."""
    directory = Path(directory)
    key = directory.resolve() if directory.exists() else directory
    if (key in _swept and not force) or not directory.is_dir():
        return []
    _swept.add(key)
    removed = []
    try:
        entries = [e for e in directory.iterdir() if e.name.startswith(".") and e.name.endswith(".tmp")]
    except OSError:
        return []
    for entry in entries:
        legacy = _LEGACY.match(entry.name)
        if legacy and not _STALE.match(entry.name) and legacy.group(1) != target_name:
            continue
        if is_stale(entry):
            _remove(entry)
            removed.append(entry)
    return removed


# ------------------------------------------------------------------------------------- checks


def _check_parent(path: Path) -> None:
    """The nearest existing ancestor of ``path`` must be a writable directory (the rest is created)."""
    parent = path.parent
    while not parent.exists() and parent != parent.parent:
        parent = parent.parent
    if not parent.is_dir():
        raise OutputPathError(f"{path}: cannot be created, {parent} is a file, not a directory")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise OutputPathError(f"{path}: cannot be written, directory {parent} is not writable")


def check_output_file(path: str | os.PathLike[str], inputs: tuple[object, ...] | list[object] = ()) -> Path:
    """Checks, before any work, that a file can be written at ``path`` and that it is none of the
    ``inputs`` (``--out`` naming the gyro file would replace the telemetry); returns it as a Path."""
    path = Path(path)
    for src in inputs:
        if src is not None and path.exists() and Path(str(src)).exists() and path.samefile(str(src)):
            raise OutputPathError(f"{path}: is also an input file; writing it would replace the input")
    if path.is_dir():
        raise OutputPathError(f"{path}: is a directory; give a file name to write")
    if path.exists() and not os.access(path, os.W_OK):
        raise OutputPathError(f"{path}: exists and is not writable")
    _check_parent(path)
    return path


def check_output_dir(path: str | os.PathLike[str]) -> Path:
    """Checks, before any work, that ``path`` is (or can be created as) a writable directory."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise OutputPathError(f"{path}: exists and is a file, not a directory")
    if path.is_dir():
        if not os.access(path, os.W_OK | os.X_OK):
            raise OutputPathError(f"{path}: directory is not writable")
        return path
    _check_parent(path)
    return path


# ------------------------------------------------------------------------------------- writing


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yields a temporary path beside ``path``; renames it over ``path`` only if the block succeeds.

    The file gets the usual permissions (0666 less the umask); an unusable target raises
    :class:`OutputPathError` naming ``path`` (never the temporary name). Stale temporaries of
    killed runs in the same directory are removed first."""
    path = check_output_file(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale(path.parent, path.name)
    tmp_path = temporary_name(path)
    os.close(os.open(tmp_path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o666))
    try:
        yield tmp_path
        try:
            os.replace(tmp_path, path)
        except OSError as exc:
            raise OutputPathError(f"{path}: cannot be written ({exc.strerror})") from None
    finally:
        with contextlib.suppress(FileNotFoundError):
            tmp_path.unlink()


@contextlib.contextmanager
def atomic_dir(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yields a temporary directory beside ``path``; only if the block succeeds is every file in it
    moved into ``path`` (created if missing; other files already there are kept), each by an atomic
    rename. A failure part-way leaves ``path`` as it was (no partial set of outputs)."""
    # Absolute, so that "." or "out/.." has a name and a parent to put the temporary beside.
    path = check_output_dir(path).absolute().resolve()
    path.parent.mkdir(parents=True, exist_ok=True)
    sweep_stale(path.parent, path.name)
    tmp = temporary_name(path)
    os.mkdir(tmp, 0o777)
    try:
        os.chmod(tmp, default_mode(directory=True))  # renamed, it becomes path with this mode
        yield tmp
        if not path.exists():
            os.replace(tmp, path)
            return
        _move_into(tmp, path)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)


def _move_into(src: Path, dst: Path) -> None:
    """Moves every entry of ``src`` into the existing directory ``dst``, merging subdirectories
    that exist on both sides (a second ``demo`` into the same folder replaces its figures/)."""
    for entry in sorted(src.iterdir()):
        target = dst / entry.name
        if entry.is_dir() and target.is_dir():
            _move_into(entry, target)
        else:
            os.replace(entry, target)
