"""The kernel cache: where compiled kernels live, whether they are there, who compiles them.

The background compile of a first run starts here.  Imports neither numba nor a kernel.

numba compiles the simulation core on its first call in a process with an empty cache, which
takes minutes (docs/performance.md, "A first run without waiting for the compile").  The
same source also runs as plain Python, about 300 times slower a step but without any compile,
and the paper's run then takes seconds.  With ``FLEXARM_JIT`` unset (or ``auto``) a process
therefore decides when its first kernel module is imported (:func:`decide`):

* the kernels are cached (or compiled ahead of time by ``flexarm compile``): compiled;
* nothing is cached yet: this process runs the kernels uncompiled, and a background process
  (``python -m flexarm._warmup``, at low priority) compiles the paper's run and its outputs
  into the cache, so that the next process starts compiled;
* that background compile is still running: uncompiled too, instead of compiling the same
  kernels a second time beside it;
* some kernels are cached but not all (a compile in a process of ``FLEXARM_JIT=1``, or a
  background compile that was stopped or failed): compiled, the missing kernels in-process.

``FLEXARM_JIT=1`` always compiles in the process (the behaviour before ``auto``);
``FLEXARM_JIT=0`` never compiles.  Commands whose work is many runs (``flexarm reproduce``,
``sweep``, ``optimal``, ``compare``) call :func:`prefer_compiled` before any kernel is
imported: they wait for a running background compile and then load its kernels, or compile
in their own process.
"""

from __future__ import annotations

import functools
import hashlib
import json
import os
import socket
import subprocess
import sys
import time
from collections.abc import Callable
from pathlib import Path

#: The values of ``FLEXARM_JIT`` that switch compiling off.
OFF = ("0", "false", "no", "off")

#: Modules without kernels whose types the kernels take as arguments (ArmModel).
TYPE_MODULES = ("model.py", "_jit.py")

#: A lock older than this, held by a process on another host, is taken as stale [s].
STALE_AFTER = 1800.0

_SELF = Path(__file__).resolve()
_ROOT = _SELF.parent


@functools.cache
def source_key() -> str:
    """A hash of the package's kernel source files: the key of its numba cache.

    numba keys a cached function by its own file's modification time only, not by the
    functions it calls or inlines from other files, so an edited kernel could leave a stale
    compiled loop behind.  flexarm therefore keeps its cache in a directory of its own per
    version of the whole source tree.
    """
    h = hashlib.sha1()
    for path in sorted(_ROOT.rglob("*.py")):
        text = path.read_bytes()
        # only the kernel modules (they import flexarm._jit) and the arrays' types they read:
        # editing the CLI, the reports, the plots or this module does not force a recompilation
        if path.name in TYPE_MODULES or (b"flexarm._jit" in text and path != _SELF):
            h.update(path.relative_to(_ROOT).as_posix().encode())
            h.update(text)
    return h.hexdigest()[:16]


def cache_dir() -> str:
    """Where flexarm's compiled kernels are cached (under ``NUMBA_CACHE_DIR`` if set)."""
    base = os.environ.get("NUMBA_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(Path.home(), ".cache"), "flexarm"
    )
    path = os.path.join(base, f"numba-{source_key()}")
    try:
        os.makedirs(path, exist_ok=True)
    except OSError:  # an unwritable home: a per-user temporary directory instead
        import tempfile

        path = os.path.join(tempfile.gettempdir(), f"flexarm-numba-{source_key()}")
        os.makedirs(path, exist_ok=True)
    return path


def mode() -> str:
    """``FLEXARM_JIT`` as one of ``auto`` (unset or empty), ``off`` or ``on``."""
    value = os.environ.get("FLEXARM_JIT", "auto").strip().lower()
    if value in ("", "auto"):
        return "auto"
    return "off" if value in OFF else "on"


def _paths(where: str | None = None) -> tuple[Path, Path, Path, Path]:
    base = Path(where or cache_dir())
    return (
        base / "warmup.lock",
        base / "warmup.done",
        base / "warmup.failed",
        base / "warmup.log",
    )


def _read_lock(lock: Path) -> dict[str, object] | None:
    try:
        data = json.loads(lock.read_text())
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def _alive(pid: int) -> bool:
    """POSIX only: on Windows ``os.kill(pid, 0)`` would end the process."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:  # it exists but is another user's
        return True
    try:  # a process that ended but whose parent has not reaped it yet is not running
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):  # no /proc here
        return True


def warmup_running(where: str | None = None) -> bool:
    """True while a background compile holds the cache's lock (a stale lock is removed)."""
    lock = _paths(where)[0]
    if not lock.exists():
        return False
    data = _read_lock(lock)
    if data is None:  # being written this instant, or unreadable: trust its age
        try:
            return time.time() - lock.stat().st_mtime < STALE_AFTER
        except OSError:
            return False
    try:
        young = time.time() - float(str(data.get("started", 0))) < STALE_AFTER
    except ValueError:
        young = False
    pid = data.get("pid")
    # this host's holder is asked directly (POSIX); another host's, or on Windows, its age
    if data.get("host") == socket.gethostname() and isinstance(pid, int) and os.name != "nt":
        if _alive(pid):
            return True
    elif young:
        return True
    lock.unlink(missing_ok=True)
    return False


def aot_present() -> bool:
    """True when a module compiled ahead of time for this source is beside the package."""
    from importlib.machinery import EXTENSION_SUFFIXES

    stem = f"_aot_{source_key()}"
    return any((_ROOT / f"{stem}{suffix}").exists() for suffix in EXTENSION_SUFFIXES)


def state(where: str | None = None) -> str:
    """The cache as ``warm``, ``compiling``, ``failed``, ``partial`` or ``cold``."""
    _, done, failed, _ = _paths(where)
    if done.exists():
        return "warm"
    if warmup_running(where):
        return "compiling"
    if failed.exists():
        return "failed"
    return "partial" if any_cached(where) else "cold"


def any_cached(where: str | None = None) -> bool:
    """True when numba has cached at least one kernel for this source (an index file)."""
    return any(Path(where or cache_dir()).rglob("*.nbi"))


def start_warmup(where: str | None = None) -> bool:
    """Start the background compile unless one holds the lock; True if this call started it."""
    lock, _, _, log = _paths(where)
    try:
        fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
    except FileExistsError:
        return False
    except OSError:  # an unwritable cache: no background compile
        return False
    env = {**os.environ, "FLEXARM_JIT": "1"}
    try:
        with open(log, "w") as out:
            kwargs: dict[str, object] = {}
            if os.name == "nt":  # pragma: no cover - POSIX here
                kwargs["creationflags"] = 0x00000008 | 0x00000200  # detached, own group
            else:
                # a process group of its own: it outlives this process and its Ctrl-C; the
                # same session, so that its lower priority (os.nice) counts against this
                # process's work (Linux shares the CPU between sessions first)
                kwargs["process_group"] = 0
            child = subprocess.Popen(  # noqa: S603 - this interpreter, this package
                [sys.executable, "-m", "flexarm._warmup", str(Path(where or cache_dir()))],
                stdin=subprocess.DEVNULL,
                stdout=out,
                stderr=subprocess.STDOUT,
                env=env,
                **kwargs,  # type: ignore[call-overload]
            )
    except OSError:
        os.close(fd)
        lock.unlink(missing_ok=True)
        return False
    record = {"host": socket.gethostname(), "pid": child.pid, "started": time.time()}
    with os.fdopen(fd, "w") as f:
        json.dump(record, f)
    return True


#: Set by :func:`decide` when this process runs uncompiled for want of a cached compile.
_NOTICE: list[str] = []


def take_notice() -> str | None:
    """The one-line notice of an uncompiled first run, once per process (then None)."""
    return _NOTICE.pop() if _NOTICE else None


def decide(start: Callable[[], bool] = start_warmup) -> bool:
    """Whether this process compiles its kernels (``FLEXARM_JIT=auto``: see the module)."""
    chosen = mode()
    if chosen != "auto":
        return chosen == "on"
    if aot_present():
        return True
    now = state()
    if now in ("warm", "partial", "failed"):
        return True
    if now == "cold" and not start() and not warmup_running():
        return True  # no background compile could start (an unwritable cache): compile here
    _NOTICE.append(
        "flexarm: the simulation kernels are compiling in the background (once per version, "
        "about 3 minutes on two cores); until then runs use them uncompiled, about 300x slower "
        "a step (the paper's run: seconds). Set FLEXARM_JIT=1 to compile in this process "
        f"instead. Cache: {cache_dir()}"
    )
    return False


def prefer_compiled(report: Callable[[str], None] | None = None, timeout: float = 900.0) -> None:
    """Before work of many runs: compiled kernels under ``auto``, here and in child processes.

    Waits (at most ``timeout`` s) for a running background compile, then sets
    ``FLEXARM_JIT=1`` in the environment, so that this process (if it has not imported a
    kernel yet) and the worker processes it starts load the kernels from the cache, or
    compile them if they are not there.  Does nothing when ``FLEXARM_JIT`` is set.
    """
    if mode() != "auto":
        return
    if state() == "compiling":
        if report is not None:
            report(
                "flexarm: waiting for the kernels' background compile to finish "
                f"(log: {_paths()[3]})"
            )
        stop = time.monotonic() + timeout
        while warmup_running() and time.monotonic() < stop:
            time.sleep(0.5)
    os.environ["FLEXARM_JIT"] = "1"
