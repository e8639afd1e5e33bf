"""Files written atomically: a temporary file beside the destination, renamed onto it.

Every file flexarm writes (results, tables, figures, animations, reports, summaries, sweep
parts) goes through :func:`atomic_path`, so an interrupted or failed write never leaves a
half-written output: the destination is the old file or the new one.
"""

from __future__ import annotations

import contextlib
import os
import secrets
from collections.abc import Callable, Iterator
from pathlib import Path


def _default_file_mode() -> int:
    """Permission bits a newly created file gets under the current umask."""
    mask = os.umask(0o022)
    os.umask(mask)
    return 0o666 & ~mask


_FILE_MODE = _default_file_mode()


#: An interrupt (Ctrl-C, SIGTERM) that Python swallowed, to raise again (:func:`lost_interrupt`).
_lost_interrupt = False


def lost_interrupt() -> None:
    """Record a ``KeyboardInterrupt`` that Python swallowed; the next file write raises it.

    Python does not propagate an exception raised inside a finalizer or a weakref callback
    (it prints "Exception ignored"); an interrupt that lands there (numba's compiler runs
    many) would be lost and the command would carry on.  The CLI's ``sys.unraisablehook``
    calls this instead, and :func:`atomic_path` raises the interrupt again, once, at its start
    or before its rename.  An interrupt that propagated is not recorded: a caller that
    handles it (a sweep keeping its finished rows) writes its files as before.
    """
    global _lost_interrupt
    _lost_interrupt = True


def _raise_lost_interrupt() -> None:
    global _lost_interrupt
    if _lost_interrupt:
        _lost_interrupt = False
        raise KeyboardInterrupt


def _temporary_name(dest: Path) -> Path:
    """A fresh hidden name beside ``dest`` that keeps its suffix (the file is not made)."""
    return dest.parent / f".{dest.stem}.{secrets.token_hex(4)}.tmp{dest.suffix}"


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike[str]) -> Iterator[Path]:
    """Yield a temporary path next to ``path`` that is renamed onto ``path`` on success.

    The temporary file lives in the same directory (so :func:`os.replace` is an atomic rename)
    and keeps the destination's suffix (so writers that pick the format from the extension,
    e.g. ``Figure.savefig`` or ``PillowWriter``, still work).  If the ``with`` body raises, the
    temporary file is removed and the destination, old file or none, is left untouched.  The
    parent directory must exist.

    Args:
        path: destination file.

    Yields:
        The temporary path to write to (it already exists, empty).
    """
    _raise_lost_interrupt()
    dest = Path(path)
    # the name is chosen before the file exists, and the file is created inside the ``try``:
    # an interrupt (Ctrl-C, SIGTERM) that lands just after the creation, before the body,
    # still removes it (``tempfile.mkstemp`` names the file only once it has made it)
    tmp = _temporary_name(dest)
    try:
        while True:
            try:
                os.close(os.open(tmp, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o600))
                break
            except FileExistsError:  # another writer's name: draw again
                tmp = _temporary_name(dest)
        yield tmp
        _raise_lost_interrupt()  # an interrupt swallowed while the body ran
        os.chmod(tmp, _FILE_MODE)
        os.replace(tmp, dest)
    except BaseException:
        with contextlib.suppress(OSError):
            tmp.unlink()
        raise


def atomic_write(path: str | os.PathLike[str], write: Callable[[Path], object]) -> Path:
    """Call ``write(tmp)`` on a temporary file renamed onto ``path`` if it returns.

    For writers that take a path (``DataFrame.to_csv``, ``Dataset.to_netcdf``,
    ``scipy.io.savemat``): a writer that raises leaves the destination untouched.

    Args:
        path: destination file; its directory must exist.
        write: writes the file at the path it is given.

    Returns:
        The destination path.
    """
    dest = Path(path)
    with atomic_path(dest) as tmp:
        write(tmp)
    return dest


def atomic_write_bytes(path: str | os.PathLike[str], data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (temporary file, fsync, rename).

    Args:
        path: destination file; its directory must exist.
        data: the bytes to write.

    Returns:
        The destination path.
    """
    dest = Path(path)
    with atomic_path(dest) as tmp:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
    return dest


def atomic_write_text(path: str | os.PathLike[str], text: str, encoding: str = "utf-8") -> Path:
    """Write ``text`` to ``path`` atomically.

    Args:
        path: destination file; its directory must exist.
        text: the text to write (newlines are written as given).
        encoding: text encoding.

    Returns:
        The destination path.
    """
    return atomic_write_bytes(path, text.encode(encoding))
