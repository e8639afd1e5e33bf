"""Cost of the simulation core, side by side in one run, against the performance targets.

Run by hand (never in the unit suite; it takes several minutes, most of it the cold compile)::

    nice python benchmarks/bench_core.py                       # everything
    nice python benchmarks/bench_core.py --quick               # fewer repeats, no cold compile
    nice python benchmarks/bench_core.py --json /tmp/core.json # also write the numbers
    nice python benchmarks/bench_core.py --only paper batch    # some sections only

Sections (docs/performance.md explains the figures):

1. ``paper``: the paper's run (examples/paper.toml, 3 s at dt = 1 ms), Cases 1-3, through
   ``flexarm.run(cfg, outputs=())`` (build cached, and build cache cleared each run), the full
   dataset ``flexarm.run(cfg).ds``, and a breakdown setup / loop / Result (private runner
   functions, for the "what costs what" figures);
2. ``jit``: the same runs uncompiled (``FLEXARM_JIT=0``, a child process, 0.3 s runs) against
   the compiled path, per step;
3. ``baseline``: the hand-written sympy + scipy baseline (benchmarks/baseline_sympy.py);
4. ``compile``: cold compile (a child process with an empty ``NUMBA_CACHE_DIR``) and the
   cached start (a second child on the same cache);
5. ``batch``: ``flexarm.runner.run_batch`` with 1 and 2 threads against single runs;
6. ``scaling``: links (3, 5, 8) x modes (2, 4, 8), Cases 1 and 2, per step;
7. ``memory``: peak resident set size and traced Python allocations (child processes);
8. ``startup``: ``import flexarm``, ``flexarm --help``, ``flexarm.build`` with 30 modes.

Every time is ``time.perf_counter`` (wall clock; the figures reported and judged); next to it
``time.process_time`` of the same interval gives ``cpu/wall``: close to 1 for a
single-threaded measurement that had a core to itself, below 1 when the process waited for
the CPU (a shared machine), about 2 for a two-thread batch that kept both cores busy.  Each
measurement is repeated and printed as min / median / max; the targets are judged on the
MEDIAN (the min, the usual estimate of the undisturbed cost, is printed beside it).
Garbage collection stays on, as in ordinary use.
"""

from __future__ import annotations

import os

# the compiled kernels (compiled in this process if they are not cached yet), never the
# uncompiled first run that FLEXARM_JIT=auto gives a process on an empty kernel cache
os.environ.setdefault("FLEXARM_JIT", "1")

import argparse
import copy
import json
import math
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
import tracemalloc
import warnings
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

ROOT = Path(__file__).resolve().parents[1]
HERE = Path(__file__).resolve().parent
PAPER = ROOT / "examples" / "paper.toml"
SECTIONS = ("paper", "jit", "baseline", "compile", "batch", "scaling", "memory", "startup")
CASES = {
    1: "Case 1 (pseudoinverse)",
    2: "Case 2 (vibration)",
    3: "Case 3 (vibration_mobility)",
}
MB = 1024.0 * 1024.0

#: name -> (limit, "<=" or ">=", unit); judged on the figures named in :func:`main`.
TARGETS: dict[str, tuple[float, str, str]] = {
    "paper Case 1 run": (5e-3, "<=", "s"),
    "paper Case 2 per step": (2e-6, "<=", "s"),
    "paper Case 3 per step": (2e-6, "<=", "s"),
    "cold compile (first Case 1 run)": (10.0, "<=", "s"),
    "cached start (first Case 1 run)": (1.0, "<=", "s"),
    "batch, 1 thread, steps/s per core": (1e6, ">=", "1/s"),
    "batch, 2 threads, steps/s per core": (1e6, ">=", "1/s"),
    "batch 2-thread speed-up": (1.7, ">=", "x"),
    "import flexarm": (0.3, "<=", "s"),
    "flexarm --help": (0.5, "<=", "s"),
    "flexarm.build, 30 modes": (1.0, "<=", "s"),
}

REPORT: dict[str, Any] = {"sections": {}, "targets": {}}


# -- measuring --------------------------------------------------------------------------------
@dataclass
class Sample:
    """Repeated timings of one thing: wall (perf_counter) and CPU (process_time) seconds."""

    wall: list[float] = field(default_factory=list)
    cpu: list[float] = field(default_factory=list)
    value: Any = None

    @property
    def med(self) -> float:
        return statistics.median(self.wall)

    @property
    def min(self) -> float:
        return min(self.wall)

    @property
    def max(self) -> float:
        return max(self.wall)

    @property
    def cpu_ratio(self) -> float:
        return statistics.median(c / w for c, w in zip(self.cpu, self.wall, strict=True) if w > 0)

    def scaled(self, factor: float) -> tuple[float, float, float]:
        return (self.min * factor, self.med * factor, self.max * factor)

    def json(self, **extra: Any) -> dict[str, Any]:
        return {
            "wall_s": self.wall,
            "cpu_s": self.cpu,
            "min_s": self.min,
            "median_s": self.med,
            "max_s": self.max,
            "cpu_over_wall": self.cpu_ratio,
            **extra,
        }


def measure(
    fn: Callable[[Any], Any], repeat: int, setup: Callable[[], Any] | None = None
) -> Sample:
    """Time ``fn(setup())`` ``repeat`` times (``setup`` is not timed)."""
    s = Sample()
    for _ in range(max(1, repeat)):
        arg = setup() if setup is not None else None
        c0 = time.process_time()
        w0 = time.perf_counter()
        s.value = fn(arg)
        w1 = time.perf_counter()
        c1 = time.process_time()
        s.wall.append(w1 - w0)
        s.cpu.append(c1 - c0)
    return s


def round_robin(
    variants: Sequence[tuple[str, str, Callable[[Any], Any], Any, bool]], repeat: int
) -> dict[str, Sample]:
    """:func:`measure` each ``(key, label, fn, setup, _)``, one repeat of each in turn."""
    out = {key: Sample() for key, *_ in variants}
    for _ in range(max(1, repeat)):
        for key, _label, fn, setup, _per in variants:
            one = measure(fn, 1, setup)
            out[key].wall += one.wall
            out[key].cpu += one.cpu
            out[key].value = one.value
    return out


def once(fn: Callable[[], Any]) -> tuple[float, float, Any]:
    """(wall, cpu, value) of one call."""
    c0 = time.process_time()
    w0 = time.perf_counter()
    v = fn()
    return time.perf_counter() - w0, time.process_time() - c0, v


def record(section: str, key: str, data: Any) -> None:
    REPORT["sections"].setdefault(section, {})[key] = data


def loadavg() -> list[float]:
    try:
        return [float(x) for x in Path("/proc/loadavg").read_text().split()[:3]]
    except OSError:
        return [math.nan] * 3


def cpu_ticks() -> tuple[float, float, float]:
    """(busy, steal) seconds of the whole machine since boot (/proc/stat), and this process's
    CPU seconds with its finished children."""
    busy = steal = math.nan
    try:
        f = [float(x) for x in Path("/proc/stat").read_text().splitlines()[0].split()[1:]]
        hz = os.sysconf("SC_CLK_TCK")
        busy = (f[0] + f[1] + f[2] + f[5] + f[6]) / hz  # user nice system irq softirq
        steal = f[7] / hz if len(f) > 7 else 0.0
    except (OSError, ValueError, IndexError):
        pass
    me = resource.getrusage(resource.RUSAGE_SELF)
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    own = me.ru_utime + me.ru_stime + ch.ru_utime + ch.ru_stime
    return busy, steal, own


_SECTION: dict[str, Any] = {}


def close_section() -> None:
    """Record the previous section's wall time, other processes' CPU and the steal time."""
    if not _SECTION:
        return
    busy, steal, own = cpu_ticks()
    wall = time.perf_counter() - _SECTION["wall"]
    others = (busy - _SECTION["busy"]) - (own - _SECTION["own"])
    REPORT.setdefault("noise_by_section", {})[_SECTION["title"]] = {
        "wall_s": wall,
        "other_processes_cores": max(0.0, others) / wall if wall > 0 else math.nan,
        "steal_cores": (steal - _SECTION["steal"]) / wall if wall > 0 else math.nan,
        "load_at_start": _SECTION["load"],
    }
    _SECTION.clear()


def header(n: int, title: str) -> None:
    close_section()
    la = loadavg()
    print(f"\n== {n}. {title}   (load average {la[0]:.2f} {la[1]:.2f} {la[2]:.2f})", flush=True)
    busy, steal, own = cpu_ticks()
    _SECTION.update(
        title=f"{n}. {title.split(' (')[0]}",
        wall=time.perf_counter(),
        busy=busy,
        steal=steal,
        own=own,
        load=la,
    )


def trio(values: tuple[float, float, float], width: int = 9, prec: int = 4) -> str:
    return " ".join(f"{v:>{width}.{prec}g}" for v in values)


def row(label: str, s: Sample, per_run: float, per_step: float | None) -> None:
    """A table line: per run [ms], per step [us] (if ``per_step`` rows), cpu/wall."""
    run = trio(s.scaled(per_run * 1e3))
    step = trio(s.scaled(1e6 / per_step)) if per_step else " " * 29
    print(f"  {label:<46} {run}   {step}   {s.cpu_ratio:5.2f}", flush=True)


def table_head(extra: str = "") -> None:
    print(
        f"  {'':<46} {'per run [ms]':^29}   {'per step [us]':^29}   cpu/\n"
        f"  {'what' + extra:<46} {'min':>9} {'median':>9} {'max':>9}   "
        f"{'min':>9} {'median':>9} {'max':>9}   wall"
    )


def target(name: str, measured: float, detail: str = "") -> None:
    limit, op, unit = TARGETS[name]
    if op == "<=":
        ok = measured <= limit
        factor = measured / limit
    else:
        ok = measured >= limit
        factor = limit / measured if measured > 0 else math.inf
    REPORT["targets"][name] = {
        "measured": measured,
        "limit": limit,
        "op": op,
        "unit": unit,
        "pass": ok,
        "short_by_factor": None if ok else factor,
        "detail": detail,
    }


def run_child(
    mode: str, args: Sequence[str] = (), env: dict[str, str] | None = None
) -> dict[str, Any]:
    """Run this script as ``--child mode`` and return the JSON of its last stdout line."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    cmd = [sys.executable, str(Path(__file__).resolve()), "--child", mode, *args]
    w0 = time.perf_counter()
    p = subprocess.run(cmd, env=full_env, capture_output=True, text=True, check=False, cwd=ROOT)
    wall = time.perf_counter() - w0
    if p.returncode != 0:
        raise RuntimeError(
            f"child {mode} {list(args)} failed ({p.returncode}):\n{p.stderr[-4000:]}"
        )
    out = json.loads(p.stdout.strip().splitlines()[-1])
    out["process_wall_s"] = wall
    return out


_SNAPSHOT: dict[str, Path] = {}


def snapshot_env() -> dict[str, str]:
    """Environment for children that import a frozen copy of src/flexarm (made once).

    The numba cache is keyed by a hash of the package's source, and other people edit the
    working tree while the benchmark runs: an edit between the cold and the cached child would
    turn the cached one into a second cold compile.  The copy (on PYTHONPATH) cannot change;
    its own cache (NUMBA_CACHE_DIR, empty at first) is filled by the cold child and reused by
    the cached and the memory children.
    """
    if "root" not in _SNAPSHOT:
        import flexarm

        tmp = Path(tempfile.mkdtemp(prefix="flexarm-bench-"))
        src = Path(flexarm.__file__).resolve().parent
        shutil.copytree(src, tmp / "src" / "flexarm", ignore=shutil.ignore_patterns("__pycache__"))
        (tmp / "cache").mkdir()
        _SNAPSHOT["root"] = tmp
    tmp = _SNAPSHOT["root"]
    return {"NUMBA_CACHE_DIR": str(tmp / "cache"), "PYTHONPATH": str(tmp / "src")}


def time_command(cmd: Sequence[str], repeat: int, env: dict[str, str] | None = None) -> Sample:
    """Wall time of a command (perf_counter around it) and its CPU (RUSAGE_CHILDREN)."""
    full_env = dict(os.environ)
    full_env.update(env or {})
    s = Sample()
    for _ in range(repeat):
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        subprocess.run(cmd, env=full_env, check=True, capture_output=True, cwd=ROOT)
        w1 = time.perf_counter()
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        s.wall.append(w1 - w0)
        s.cpu.append((r1.ru_utime - r0.ru_utime) + (r1.ru_stime - r0.ru_stime))
    return s


def maxrss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0  # KiB on Linux


def vm() -> dict[str, float]:
    """{"rss": VmRSS, "peak": VmHWM} of this process [MB] (ru_maxrss where /proc is absent)."""
    out = {"rss": math.nan, "peak": maxrss_mb()}
    try:
        for ln in Path("/proc/self/status").read_text().splitlines():
            if ln.startswith("VmRSS:"):
                out["rss"] = int(ln.split()[1]) / 1024.0
            elif ln.startswith("VmHWM:"):
                out["peak"] = int(ln.split()[1]) / 1024.0
    except OSError:
        pass
    return out


def reset_peak() -> bool:
    """Reset this process's resident high-water mark (Linux ``clear_refs`` 5)."""
    try:
        Path("/proc/self/clear_refs").write_text("5")
    except OSError:
        return False
    return True


# -- configurations ---------------------------------------------------------------------------
def paper_dict(t_end: float = 3.0) -> dict[str, Any]:
    import flexarm

    d = flexarm.to_dict(flexarm.load(str(PAPER)))
    d["simulation"]["t_end"] = t_end
    return d


def case_dict(d: dict[str, Any], case: int) -> dict[str, Any]:
    d = copy.deepcopy(d)
    if case == 1:
        d["strategy"] = {"name": "pseudoinverse"}
    elif case == 2:
        d["strategy"] = dict(d["strategy"], name="vibration")
    else:
        d["strategy"] = dict(d["strategy"], name="vibration_mobility")
    return d


def case_config(case: int, t_end: float = 3.0) -> Any:
    import flexarm

    return flexarm.from_dict(case_dict(paper_dict(t_end), case))


def batch_configs(n: int, t_end: float = 3.0) -> list[Any]:
    """Case 1 from ``n`` start configurations ``q_deg = [59 + k, -150, 60]``.

    59-90 deg (k = 0..31; k = 16 is the paper's 75 deg): from about 101 deg on, the paper's
    acceleration profile drives the tip out of the 3 m workspace (UnreachableTask).
    """
    import flexarm

    base = case_dict(paper_dict(t_end), 1)
    out = []
    for k in range(n):
        d = copy.deepcopy(base)
        d["initial"]["q_deg"] = [59.0 + (k % 32), -150.0, 60.0]
        out.append(flexarm.from_dict(d))
    return out


def scaling_dict(n_links: int, modes: int, pattern: str, case: int) -> dict[str, Any]:
    """An arm of ``n_links`` 1 m links copied from the paper's tables, and a line task.

    Rigid links are the paper's link 1 (steel, 50 x 50 mm), flexible links its link 3 (the
    aluminium strip) with ``modes`` modes.  ``pattern`` ``"last"``: only the last link is
    flexible; ``"alternate"``: every other link counted from the tip (the last, the third from
    last, ...).  Start: relative angles ``[90, -30, -30, ...]`` deg, a curl well away from the
    straight (singular) arm; task: a minimum-jerk line of 0.36 m (0.3 m towards the base,
    0.2 m sideways) in 2 s, held 1 s; ``t_end`` 3 s.
    """
    import numpy as np

    d = paper_dict(3.0)
    rigid, flex = d["arm"]["links"][0], d["arm"]["links"][2]
    links = []
    for i in range(n_links):
        is_flex = i == n_links - 1 if pattern == "last" else (n_links - 1 - i) % 2 == 0
        link = copy.deepcopy(flex if is_flex else rigid)
        link["name"] = f"link{i + 1}"
        if is_flex:
            link["modes"] = modes
        links.append(link)
    d["arm"]["links"] = links
    d["arm"]["name"] = f"scaling-{n_links}x{modes}-{pattern}"
    d.pop("limits", None)  # the paper's motors are per joint of its three-joint arm
    q = [90.0] + [-30.0] * (n_links - 1)
    d["initial"] = {"q_deg": q, "qd_deg_s": [0.0] * n_links}
    th = np.radians(np.cumsum(q))
    x0 = np.array([np.cos(th).sum(), np.sin(th).sum()])  # all links 1 m
    u = x0 / np.linalg.norm(x0)
    goal = x0 - 0.3 * u + 0.2 * np.array([-u[1], u[0]])
    d["task"] = {
        "kind": "line",
        "goal": [float(goal[0]), float(goal[1])],
        "duration": 2.0,
        "hold": 1.0,
    }
    d["strategy"] = {"name": "pseudoinverse"} if case == 1 else {"name": "vibration", "xi_c": 0.7}
    return d


# -- child processes --------------------------------------------------------------------------
def child_uncompiled(t_end: float, repeat: int) -> dict[str, Any]:
    import flexarm
    from flexarm import _jit

    out: dict[str, Any] = {"jit_enabled": _jit.ENABLED, "source_key": _jit._source_key()}
    for case in CASES:
        cfg = case_config(case, t_end)
        w, c, r = once(lambda cfg=cfg: flexarm.run(cfg, outputs=()))
        s = measure(lambda _, cfg=cfg: flexarm.run(cfg, outputs=()), repeat)
        out[str(case)] = s.json(
            rows=len(s.value.time), first_wall_s=w, first_cpu_s=c, status=s.value.status
        )
    return out


def child_compile() -> dict[str, Any]:
    """First calls in a fresh process: compile (empty cache) or load (warm cache)."""
    out: dict[str, Any] = {"NUMBA_CACHE_DIR": os.environ.get("NUMBA_CACHE_DIR", "")}
    w, c, _ = once(lambda: __import__("flexarm.runner"))
    out["import_runner"] = [w, c]
    import flexarm
    from flexarm import _jit

    out["flexarm_file"] = flexarm.__file__
    from flexarm import _aot

    out["aot"] = _aot.available()
    out["cache_dir"] = _jit.cache_dir()
    out["source_key"] = _jit._source_key()
    cfgs = {case: case_config(case) for case in CASES}
    for key, fn in (
        ("case1_first", lambda: flexarm.run(cfgs[1], outputs=())),
        ("case1_second", lambda: flexarm.run(cfgs[1], outputs=())),
        ("case2_first", lambda: flexarm.run(cfgs[2], outputs=())),
        ("case3_first", lambda: flexarm.run(cfgs[3], outputs=())),
        ("ds_first", lambda: flexarm.run(cfgs[1]).ds),
        ("batch_first", lambda: flexarm.runner.run_batch(batch_configs(2), outputs=(), threads=2)),
    ):
        w, c, _ = once(fn)
        out[key] = [w, c]
    out["vm"] = vm()
    files = [p for p in Path(out["cache_dir"]).rglob("*") if p.is_file()]
    out["cache_files"] = len(files)
    out["cache_mb"] = sum(p.stat().st_size for p in files) / MB
    return out


def child_memory(what: str, n_batch: int) -> dict[str, Any]:
    """Resident memory of one paper run or one batch in a fresh process.

    ``rss`` is the current resident set (VmRSS), ``peak`` the high-water mark (VmHWM,
    = ``ru_maxrss``).  The peak is reset (``/proc/self/clear_refs``) after the kernels are
    loaded, so that the peak of the measured call is its own and not the compiler's or the
    cache loader's; where that reset is refused the peak is the process's whole life.
    """
    import flexarm
    import flexarm.runner
    from flexarm import _jit

    out: dict[str, Any] = {"what": what, "start": vm(), "source_key": _jit._source_key()}
    w0 = time.perf_counter()
    # load every kernel (from the cache, or compile it) on short runs first
    _ = flexarm.run(case_config(1, 0.01)).ds
    flexarm.runner.run_batch(batch_configs(2, 0.01), outputs=(), threads=2)
    out["warmup_s"] = time.perf_counter() - w0
    out["warm"] = vm()
    out["peak_reset"] = reset_peak()
    out["before"] = vm()
    if what == "paper":
        cfg = case_config(1)
        r = flexarm.run(cfg, outputs=())
        out["after_run"] = vm()
        out["rows"] = len(r.time)
        del r
        reset_peak()
        out["before_ds"] = vm()
        ds = flexarm.run(cfg).ds
        out["after_ds"] = vm()
        out["dataset_mb"] = ds.nbytes / MB
        del ds
        tracemalloc.start()
        flexarm.run(cfg, outputs=())
        out["traced_run_peak_mb"] = tracemalloc.get_traced_memory()[1] / MB
        tracemalloc.reset_peak()
        _ = flexarm.run(cfg).ds
        out["traced_ds_peak_mb"] = tracemalloc.get_traced_memory()[1] / MB
        tracemalloc.stop()
    else:
        cfgs = batch_configs(n_batch)
        rs = flexarm.runner.run_batch(cfgs, outputs=(), threads=2)
        out["after_batch"] = vm()
        out["runs"] = len(rs)
        out["rows"] = sum(len(r.time) for r in rs)
        del rs
        tracemalloc.start()
        flexarm.runner.run_batch(cfgs, outputs=(), threads=2)
        out["traced_batch_peak_mb"] = tracemalloc.get_traced_memory()[1] / MB
        tracemalloc.stop()
    out["ru_maxrss_mb"] = maxrss_mb()
    return out


# -- sections ---------------------------------------------------------------------------------
@dataclass
class Settings:
    quick: bool
    repeat: int
    repeat_ds: int
    repeat_jit: int
    repeat_baseline: int
    n_batch: int
    repeat_batch: int
    links: tuple[int, ...]
    modes: tuple[int, ...]
    patterns: tuple[str, ...]
    repeat_scaling: int
    repeat_startup: int
    t_jit: float


def settings(quick: bool) -> Settings:
    if quick:
        return Settings(True, 5, 2, 1, 1, 8, 2, (3, 5), (2, 4), ("last",), 1, 3, 0.1)
    return Settings(
        False, 20, 5, 3, 3, 32, 5, (3, 5, 8), (2, 4, 8), ("last", "alternate"), 5, 5, 0.3
    )


def section_paper(cfg: Settings) -> dict[int, dict[str, Any]]:
    import flexarm
    import flexarm.runner as runner

    header(1, "the paper's run (examples/paper.toml, 3 s at dt = 1 ms)")
    cfgs = {case: case_config(case) for case in CASES}
    first = {}
    for case, c in cfgs.items():  # first calls: load (or compile) the kernels
        w1, _, _ = once(lambda c=c: flexarm.run(c, outputs=()))
        w2, _, _ = once(lambda c=c: flexarm.run(c).ds)
        first[case] = (w1, w2)
    print(
        "  first call in this process (kernels loaded from the cache, or compiled if the "
        "source changed):"
    )
    for case, (w1, w2) in first.items():
        print(f"    {CASES[case]:<30} run {w1:8.3f} s   run + .ds {w2:8.3f} s")
    record("paper", "first_call_s", {str(k): v for k, v in first.items()})
    print(
        "  (the variants of a case are measured round-robin, one repeat of each in turn, so "
        "that a noisy phase of the machine falls on all of them alike)"
    )
    table_head()
    out: dict[int, dict[str, Any]] = {}
    for case, c in cfgs.items():

        def setup_result(c: Any = c) -> Any:
            r = runner.prepare(c, ())
            return r, runner.advance(r)

        # (key, label, fn, setup, per-step?); the build cache is cleared and refilled by
        # "run_nocache", so every later variant of the round finds it filled
        variants: list[tuple[str, str, Callable[[Any], Any], Any, bool]] = [
            (
                "run_nocache",
                "run, outputs=(), build cache cleared each run",
                lambda _, c=c: flexarm.run(c, outputs=()),
                runner.build_cached.cache_clear,
                True,
            ),
            (
                "run",
                "run, outputs=() (build cached)",
                lambda _, c=c: flexarm.run(c, outputs=()),
                None,
                True,
            ),
        ]
        waist = all(hasattr(runner, n) for n in ("prepare", "advance", "finish"))
        if waist:  # the three doors of a run: its parts
            variants += [
                (
                    "setup",
                    "  setup (build cached, task, strategy, arrays)",
                    lambda _, c=c: runner.prepare(c, ()),
                    None,
                    True,
                ),
                (
                    "loop",
                    "  time loop only (compiled)",
                    lambda r: runner.advance(r),
                    lambda c=c: runner.prepare(c, ()),
                    True,
                ),
                (
                    "result",
                    "  Result (lazy wrap)",
                    lambda ro: runner.finish(*ro),
                    setup_result,
                    True,
                ),
            ]
        variants.append(
            (
                "build",
                "  flexarm.build(cfg.arm) alone",
                lambda _, c=c: flexarm.build(c.arm),
                None,
                False,
            )
        )
        ds_variants: list[tuple[str, str, Callable[[Any], Any], Any, bool]] = [
            (
                "run_ds",
                "flexarm.run(cfg).ds (all derived outputs)",
                lambda _, c=c: flexarm.run(c).ds,
                None,
                True,
            ),
            ("ds_only", "  of which .ds alone", lambda r: r.ds, lambda c=c: flexarm.run(c), True),
        ]
        res: dict[str, Any] = {}
        res.update(round_robin(variants, cfg.repeat))
        res.update(round_robin(ds_variants, cfg.repeat_ds))
        rows = len(res["run"].value.time)
        status = res["run"].value.status
        print(f"  {CASES[case]}: {rows} rows, {status}")
        order = ["run", "run_nocache", "run_ds", "ds_only", "setup", "loop", "result", "build"]
        labels = {k: (lab, per) for k, lab, _, _, per in variants + ds_variants}
        for key in order:
            if key in res:
                row(labels[key][0], res[key], 1, rows if labels[key][1] else None)
        if not waist:
            print("  (breakdown skipped: no runner.prepare / advance / finish)")
        res["rows"] = rows
        res["status"] = status
        out[case] = res
        record(
            "paper",
            f"case{case}",
            {k: (v.json() if isinstance(v, Sample) else v) for k, v in res.items()},
        )
    target(
        "paper Case 1 run",
        out[1]["run"].med,
        f"median of {cfg.repeat}, flexarm.run(cfg, outputs=()), build cached",
    )
    for case in (2, 3):
        target(
            f"paper Case {case} per step",
            out[case]["run"].med / out[case]["rows"],
            f"median run / {out[case]['rows']} rows",
        )
    return out


def section_jit(cfg: Settings, paper: dict[int, dict[str, Any]] | None) -> None:
    import flexarm

    header(2, f"compiled vs uncompiled (FLEXARM_JIT=0, child process, {cfg.t_jit:g} s runs)")
    child = run_child(
        "uncompiled",
        ["--t-end", str(cfg.t_jit), "--repeat", str(cfg.repeat_jit)],
        env={"FLEXARM_JIT": "0"},
    )
    if child["jit_enabled"]:
        print("  WARNING: the child ran compiled (FLEXARM_JIT=0 not honoured)")
    record("jit", "uncompiled_child", child)
    table_head()
    for case in CASES:
        c = case_config(case, cfg.t_jit)
        flexarm.run(c, outputs=())
        s_c = measure(lambda _, c=c: flexarm.run(c, outputs=()), cfg.repeat)
        rows = len(s_c.value.time)
        u = child[str(case)]
        s_u = Sample(u["wall_s"], u["cpu_s"])
        print(
            f"  {CASES[case]}: {rows} rows ({u['rows']} uncompiled), first uncompiled run "
            f"{u['first_wall_s']:.3f} s"
        )
        row("uncompiled", s_u, 1, u["rows"])
        row("compiled (same run)", s_c, 1, rows)
        r_short = (s_u.med / u["rows"]) / (s_c.med / rows)
        line = f"    ratio per step (median): {r_short:8.1f} x vs the same {cfg.t_jit:g} s run"
        rec = {"compiled": s_c.json(rows=rows), "ratio_same_run": r_short}
        if paper and case in paper:
            p = paper[case]
            r_long = (s_u.med / u["rows"]) / (p["run"].med / p["rows"])
            line += f",  {r_long:8.1f} x vs the 3 s run"
            rec["ratio_3s_run"] = r_long
            if "loop" in p:
                r_loop = (s_u.med / u["rows"]) / (p["loop"].med / p["rows"])
                line += f",  {r_loop:8.1f} x vs the 3 s loop only"
                rec["ratio_3s_loop"] = r_loop
        print(line)
        record("jit", f"case{case}", rec)


def section_baseline(cfg: Settings, paper: dict[int, dict[str, Any]] | None) -> None:
    import numpy as np

    import flexarm

    header(3, "hand-written sympy + scipy baseline (benchmarks/baseline_sympy.py), Case 1")
    sys.path.insert(0, str(HERE))
    try:
        import baseline_sympy
    finally:
        sys.path.remove(str(HERE))
    w, c, b = once(lambda: baseline_sympy.setup_baseline(PAPER))
    print(
        f"  setup_baseline: {w:.3f} s wall ({c:.3f} s cpu): flexarm.build {b.build_time:.3f} s, "
        f"sympy derivation {b.derive_time:.3f} s, lambdify {b.lambdify_time:.3f} s"
    )
    runs = []
    s = Sample()
    for _ in range(cfg.repeat_baseline):
        c0 = time.process_time()
        r = baseline_sympy.run_baseline(
            t_end=3.0, dt=1e-3, method="DOP853", rtol=1e-8, atol=1e-10, baseline=b
        )
        s.cpu.append(time.process_time() - c0)
        s.wall.append(r["wall_time"])
        runs.append(r)
    rows = len(runs[0]["times"])
    nfev = runs[0]["nfev"]
    print(
        f"  integration: solve_ivp DOP853, rtol 1e-8, atol 1e-10, {rows} output rows, "
        f"{nfev} rhs calls ({s.med / nfev * 1e6:.1f} us per rhs call, median)"
    )
    table_head()
    row("baseline integration (its wall_time)", s, 1, rows)
    # flexarm's own adaptive DOP853 scheme on the same problem
    d = case_dict(paper_dict(3.0), 1)
    d["simulation"]["scheme"] = "adaptive"
    c_ad = flexarm.from_dict(d)
    flexarm.run(c_ad, outputs=())
    s_ad = measure(lambda _: flexarm.run(c_ad, outputs=()), cfg.repeat)
    row("flexarm adaptive (DOP853, same tolerances)", s_ad, 1, len(s_ad.value.time))
    dq = float(np.max(np.abs(s_ad.value.ds["q"].values - runs[0]["q"])))
    print(f"  max |q_baseline - q_flexarm adaptive| = {dq:.2e} rad")
    rec: dict[str, Any] = {
        "setup_wall_s": w,
        "setup_cpu_s": c,
        "build_s": b.build_time,
        "derive_s": b.derive_time,
        "lambdify_s": b.lambdify_time,
        "integration": s.json(rows=rows, nfev=nfev),
        "flexarm_adaptive": s_ad.json(rows=len(s_ad.value.time)),
        "max_dq_rad": dq,
    }
    if paper and 1 in paper:
        p = paper[1]
        ratio_run = s.med / p["run"].med
        ratio_step = (s.med / rows) / (p["run"].med / p["rows"])
        print(
            f"  baseline / flexarm paper scheme Case 1 (median, per run):  {ratio_run:8.0f} x; "
            f"per step {ratio_step:8.0f} x"
        )
        print(
            "  baseline / flexarm adaptive (the same integrator over flexarm's compiled "
            f"right-hand side), per run: {s.med / s_ad.med:.1f} x"
        )
        rec.update(ratio_run=ratio_run, ratio_step=ratio_step, ratio_adaptive=s.med / s_ad.med)
    record("baseline", "baseline", rec)


def section_compile(cfg: Settings) -> None:
    header(4, "compile time (child processes, NUMBA_CACHE_DIR = a fresh empty directory)")
    cold = run_child("compile", env=snapshot_env())
    warm = run_child("compile", env=snapshot_env())
    env = snapshot_env()
    jit_cache = Path(env["NUMBA_CACHE_DIR"]).parent / "cache-jit"
    jit_cache.mkdir(exist_ok=True)
    jit = run_child("compile", env={**env, "NUMBA_CACHE_DIR": str(jit_cache), "FLEXARM_AOT": "0"})
    print(
        f"  on a copy of the source taken at the start (key {cold['source_key']}), imported "
        f"from {Path(cold['flexarm_file']).parent.parent}; kernels compiled at install: "
        f"{'yes' if cold['aot'] else 'NO (the first two columns are the JIT path too)'}"
    )
    labels = (
        ("import_runner", "import flexarm.runner (numba, kernels' modules)"),
        ("case1_first", "first flexarm.run, Case 1"),
        ("case1_second", "second flexarm.run, Case 1"),
        ("case2_first", "then first Case 2"),
        ("case3_first", "then first Case 3"),
        ("ds_first", "then first run(...).ds (derived outputs)"),
        ("batch_first", "then first run_batch (2 runs, 2 threads)"),
    )
    print(
        f"  {'':<50} {'cold [s]':>10} {'cached [s]':>11} {'cold, JIT only':>15}"
        "   (wall; cpu in the JSON; JIT only: FLEXARM_AOT=0)"
    )
    for key, label in labels:
        print(f"  {label:<50} {cold[key][0]:>10.3f} {warm[key][0]:>11.3f} {jit[key][0]:>15.3f}")
    print(
        f"  {'whole child process':<50} {cold['process_wall_s']:>10.3f} "
        f"{warm['process_wall_s']:>11.3f} {jit['process_wall_s']:>15.3f}"
    )
    print(
        f"  peak resident memory of the child: cold {cold['vm']['peak']:.0f} MB, cached "
        f"{warm['vm']['peak']:.0f} MB, cold JIT only {jit['vm']['peak']:.0f} MB"
    )
    print(
        f"  cache after the cold run: {cold['cache_files']} files, {cold['cache_mb']:.1f} MB "
        f"in {Path(cold['cache_dir']).name}"
    )
    if cold["source_key"] != warm["source_key"]:
        print(
            "  WARNING: the package source changed between the two children: the cached "
            "figures include a compile"
        )
    record("compile", "cold", cold)
    record("compile", "cached", warm)
    record("compile", "cold_jit_only", jit)
    target(
        "cold compile (first Case 1 run)",
        cold["case1_first"][0],
        f"{'compiled at install' if cold['aot'] else 'JIT'}; then Case 2 "
        f"{cold['case2_first'][0]:.3f} s, Case 3 {cold['case3_first'][0]:.3f} s, .ds "
        f"{cold['ds_first'][0]:.3f} s; JIT only (FLEXARM_AOT=0) {jit['case1_first'][0]:.1f} s",
    )
    target(
        "cached start (first Case 1 run)",
        warm["case1_first"][0],
        f"import flexarm.runner {warm['import_runner'][0]:.3f} s before it",
    )


def section_batch(cfg: Settings) -> None:
    import numpy as np

    import flexarm
    import flexarm.runner as runner

    n = cfg.n_batch
    header(5, f"batch: {n} runs of Case 1, q_deg = [59 + k, -150, 60], 3 s each")
    cfgs = batch_configs(n)
    runner.run_batch(cfgs[:2], outputs=(), threads=1)
    runner.run_batch(cfgs[:2], outputs=(), threads=2)
    s1 = measure(lambda _: runner.run_batch(cfgs, outputs=(), threads=1), cfg.repeat_batch)
    s2 = measure(lambda _: runner.run_batch(cfgs, outputs=(), threads=2), cfg.repeat_batch)
    ss = measure(lambda _: [flexarm.run(c, outputs=()) for c in cfgs], cfg.repeat_batch)
    s_setup = None
    try:
        s_setup = measure(lambda _: [runner.prepare(c, ()) for c in cfgs], cfg.repeat_batch)
    except (AttributeError, TypeError) as exc:
        print(f"  (setup timing skipped: {exc})")
    rows = sum(len(r.time) for r in ss.value)
    statuses = sorted({r.status for r in ss.value})
    same1 = all(
        np.array_equal(a.ds["q"].values, b.ds["q"].values)
        and np.array_equal(a.ds["phi"].values, b.ds["phi"].values)
        for a, b in zip(s1.value, ss.value, strict=True)
    )
    same2 = all(
        np.array_equal(a.ds["q"].values, b.ds["q"].values)
        and np.array_equal(a.ds["phi"].values, b.ds["phi"].values)
        for a, b in zip(s2.value, ss.value, strict=True)
    )
    print(
        f"  {rows} rows in all ({statuses}); batch q and phi identical to the single runs: "
        f"1 thread {same1}, 2 threads {same2}"
    )
    print(f"  {'':<40} {'per batch [ms]':^29}   {'steps/s per core (median)':>26}  cpu/wall")
    print(f"  {'what':<40} {'min':>9} {'median':>9} {'max':>9}")
    res: dict[str, Any] = {
        "runs": n,
        "rows": rows,
        "identical_1": same1,
        "identical_2": same2,
        "statuses": statuses,
    }
    for label, s, cores in (
        ("run_batch, threads=1", s1, 1),
        ("run_batch, threads=2", s2, 2),
        (f"{n} x flexarm.run, one by one", ss, 1),
    ):
        rate = rows / s.med / cores
        print(f"  {label:<40} {trio(s.scaled(1e3))}   {rate:>26.4g}  {s.cpu_ratio:8.2f}")
        res[label] = s.json(steps_per_s_per_core=rate, cores=cores)
    if s_setup is not None:
        print(f"  {'  of which setup of the runs':<40} {trio(s_setup.scaled(1e3))}")
        res["setup"] = s_setup.json()
    speedup = s1.med / s2.med
    print(
        f"  2-thread speed-up (median/median): {speedup:.2f} x   (min/min {s1.min / s2.min:.2f} x)"
    )
    print(
        f"  CPU the 2-thread batch obtained: {s2.cpu_ratio:.2f} cores (cpu/wall); a speed-up "
        "cannot exceed it, and a niced process on a machine where another process keeps a "
        "core busy gets about one"
    )
    res["speedup"] = speedup
    res["cores_obtained_2"] = s2.cpu_ratio
    record("batch", "batch", res)
    target("batch, 1 thread, steps/s per core", rows / s1.med, f"{n} runs, {rows} rows")
    target("batch, 2 threads, steps/s per core", rows / s2.med / 2, f"{n} runs, {rows} rows")
    target("batch 2-thread speed-up", speedup, "median threads=1 / median threads=2")


def section_scaling(cfg: Settings) -> None:
    import flexarm
    import flexarm.runner as runner

    header(6, "scaling: links x modes, 3 s line task, per step (median; min-max)")
    res = []
    for pattern in cfg.patterns:
        what = (
            "last link flexible"
            if pattern == "last"
            else "every other link flexible, counted from the tip"
        )
        print(f"  {what}:")
        print(
            f"  {'links':>5} {'modes':>5} {'n_F':>4} {'rows':>5} | "
            f"{'Case 1 run [us/step]':>24} {'loop':>6} | {'Case 2 run [us/step]':>24} "
            f"{'loop':>6} | status"
        )
        for n_links in cfg.links:
            for modes in cfg.modes:
                line = ""
                entry: dict[str, Any] = {"pattern": pattern, "links": n_links, "modes": modes}
                statuses = []
                rows_list = []
                for case in (1, 2):
                    c = flexarm.from_dict(scaling_dict(n_links, modes, pattern, case))
                    flexarm.run(c, outputs=())
                    s = measure(lambda _, c=c: flexarm.run(c, outputs=()), cfg.repeat_scaling)
                    rows = len(s.value.time)
                    entry["n_f"] = int(s.value.attrs["n_flex"])
                    try:
                        s_loop = measure(
                            lambda r: runner.advance(r),
                            cfg.repeat_scaling,
                            setup=lambda c=c: runner.prepare(c, ()),
                        )
                        loop = f"{s_loop.med / rows * 1e6:6.1f}"
                        entry[f"case{case}_loop"] = s_loop.json(rows=rows)
                    except (AttributeError, TypeError):
                        loop = f"{'-':>6}"
                    mn, md, mx = s.scaled(1e6 / rows)
                    line += f"{md:8.1f} ({mn:6.1f}-{mx:6.1f}) {loop} | "
                    entry[f"case{case}"] = s.json(rows=rows, status=s.value.status)
                    statuses.append(s.value.status)
                    rows_list.append(rows)
                st = "/".join(statuses)
                rw = (
                    "/".join(str(r) for r in rows_list)
                    if len(set(rows_list)) > 1
                    else str(rows_list[0])
                )
                print(
                    f"  {n_links:>5} {modes:>5} {entry['n_f']:>4} {rw:>5} | {line}{st}", flush=True
                )
                res.append(entry)
    record("scaling", "table", res)


def section_memory(cfg: Settings) -> None:
    header(7, "memory (child processes; resident set of the whole process, in MB)")
    p = run_child("memory", ["--what", "paper"], env=snapshot_env())
    b = run_child("memory", ["--what", "batch", "--n-batch", str(cfg.n_batch)], env=snapshot_env())
    reset = "reset after loading" if p["peak_reset"] else "NOT reset: whole process life"
    print(
        f"  after import + loading the kernels ({p['warmup_s']:.2f} s): rss "
        f"{p['warm']['rss']:.1f}, peak so far {p['warm']['peak']:.1f} (interpreter, numpy, "
        f"numba/LLVM, the kernels; peak {reset})"
    )
    print(
        f"  {'what':<44} {'rss before':>10} {'peak during':>11} {'peak - before':>13} "
        f"{'traced peak':>11}"
    )
    lines = [
        (
            f"paper Case 1, run(outputs=()), {p['rows']} rows",
            p["before"],
            p["after_run"],
            p["traced_run_peak_mb"],
        ),
        (
            "paper Case 1, run(cfg).ds (all outputs)",
            p["before_ds"],
            p["after_ds"],
            p["traced_ds_peak_mb"],
        ),
        (
            f"batch, {b['runs']} runs, 2 threads, {b['rows']} rows",
            b["before"],
            b["after_batch"],
            b["traced_batch_peak_mb"],
        ),
    ]
    for label, before, after, traced in lines:
        print(
            f"  {label:<44} {before['rss']:>10.1f} {after['peak']:>11.1f} "
            f"{after['peak'] - before['rss']:>13.1f} {traced:>11.2f}"
        )
    print(
        f"  the paper dataset holds {p['dataset_mb']:.2f} MB.  (ru_maxrss is not used for the "
        "children: Linux carries the parent's high-water mark over fork and exec into it)"
    )
    print(
        "  (traced: tracemalloc's peak of Python/NumPy allocations during the call, which "
        "includes the state arrays and the dataset but not numba's own allocations inside "
        "kernels)"
    )
    record("memory", "paper", p)
    record("memory", "batch", b)


def section_startup(cfg: Settings) -> None:
    import flexarm

    header(8, f"start-up and build (subprocesses, {cfg.repeat_startup} repeats)")
    py = sys.executable
    n = cfg.repeat_startup
    bare = time_command([py, "-c", "pass"], n)
    imp = time_command([py, "-c", "import flexarm"], n)
    imp_core = time_command([py, "-c", "import flexarm.runner"], n)
    cumul = []
    for _ in range(n):
        p = subprocess.run(
            [py, "-X", "importtime", "-c", "import flexarm"],
            capture_output=True,
            text=True,
            check=True,
            cwd=ROOT,
        )
        for ln in p.stderr.splitlines():
            parts = [x.strip() for x in ln.split("|")]
            if len(parts) == 3 and parts[2] == "flexarm":
                cumul.append(int(parts[1]) * 1e-6)
    script = Path(py).parent / "flexarm"
    help_cmds = []
    if script.exists():
        help_cmds.append(("flexarm --help (console script next to python)", [str(script)]))
    on_path = shutil.which("flexarm")
    if on_path and Path(on_path).resolve() != script.resolve():
        help_cmds.append((f"flexarm --help (on PATH: {on_path})", [on_path]))
    if not help_cmds:
        help_cmds.append(("python -m flexarm.cli --help", [py, "-m", "flexarm.cli"]))
    helps = [(label, time_command([*cmd, "--help"], n)) for label, cmd in help_cmds]
    print(f"  {'what':<56} {'min':>8} {'median':>8} {'max':>8}  [s]  cpu/wall")
    rows = [
        ("python -c pass (interpreter alone)", bare),
        ("python -c 'import flexarm'", imp),
        ("python -c 'import flexarm.runner' (numba, kernels)", imp_core),
        *helps,
    ]
    for label, s in rows:
        print(f"  {label:<56} {trio(s.scaled(1), 8, 3)}       {s.cpu_ratio:5.2f}")
    if cumul:
        print(
            f"  -X importtime, flexarm cumulative: min {min(cumul):.3f} s, "
            f"median {statistics.median(cumul):.3f} s"
        )
    d = paper_dict()
    d["arm"]["links"][2]["modes"] = 30
    arm = flexarm.from_dict(d).arm
    w0, _, _ = once(lambda: flexarm.build(arm))
    s_b = measure(lambda _: flexarm.build(arm), n)
    print(
        f"  {'flexarm.build, paper arm, 30 modes on link 3':<56} {trio(s_b.scaled(1), 8, 3)}"
        f"       {s_b.cpu_ratio:5.2f}   (first call {w0:.3f} s)"
    )
    record("startup", "python_pass", bare.json())
    record("startup", "import_flexarm", imp.json(importtime_cumulative_s=cumul))
    record("startup", "import_flexarm_runner", imp_core.json())
    for label, s in helps:
        record("startup", label, s.json())
    record("startup", "build_30_modes", s_b.json(first_s=w0))
    target(
        "import flexarm",
        min(imp.wall),
        f"min of {n} `python -c 'import flexarm'` "
        f"(interpreter start included; median {imp.med:.3f} s)",
    )
    target("flexarm --help", min(helps[0][1].wall), f"min of {n}, {helps[0][0]}")
    target("flexarm.build, 30 modes", s_b.med, f"median of {n}")


# -- report -----------------------------------------------------------------------------------
def machine() -> dict[str, Any]:
    info: dict[str, Any] = {"python": sys.version.split()[0], "platform": platform.platform()}
    try:
        text = Path("/proc/cpuinfo").read_text()
        names = [
            ln.split(":", 1)[1].strip() for ln in text.splitlines() if ln.startswith("model name")
        ]
        info["cpu"] = names[0] if names else platform.processor()
        info["logical_cpus_in_cpuinfo"] = len(names)
        mem = [
            ln for ln in Path("/proc/meminfo").read_text().splitlines() if ln.startswith("MemTotal")
        ]
        info["memory"] = mem[0].split(":", 1)[1].strip() if mem else ""
    except OSError:
        info["cpu"] = platform.processor()
    info["cpu_count"] = os.cpu_count()
    info["affinity"] = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None
    info["nice"] = os.nice(0)
    try:
        import numba
        import numpy

        info["numpy"] = numpy.__version__
        info["numba"] = numba.__version__
        info["numba_threads"] = numba.config.NUMBA_NUM_THREADS
    except ImportError:
        pass
    try:
        info["git_head"] = subprocess.run(
            ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True, text=True
        ).stdout.strip()
        dirty = (
            subprocess.run(
                ["git", "-C", str(ROOT), "status", "--porcelain", "src"],
                capture_output=True,
                text=True,
            )
            .stdout.strip()
            .splitlines()
        )
        info["src_files_modified"] = len(dirty)
    except OSError:
        pass
    return info


def print_targets() -> None:
    print("\n== targets (judged on the figures named; wall clock, perf_counter)")
    for name, t in REPORT["targets"].items():
        unit = t["unit"]

        def fmt(v: float, unit: str = unit) -> str:
            if unit == "s":
                return (
                    f"{v * 1e6:.3g} us"
                    if v < 1e-3
                    else (f"{v * 1e3:.3g} ms" if v < 1 else f"{v:.3g} s")
                )
            if unit == "1/s":
                return f"{v:.3g} /s"
            return f"{v:.3g} x"

        verdict = "PASS" if t["pass"] else f"short by {t['short_by_factor']:.2f}x"
        print(
            f"  {name:<38} {t['op']} {fmt(t['limit']):>9}   measured {fmt(t['measured']):>10}"
            f"   {verdict:<18} {t['detail']}"
        )


def noise_note(load0: list[float], load1: list[float]) -> None:
    ratios = []
    for sec in REPORT["sections"].get("paper", {}).values():
        if isinstance(sec, dict):
            for v in sec.values():
                if isinstance(v, dict) and "cpu_over_wall" in v:
                    ratios.append(v["cpu_over_wall"])
    cores = os.cpu_count() or 1
    print("\n== noise")
    print(
        f"  load average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, after "
        f"{load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f} on {cores} cores"
    )
    if ratios:
        print(
            f"  cpu/wall of the single-threaded paper timings: min {min(ratios):.2f}, median "
            f"{statistics.median(ratios):.2f} (1.00: the process had a core to itself)"
        )
    b = REPORT["sections"].get("batch", {}).get("batch")
    if b:
        print(
            f"  the 2-thread batch obtained {b['cores_obtained_2']:.2f} cores (cpu/wall) of "
            f"{cores}; this process runs at nice {os.nice(0)}"
        )
    by = REPORT.get("noise_by_section", {})
    if by:
        print(
            f"  {'section':<44} {'wall [s]':>8} {'others [cores]':>14} {'steal [cores]':>13}"
            f" {'load at start':>13}"
        )
        for name, v in by.items():
            print(
                f"  {name[:44]:<44} {v['wall_s']:>8.1f} {v['other_processes_cores']:>14.2f}"
                f" {v['steal_cores']:>13.3f} {v['load_at_start'][0]:>13.2f}"
            )
        print(
            "  (others: CPU the rest of the machine used meanwhile, from /proc/stat less this "
            "process and its children; steal: time the hypervisor gave the CPUs to others)"
        )
    print(
        "  max/min of a row is the spread of its repeats; on this shared machine the other "
        "processes only ever add time, so the min is the best estimate of the undisturbed "
        "cost and the median (judged) includes the typical disturbance."
    )


def main(argv: Sequence[str] | None = None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument(
        "--quick",
        action="store_true",
        help="fewer repeats, a smaller batch and grid, no cold-compile children",
    )
    ap.add_argument("--json", metavar="PATH", help="also write every number to PATH (JSON)")
    ap.add_argument("--only", nargs="+", choices=SECTIONS, help="run these sections only")
    ap.add_argument("--child", help=argparse.SUPPRESS)
    ap.add_argument("--t-end", type=float, default=0.3, help=argparse.SUPPRESS)
    ap.add_argument("--repeat", type=int, default=3, help=argparse.SUPPRESS)
    ap.add_argument("--what", default="paper", help=argparse.SUPPRESS)
    ap.add_argument("--n-batch", type=int, default=32, help=argparse.SUPPRESS)
    args = ap.parse_args(argv)

    from flexarm.exceptions import FlexarmWarning

    warnings.simplefilter("ignore", FlexarmWarning)  # Case 3's "eps2 has no effect", per run
    if args.child:
        if args.child == "uncompiled":
            out = child_uncompiled(args.t_end, args.repeat)
        elif args.child == "compile":
            out = child_compile()
        elif args.child == "memory":
            out = child_memory(args.what, args.n_batch)
        else:
            raise SystemExit(f"unknown child mode {args.child!r}")
        print(json.dumps(out))
        return

    cfg = settings(args.quick)
    sections = args.only or [s for s in SECTIONS if not (cfg.quick and s == "compile")]
    from flexarm import _jit

    load0 = loadavg()
    key0 = _jit._source_key()
    info = machine()
    REPORT["machine"] = info
    REPORT["command"] = " ".join([Path(sys.executable).name, *sys.argv])
    REPORT["settings"] = cfg.__dict__
    REPORT["load_before"] = load0
    print("flexarm core benchmark:", REPORT["command"])
    print(
        f"  machine: {info.get('cpu')}, {info['cpu_count']} logical CPUs "
        f"({info.get('affinity')} usable), {info.get('memory', '')}; nice {info['nice']}"
    )
    print(
        f"  python {info['python']}, numpy {info.get('numpy')}, numba {info.get('numba')} "
        f"({info.get('numba_threads')} threads); git {info.get('git_head')} with "
        f"{info.get('src_files_modified')} files under src/ modified; source key {key0}"
    )
    print(f"  load average before: {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}")
    print("  times: time.perf_counter (wall; reported and judged), cpu/wall from time.process_time")
    if cfg.quick and not args.only:
        print(
            "  --quick: the cold-compile section is skipped (run without --quick, or "
            "--only compile)"
        )

    if "compile" in sections or "memory" in sections:
        snapshot_env()  # the copy of the source those children import: the one imported here
    try:
        paper = None
        if "paper" in sections:
            paper = section_paper(cfg)
        if "jit" in sections:
            section_jit(cfg, paper)
        if "baseline" in sections:
            section_baseline(cfg, paper)
        if "compile" in sections:
            section_compile(cfg)
        if "batch" in sections:
            section_batch(cfg)
        if "scaling" in sections:
            section_scaling(cfg)
        if "memory" in sections:
            section_memory(cfg)
        if "startup" in sections:
            section_startup(cfg)
    finally:
        if "root" in _SNAPSHOT:
            shutil.rmtree(_SNAPSHOT["root"], ignore_errors=True)

    close_section()
    load1 = loadavg()
    REPORT["load_after"] = load1
    key1 = _jit._source_key()
    REPORT["source_key"] = [key0, key1]
    print_targets()
    noise_note(load0, load1)
    if key1 != key0:
        print(
            f"  NOTE: the package source changed during the run (source key {key0} -> "
            f"{key1}); this process had imported it before, and the compile and memory "
            "children import a copy taken at the start, but the uncompiled and start-up "
            "children import the working tree as it was when they started."
        )
    if args.json:
        Path(args.json).write_text(json.dumps(REPORT, indent=1, default=float) + "\n")
        print(f"  numbers written to {args.json}")


if __name__ == "__main__":
    main()
