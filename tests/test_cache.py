"""FLEXARM_JIT=auto: compiled when the kernels are cached, otherwise uncompiled while a
background process compiles them (flexarm._cache, flexarm._warmup)."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from flexarm import _cache, _warmup

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture
def cache(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    """An empty kernel cache under auto; its directory for this source."""
    monkeypatch.setenv("NUMBA_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("FLEXARM_JIT", "auto")
    monkeypatch.setattr(_cache, "_NOTICE", [])
    return Path(_cache.cache_dir())


class Starts:
    """A stand-in for the background compile's start: counts the calls."""

    def __init__(self, ok: bool = True) -> None:
        self.calls = 0
        self.ok = ok

    def __call__(self) -> bool:
        self.calls += 1
        return self.ok


def _lock(where: Path, pid: int, host: str | None = None, started: float | None = None) -> None:
    record = {"host": host or socket.gethostname(), "pid": pid, "started": started or time.time()}
    (where / "warmup.lock").write_text(json.dumps(record))


def test_a_cold_cache_runs_uncompiled_and_starts_one_background_compile(cache: Path) -> None:
    start = Starts()
    assert _cache.state() == "cold"
    assert _cache.decide(start) is False
    assert start.calls == 1
    notice = _cache.take_notice()
    assert notice is not None and "background" in notice and "FLEXARM_JIT=1" in notice
    assert _cache.take_notice() is None  # said once


def test_a_running_background_compile_is_waited_for_not_repeated(cache: Path) -> None:
    _lock(cache, os.getpid())  # this process is alive
    start = Starts()
    assert _cache.state() == "compiling"
    assert _cache.decide(start) is False
    assert start.calls == 0


def test_a_stale_lock_is_removed(cache: Path) -> None:
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    _lock(cache, dead.pid)
    assert _cache.state() == "cold"
    assert not (cache / "warmup.lock").exists()
    # another host's lock: trusted while young, stale when old
    _lock(cache, 1, host="elsewhere")
    assert _cache.state() == "compiling"
    _lock(cache, 1, host="elsewhere", started=time.time() - 2 * _cache.STALE_AFTER)
    assert _cache.state() == "cold"


@pytest.mark.parametrize(
    ("files", "expected"),
    [
        (["warmup.done"], "warm"),
        (["warmup.failed"], "failed"),
        (["schemes_x/paper.loop-1.py311.nbi"], "partial"),
    ],
)
def test_cached_kernels_compile_in_the_process(
    cache: Path, files: list[str], expected: str
) -> None:
    for name in files:
        (cache / name).parent.mkdir(parents=True, exist_ok=True)
        (cache / name).write_text("")
    start = Starts()
    assert _cache.state() == expected
    assert _cache.decide(start) is True
    assert start.calls == 0 and _cache.take_notice() is None


def test_an_unstartable_background_compile_compiles_here(cache: Path) -> None:
    assert _cache.decide(Starts(ok=False)) is True


@pytest.mark.parametrize(("value", "compiled"), [("0", False), ("off", False), ("1", True)])
def test_the_switch_overrides_auto(
    cache: Path, monkeypatch: pytest.MonkeyPatch, value: str, compiled: bool
) -> None:
    monkeypatch.setenv("FLEXARM_JIT", value)
    start = Starts()
    assert _cache.decide(start) is compiled
    assert start.calls == 0


@pytest.mark.slow
def test_a_command_of_many_runs_waits_for_the_background_compile(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(1.5)"])
    _lock(cache, sleeper.pid)
    said: list[str] = []
    try:
        _cache.prefer_compiled(said.append)
        assert sleeper.poll() is not None  # returned only once the compile had finished
        assert os.environ["FLEXARM_JIT"] == "1"
        assert said and "waiting" in said[0]
    finally:
        sleeper.kill()


def test_the_background_compile_marks_the_cache(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (cache / "warmup.lock").write_text("{}")
    monkeypatch.setattr(_warmup, "work", lambda: None)
    assert _warmup.main([str(cache)]) == 0
    assert (cache / "warmup.done").exists() and not (cache / "warmup.lock").exists()
    assert _cache.state() == "warm"


def test_a_failed_background_compile_is_recorded_and_not_repeated(
    cache: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    (cache / "warmup.lock").write_text("{}")

    def fail() -> None:
        raise RuntimeError("no compiler today")

    monkeypatch.setattr(_warmup, "work", fail)
    assert _warmup.main([str(cache)]) == 1
    assert "no compiler today" in (cache / "warmup.failed").read_text()
    assert not (cache / "warmup.lock").exists()
    assert _cache.decide(Starts()) is True  # compile here from now on


def test_a_first_process_under_auto_runs_uncompiled_beside_its_background_compile(
    tmp_path: Path,
) -> None:
    """End to end: the switch of a fresh process on an empty cache, and the process it starts."""
    env = {k: v for k, v in os.environ.items() if k != "FLEXARM_JIT"}
    env.update(NUMBA_CACHE_DIR=str(tmp_path), PYTHONPATH=str(ROOT / "src"))
    code = "from flexarm import _jit, _cache; print(_jit.ENABLED, _cache.cache_dir())"
    out = subprocess.run(
        [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
    ).stdout.split()
    where = Path(out[1])
    lock = where / "warmup.lock"
    record = json.loads(lock.read_text())
    try:
        assert out[0] == "False"
        assert record["host"] == socket.gethostname()
        os.kill(record["pid"], 0)  # the background compile runs
        # a second process beside it runs uncompiled too and starts no second compile
        again = subprocess.run(
            [sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True
        ).stdout.split()
        assert again[0] == "False"
        assert json.loads(lock.read_text())["pid"] == record["pid"]
    finally:
        try:
            os.kill(record["pid"], 9)
        except ProcessLookupError:
            pass


def test_the_uncompiled_first_run_says_so_once(monkeypatch: pytest.MonkeyPatch) -> None:
    """At the command line before the bars; from Python as a FlexarmWarning of the first run."""
    import io
    import warnings

    from rich.console import Console

    import flexarm
    import flexarm.cli as cli
    from flexarm.config import packaged_config
    from flexarm.exceptions import FlexarmWarning

    text = "flexarm: the simulation kernels are compiling in the background (test)"
    buf = io.StringIO()
    monkeypatch.setattr(cli, "err_console", Console(file=buf, width=300))
    monkeypatch.setattr(_cache, "_NOTICE", [text])
    with cli._progress():
        pass
    with cli._progress():
        pass
    assert buf.getvalue().count("compiling in the background (test)") == 1

    from flexarm.config import from_dict, to_dict

    d = to_dict(flexarm.load(packaged_config()))
    cfg = from_dict(flexarm.apply_overrides(d, ["simulation.t_end=0.05"]))
    monkeypatch.setattr(_cache, "_NOTICE", [text])
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        flexarm.run(cfg, outputs=())
        flexarm.run(cfg, outputs=())
    said = [w for w in caught if issubclass(w.category, FlexarmWarning) and text in str(w.message)]
    assert len(said) == 1
