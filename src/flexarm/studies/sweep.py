"""`flexarm sweep`: many runs of one model file, on local processes or a Dask cluster, resumable.

A sweep is the base model file and a set of points: a grid (``--grid KEY=V1,V2``, the product
of every grid key), random samples (``--random N --seed S`` over ``--range KEY=LO:HI``, a Latin
hypercube) and strategies (``--strategies a,b``, crossed with both).  Every key is a dotted path
of the model file, as for ``--set``.  Each point is one run through :func:`flexarm.run`; its
row in the table holds the swept values, the status, the metrics of
:func:`flexarm.studies.common.row_of`, the wall time and, for a failed run, the error.

The table is written incrementally: rows are flushed in chunks to ``DIR/parts/part-*.parquet``
(each written to a temporary file and renamed, so a part is whole or absent), and the parts
are joined into ``DIR/sweep.parquet`` (and ``sweep.csv`` on request) at the end.  A run is
keyed by a hash of its full configuration, so ``--resume`` skips every run whose row is
already in a part, and an interrupted sweep keeps what it finished.

Executors: ``serial`` (in this process), local worker processes (the default), or a
``dask.distributed`` cluster (``--scheduler tcp://HOST:PORT``; ``local`` starts a
``LocalCluster``).  A failing run is recorded (status ``failed`` and its error) and the sweep
goes on; a worker that dies is retried once, then its run is recorded as failed.

This module is an edge: the core never imports it.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import signal
import time
from collections.abc import Callable, Iterator, Mapping, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pandas as pd

from flexarm._io import atomic_path, atomic_write_text
from flexarm.exceptions import InvalidConfig

#: Runs per task sent to a worker (amortises the inter-process cost of a 30 ms run).
CHUNK = 8

#: Rows per part file of the table.
PART_ROWS = 64

#: Metric columns of a row (from :func:`flexarm.studies.common.row_of`), in table order.
METRICS: tuple[str, ...] = (
    "max_ee_mm",
    "rms_ee_mm",
    "residual_mm",
    "locked_residual_mm",
    "max_err_nominal_mm",
    "max_err_actual_mm",
    "peak_qd_deg_s",
    "peak_qd_time_s",
    "peak_joint",
    "rms_qd_deg_s",
    "qd_after_1s_deg_s",
    "qd_final_deg_s",
    "motion_end_s",
    "min_manipulability_m2",
    "peak_tau_Nm",
)

#: The derived outputs a sweep computes for its metrics (no centrelines: they cost the most).
OUTPUTS: tuple[str, ...] = ("kinematics", "torques")


# --------------------------------------------------------------------------------------------
# points
# --------------------------------------------------------------------------------------------
def split_values(text: str) -> list[str]:
    """Split ``V1,V2,...`` at the commas outside brackets and quotes (``[1, 2],[3, 4]``)."""
    out: list[str] = []
    depth = 0
    quote = ""
    cur = ""
    for ch in text:
        if quote:
            quote = "" if ch == quote else quote
        elif ch in "\"'":
            quote = ch
        elif ch in "[{":
            depth += 1
        elif ch in "]}":
            depth -= 1
        elif ch == "," and depth == 0:
            out.append(cur.strip())
            cur = ""
            continue
        cur += ch
    out.append(cur.strip())
    return [v for v in out if v]


def _literal(text: str) -> Any:
    """A value as the model file would read it (TOML literal), else the text itself."""
    import tomllib

    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text


def parse_grid(items: Sequence[str]) -> dict[str, list[Any]]:
    """``["KEY=V1,V2", ...]`` -> ``{KEY: [V1, V2]}`` (values as TOML literals)."""
    grid: dict[str, list[Any]] = {}
    for item in items:
        key, sep, values = item.partition("=")
        key = key.strip()
        if not sep or not key or not values.strip():
            raise InvalidConfig(
                f"--grid {item!r} must be KEY=V1,V2,... (e.g. strategy.xi_c=0.3,0.5,0.7)",
                "grid",
                item,
            )
        if key in grid:
            raise InvalidConfig(f"--grid key {key!r} is given twice", "grid", item)
        vals = [_literal(v) for v in split_values(values)]
        seen: list[str] = []
        for v in vals:
            text = json.dumps(v, sort_keys=True)
            if text in seen:
                raise InvalidConfig(
                    f"--grid {key!r} gives the value {v!r} twice (each value is one point)",
                    "grid",
                    item,
                )
            seen.append(text)
        grid[key] = vals
    return grid


def parse_ranges(items: Sequence[str]) -> dict[str, tuple[float, float]]:
    """``["KEY=LO:HI", ...]`` -> ``{KEY: (LO, HI)}`` with finite LO < HI."""
    ranges: dict[str, tuple[float, float]] = {}
    for item in items:
        key, sep, rng = item.partition("=")
        lo_s, sep2, hi_s = rng.partition(":")
        try:
            lo, hi = float(lo_s), float(hi_s)
        except ValueError:
            lo = hi = math.nan
        key = key.strip()
        if not (sep and sep2 and key and math.isfinite(lo) and math.isfinite(hi) and lo < hi):
            raise InvalidConfig(
                f"--range {item!r} must be KEY=LO:HI with finite numbers LO < HI "
                "(e.g. strategy.xi_c=0.2:0.9)",
                "range",
                item,
            )
        ranges[key] = (lo, hi)
    return ranges


#: The most points one sweep takes (its points and rows are held in memory).
MAX_POINTS = 100_000


@dataclass(frozen=True)
class SweepSpec:
    """What to sweep.

    Attributes:
        grid: key -> values; every combination is a point.
        ranges: key -> (lo, hi); ``n_random`` Latin-hypercube samples over them.
        n_random: number of random samples (0: none).
        seed: seed of the random samples.
        strategies: strategy names crossed with the points (empty: the file's).
    """

    grid: Mapping[str, Sequence[Any]] = field(default_factory=dict)
    ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    n_random: int = 0
    seed: int = 0
    strategies: Sequence[str] = ()

    @property
    def size(self) -> int:
        """How many points :meth:`points` gives (counted without building them)."""
        n = max(1, len(self.strategies)) * max(1, self.n_random)
        for values in self.grid.values():
            n *= len(values)
        return n

    def points(self) -> list[dict[str, Any]]:
        """The points: one dict of ``key -> value`` per run (``strategy.name`` included)."""
        import itertools

        if not (self.grid or self.ranges or self.n_random or self.strategies):
            raise InvalidConfig(
                "nothing to sweep: give --grid KEY=V1,V2, --random N --range KEY=LO:HI or "
                "--strategies a,b",
                "grid",
                None,
            )
        if self.size > MAX_POINTS:
            raise InvalidConfig(
                f"the sweep has {self.size} points, more than {MAX_POINTS} in one sweep (split "
                "it over several --out directories, or sample it with --random)",
                "grid",
                self.size,
            )

        if self.n_random < 0:
            raise InvalidConfig(
                f"--random must be >= 0, got {self.n_random}", "random", self.n_random
            )
        if self.ranges and self.n_random == 0:
            raise InvalidConfig(
                "--range needs --random N (how many samples to draw)", "random", self.n_random
            )
        if self.n_random and not self.ranges:
            raise InvalidConfig("--random needs at least one --range KEY=LO:HI", "range", None)
        overlap = set(self.grid) & set(self.ranges)
        if overlap:
            raise InvalidConfig(
                f"key {sorted(overlap)[0]!r} is both a --grid and a --range key", "range", None
            )
        grid_pts: list[dict[str, Any]] = [
            dict(zip(self.grid, combo, strict=True))
            for combo in itertools.product(*self.grid.values())
        ]
        rand_pts: list[dict[str, Any]] = [{}]
        if self.n_random:
            from scipy.stats import qmc

            keys = list(self.ranges)
            sample = qmc.LatinHypercube(d=len(keys), seed=self.seed).random(self.n_random)
            lo = np.array([self.ranges[k][0] for k in keys])
            hi = np.array([self.ranges[k][1] for k in keys])
            vals = qmc.scale(sample, lo, hi)
            rand_pts = [
                {k: float(f"{v:.12g}") for k, v in zip(keys, row, strict=True)} for row in vals
            ]
        strat = [{"strategy.name": s} for s in self.strategies] or [{}]
        return [{**s, **g, **r} for s in strat for g in grid_pts for r in rand_pts]


def _toml_value(value: Any) -> str:
    import tomli_w

    return tomli_w.dumps({"v": value}).split("=", 1)[1].strip()


def point_config(base: Mapping[str, Any], point: Mapping[str, Any]) -> dict[str, Any]:
    """The model-file dict of one point: the strategy swapped first, then the overrides."""
    from flexarm.config import apply_overrides
    from flexarm.strategies import applicable_params, swap

    d = json.loads(json.dumps(base))
    name = point.get("strategy.name")
    if name is not None:
        d["strategy"] = swap(d.get("strategy", {}), str(name))
    # a swept strategy parameter applies to the crossed strategies that take it
    own = {k[9:]: v for k, v in point.items() if k.startswith("strategy.") and k[9:] != "name"}
    kept = applicable_params(str(d.get("strategy", {}).get("name", "pseudoinverse")), own)
    overrides = [
        f"{k}={_toml_value(v)}"
        for k, v in point.items()
        if k != "strategy.name" and (not k.startswith("strategy.") or k[9:] in kept)
    ]
    return apply_overrides(d, overrides)


def check_keys(spec: SweepSpec, base: Mapping[str, Any]) -> None:
    """Raise InvalidConfig for a swept strategy parameter that no swept strategy takes."""
    from flexarm.strategies import applicable_params

    names = list(spec.strategies) or [str(base.get("strategy", {}).get("name", "pseudoinverse"))]
    for key in [*spec.grid, *spec.ranges]:
        if not key.startswith("strategy.") or key == "strategy.name":
            continue
        param = key[9:]
        if not any(param in applicable_params(n, {param: 0}) for n in names):
            from flexarm.strategies.base import strategy_class

            for n in names:
                strategy_class(n, {param: 0})  # names the strategy and the valid parameters


#: The file in a sweep's directory that records what it sweeps (``--resume`` checks it).
SPEC_FILE = "sweep-spec.json"


def _identity(base: Mapping[str, Any], spec: SweepSpec) -> dict[str, Any]:
    """What makes a sweep the same sweep: its base model file and its points' description."""
    return json.loads(
        json.dumps(
            {
                "base": run_key(base),
                "grid": dict(spec.grid),
                "ranges": {k: list(v) for k, v in spec.ranges.items()},
                "n_random": spec.n_random,
                "seed": spec.seed,
                "strategies": list(spec.strategies),
            },
            default=str,
        )
    )


def _check_same_sweep(out: Path, identity: Mapping[str, Any], resume: bool) -> None:
    """Refuse ``--resume`` of a directory that holds another sweep (it merged the two)."""
    path = out / SPEC_FILE
    if not (resume and path.exists()):
        return
    try:
        old = json.loads(path.read_text())
    except (OSError, ValueError):
        return
    changed = [k for k in identity if old.get(k) != identity[k]]
    if changed:
        what = ", ".join("the base model file" if k == "base" else k for k in changed)
        raise InvalidConfig(
            f"--resume: {str(out)!r} holds another sweep (its {what} differ); use the same "
            "options to continue it, or another --out",
            "out",
            str(out),
        )


def _mixed_keys(points: Sequence[Mapping[str, Any]]) -> set[str]:
    """The swept keys whose values are numbers at some points and not at others."""
    kinds: dict[str, set[bool]] = {}
    for p in points:
        for k, v in p.items():
            kinds.setdefault(k, set()).add(isinstance(v, int | float) and not isinstance(v, bool))
    return {k for k, s in kinds.items() if len(s) > 1}


def _as_text(point: Mapping[str, Any], keys: set[str]) -> dict[str, Any]:
    """The point with the values of ``keys`` as their TOML text (one type per table column)."""
    return {
        k: (_toml_value(v) if k in keys and not isinstance(v, str) else v) for k, v in point.items()
    }


def check_point(d: Mapping[str, Any]) -> None:
    """Raise InvalidConfig if a point's model file is invalid (checked before any run).

    The file is read as a run reads it (every key, value and unit checked) and its strategy's
    name and parameter names checked, so a misspelt ``--grid`` key or ``--strategies`` name is
    an input error up front; a strategy parameter out of range fails its run (a row
    ``failed``), as a sweep over a range may reach one on purpose.
    """
    from flexarm.config import from_dict
    from flexarm.strategies.base import strategy_class

    cfg = from_dict(dict(d))
    strategy_class(cfg.strategy.name, cfg.strategy.params)


def run_key(d: Mapping[str, Any], point: Mapping[str, Any] | None = None) -> str:
    """A hash of a run's full configuration and its point (the key ``--resume`` matches by).

    The point is part of the key: two points that give the same configuration (a swept
    parameter that a crossed strategy does not take) are two rows.
    """
    text = json.dumps([d, point or {}], sort_keys=True, separators=(",", ":"), default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:20]


# --------------------------------------------------------------------------------------------
# one run -> one row
# --------------------------------------------------------------------------------------------
def row_from_result(
    index: int, key: str, result: Any, point: Mapping[str, Any], wall: float = math.nan
) -> dict[str, Any]:
    """The table row of a finished run (what :func:`run_point` records)."""
    from flexarm.studies.common import row_of

    metrics = row_of(result, math.nan)
    row: dict[str, Any] = {"index": index, "run_id": key, **_columns(point)}
    row["strategy"] = str(result.attrs.get("strategy", ""))
    row["status"] = result.status
    row["stop_time_s"] = float(result.attrs.get("stop_time", math.nan))
    row["stop_reason"] = str(result.attrs.get("stop_reason", ""))
    row["error"] = ""
    for m in METRICS:
        row[m] = float(metrics[m])
    row["wall_s"] = wall
    row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    return row


def run_point(
    index: int,
    key: str,
    d: Mapping[str, Any],
    point: Mapping[str, Any],
    series_dir: str = "",
    progress: Callable[[float], None] | None = None,
    outputs: Sequence[str] = OUTPUTS,
    label: str = "",
) -> dict[str, Any]:
    """Run one point and return its row; an error becomes a row with status ``failed``.

    Args:
        index: the point's number.
        key: its run key (:func:`run_key`).
        d: its model-file dict.
        point: its swept values.
        series_dir: where to write its time series (empty: nowhere).
        progress: called with the run's completed fraction.
        outputs: the derived output groups the metrics are computed from.
        label: the run's case label.
    """
    import warnings

    from flexarm.exceptions import FlexarmWarning

    t0 = time.perf_counter()
    try:
        from flexarm.config import from_dict
        from flexarm.runner import run_config

        cfg = from_dict(d)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)
            res = run_config(cfg, progress=progress, case_label=label, outputs=outputs)
            row = row_from_result(index, key, res, point)
        if series_dir:
            res.to_netcdf(Path(series_dir) / f"{key}.nc")
    except Exception as error:  # noqa: BLE001 - any failure of one run is its row, not the sweep's
        row = {"index": index, "run_id": key, **_columns(point)}
        row.update(
            strategy=str(d.get("strategy", {}).get("name", "")),
            status="failed",
            stop_time_s=math.nan,
            stop_reason="",
            error=f"{type(error).__name__}: {error}".splitlines()[0][:500],
        )
        for m in METRICS:
            row[m] = math.nan
        row["worker"] = f"{os.uname().nodename}:{os.getpid()}"
    row["wall_s"] = time.perf_counter() - t0
    return row


def run_chunk(
    items: Sequence[tuple[int, str, Mapping[str, Any], Mapping[str, Any]]], series_dir: str = ""
) -> list[dict[str, Any]]:
    """Rows of several points: one task, run in this process.

    The points go through the batch path together (:func:`flexarm.runner.run_batch`: each
    arm built once, the runs stepped in the compiled loop one after the other); if any of them
    cannot be set up (an invalid value), each point is run on its own so that only that one
    is recorded as failed.
    """
    import warnings

    from flexarm.config import from_dict
    from flexarm.exceptions import FlexarmWarning
    from flexarm.runner import run_batch

    t0 = time.perf_counter()
    try:
        configs = [from_dict(d) for _, _, d, _ in items]
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)
            results = run_batch(configs, outputs=OUTPUTS, threads=1)
            rows = [
                row_from_result(i, k, r, p) for (i, k, _, p), r in zip(items, results, strict=True)
            ]
    except Exception:  # noqa: BLE001 - run each point alone: only the failing one is recorded
        return [run_point(i, k, d, p, series_dir) for i, k, d, p in items]
    wall = (time.perf_counter() - t0) / max(1, len(items))
    for row, r in zip(rows, results, strict=True):
        row["wall_s"] = wall  # the task's time, shared evenly by its runs
        if series_dir:
            r.to_netcdf(Path(series_dir) / f"{row['run_id']}.nc")
    return rows


def _columns(point: Mapping[str, Any]) -> dict[str, Any]:
    """A point's values as table columns (lists as their TOML text, so a column has one type)."""
    out: dict[str, Any] = {}
    for k, v in point.items():
        if k == "strategy.name":
            continue
        if isinstance(v, bool) or not isinstance(v, int | float):
            v = v if isinstance(v, str) else _toml_value(v)
        else:
            v = float(v)
        out[k] = v
    return out


# --------------------------------------------------------------------------------------------
# the table on disk
# --------------------------------------------------------------------------------------------
def _parts_dir(out: Path) -> Path:
    return out / "parts"


def read_parts(out: Path) -> pd.DataFrame:
    """Every row written so far (an empty frame if none).

    A part that cannot be read (truncated or empty: a crash or a full disk while it was
    written) is renamed ``*.unreadable`` with a warning, so that ``--resume`` runs its points
    again instead of failing.
    """
    import warnings

    from flexarm.exceptions import FlexarmWarning

    frames = []
    for part in sorted(_parts_dir(out).glob("part-*.parquet")):
        try:
            frames.append(pd.read_parquet(part))
        except Exception as error:  # noqa: BLE001 - pyarrow raises several kinds
            bad = part.with_suffix(".unreadable")
            part.rename(bad)
            warnings.warn(
                f"sweep part {part.name} cannot be read ({type(error).__name__}); renamed "
                f"{bad.name}: its points run again",
                FlexarmWarning,
                stacklevel=2,
            )
    return pd.concat(frames, ignore_index=True) if frames else pd.DataFrame()


def _write_part(out: Path, rows: list[dict[str, Any]]) -> Path:
    pdir = _parts_dir(out)
    pdir.mkdir(parents=True, exist_ok=True)
    stamp = f"{time.time_ns():x}-{os.getpid()}"
    path = pdir / f"part-{stamp}.parquet"
    with atomic_path(path) as tmp:
        pd.DataFrame(rows).to_parquet(tmp, index=False)
        with open(tmp, "rb") as fh:  # on disk before the rename: a crash keeps whole parts
            os.fsync(fh.fileno())
    return path


def _write_table(out: Path, df: pd.DataFrame, csv: bool) -> list[Path]:
    files = []
    with atomic_path(out / "sweep.parquet") as tmp:
        df.to_parquet(tmp, index=False)
    files.append(out / "sweep.parquet")
    if csv:
        with atomic_path(out / "sweep.csv") as tmp:
            df.to_csv(tmp, index=False)
        files.append(out / "sweep.csv")
    return files


def load_table(path: str | os.PathLike[str]) -> pd.DataFrame:
    """A sweep's table from ``sweep.parquet``, ``sweep.csv`` or its output directory."""
    p = Path(path)
    if p.is_dir():
        p = p / "sweep.parquet" if (p / "sweep.parquet").exists() else p / "sweep.csv"
    if not p.exists():
        raise InvalidConfig(f"sweep table {str(p)!r} does not exist", "table", str(p))
    if p.suffix == ".csv":
        return pd.read_csv(p)
    return pd.read_parquet(p)


# --------------------------------------------------------------------------------------------
# executors
# --------------------------------------------------------------------------------------------
Task = list[tuple[int, str, dict[str, Any], dict[str, Any]]]
RunChunk = Callable[[Task, str], list[dict[str, Any]]]


class _Serial:
    """Runs the tasks in this process."""

    name = "serial"

    def __init__(self, fn: RunChunk) -> None:
        self.fn = fn

    def run(self, tasks: list[Task], series: str) -> Iterator[list[dict[str, Any]]]:
        for task in tasks:
            try:
                rows = self.fn(task, series)
            except Exception as error:  # noqa: BLE001 - the task's runs are recorded as failed
                rows = [_lost_row(item, f"{type(error).__name__}: {error}") for item in task]
            yield rows

    def close(self) -> None:
        pass


def _exit_with_parent(parent: int, every: float = 0.5) -> None:
    """In a worker: exit as soon as the sweep's process is gone (killed with -9, say).

    A daemon thread watches the parent's pid; an orphaned worker (its parent changed) exits at
    once, and the pool's resource tracker with the last of them.
    """
    import threading

    def watch() -> None:
        while os.getppid() == parent:
            time.sleep(every)
        os._exit(1)

    threading.Thread(target=watch, name="flexarm-parent-watch", daemon=True).start()


class _Processes:
    """Local worker processes (spawned); a task lost with a dying worker is retried once."""

    name = "processes"

    def __init__(self, fn: RunChunk, workers: int) -> None:
        self.fn = fn
        self.workers = workers
        self.pool: Any = None

    def _pool(self, workers: int) -> Any:
        import multiprocessing as mp
        from concurrent.futures import ProcessPoolExecutor

        return ProcessPoolExecutor(
            max_workers=workers,
            mp_context=mp.get_context("spawn"),
            initializer=_exit_with_parent,
            initargs=(os.getpid(),),
        )

    def run(self, tasks: list[Task], series: str) -> Iterator[list[dict[str, Any]]]:
        from concurrent.futures import FIRST_COMPLETED, wait
        from concurrent.futures.process import BrokenProcessPool

        self.pool = self._pool(self.workers)
        pending = {self.pool.submit(self.fn, t, series): t for t in tasks}
        lost: list[Task] = []
        while pending:
            done, _ = wait(pending, return_when=FIRST_COMPLETED)
            for fut in done:
                task = pending.pop(fut)
                try:
                    rows = fut.result()
                except BrokenProcessPool:
                    lost.append(task)
                    continue
                except Exception as error:  # noqa: BLE001 - e.g. a task that cannot be pickled
                    rows = [_lost_row(item, f"{type(error).__name__}: {error}") for item in task]
                yield rows
            if lost and any(isinstance(f.exception(), BrokenProcessPool) for f in done if f.done()):
                # the pool is broken: every pending task is lost with it
                for fut, task in list(pending.items()):
                    lost.append(task)
                    pending.pop(fut)
        self.pool.shutdown(cancel_futures=True)
        # retry the lost tasks once, point by point in a single worker, so that a second loss
        # is attributed to the point that caused it
        for task in lost:
            for item in task:
                pool = self._pool(1)
                try:
                    yield pool.submit(self.fn, [item], series).result()
                except BrokenProcessPool:
                    yield [_lost_row(item)]
                finally:
                    pool.shutdown(cancel_futures=True)

    def close(self) -> None:
        if self.pool is not None:
            self.pool.shutdown(wait=False, cancel_futures=True)


class _Dask:
    """A ``dask.distributed`` cluster: an existing scheduler or a LocalCluster."""

    name = "dask"

    def __init__(self, fn: RunChunk, address: str, workers: int) -> None:
        try:
            import dask
            from dask.distributed import Client, LocalCluster
        except ImportError as error:  # pragma: no cover - dask is a dependency
            raise InvalidConfig(
                f"--scheduler needs dask.distributed ({error}); pip install 'dask[distributed]'",
                "scheduler",
                address,
            ) from None
        self.fn = fn
        self.cluster = None
        # a worker that dies is retried once (on another worker), then its task fails
        dask.config.set({"distributed.scheduler.allowed-failures": 1})
        if address == "local":
            self.cluster = LocalCluster(
                n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None
            )
            self.client = Client(self.cluster)
        else:
            try:
                self.client = Client(address, timeout=10)
            except (OSError, TimeoutError, ValueError) as error:
                raise InvalidConfig(
                    f"--scheduler {address!r}: cannot connect ({error}); start one with "
                    "`dask scheduler` and `dask worker ADDRESS` (docs/sweeps.md)",
                    "scheduler",
                    address,
                ) from None

    def run(self, tasks: list[Task], series: str) -> Iterator[list[dict[str, Any]]]:
        from dask.distributed import as_completed

        futures = {self.client.submit(self.fn, t, series, pure=False): t for t in tasks}
        for fut in as_completed(list(futures)):
            task = futures[fut]
            try:
                yield fut.result()
            except Exception:  # KilledWorker and the like: the worker died twice
                yield [_lost_row(item) for item in task]

    def close(self) -> None:
        self.client.close()
        if self.cluster is not None:
            self.cluster.close()


def _lost_row(
    item: tuple[int, str, Mapping[str, Any], Mapping[str, Any]],
    error: str = "worker died twice while running this point",
) -> dict[str, Any]:
    index, key, d, point = item
    row: dict[str, Any] = {
        "index": index,
        "run_id": key,
        **_columns(point),
        "strategy": str(d.get("strategy", {}).get("name", "")),
        "status": "failed",
        "stop_time_s": math.nan,
        "stop_reason": "",
        "error": error[:500],
    }
    row.update({m: math.nan for m in METRICS})
    row.update(wall_s=math.nan, worker="")
    return row


# --------------------------------------------------------------------------------------------
# the sweep
# --------------------------------------------------------------------------------------------
@dataclass
class SweepOutput:
    """What :func:`sweep` did.

    Attributes:
        table: every row (this run's and those resumed), ordered by point index.
        files: the table files written.
        n_points: points of the sweep.
        n_run: runs made by this call.
        n_skipped: runs skipped because their rows were already written (``resume``).
        interrupted: True if the sweep was stopped (Ctrl-C / SIGTERM) before the end.
        executor: ``serial``, ``processes`` or ``dask``.
        wall_s: wall time of the call [s].
    """

    table: pd.DataFrame
    files: list[Path]
    n_points: int
    n_run: int
    n_skipped: int
    interrupted: bool
    executor: str
    wall_s: float


class Progress:
    """What the sweep reports as it goes (done, failed, running, total).

    ``running`` counts the runs in flight: the tasks the workers hold (a task is ``chunk``
    runs), or one in this process.
    """

    def __init__(self, total: int) -> None:
        self.total = total
        self.done = 0
        self.failed = 0
        self.running = 0

    def update(self, rows: list[dict[str, Any]]) -> None:  # noqa: D102
        self.done += len(rows)
        self.failed += sum(1 for r in rows if r["status"] == "failed")


@contextmanager
def _sigterm_as_interrupt() -> Iterator[None]:
    """SIGTERM stops the sweep like Ctrl-C (what is finished is kept)."""
    try:
        old = signal.signal(signal.SIGTERM, signal.default_int_handler)
    except ValueError:  # not the main thread
        yield
        return
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, old)


def sweep(
    config: str | os.PathLike[str] | Any,
    spec: SweepSpec,
    out_dir: str | os.PathLike[str],
    workers: int | None = None,
    scheduler: str | None = None,
    resume: bool = False,
    keep_series: bool = False,
    csv: bool = False,
    progress: Callable[[Progress], None] | None = None,
    run_chunk_fn: RunChunk | None = None,
    chunk: int = CHUNK,
) -> SweepOutput:
    """Run a sweep; write its table (and series on request) into ``out_dir``.

    Args:
        config: the base model file (path) or a :class:`~flexarm.spec.Config`.
        spec: the points.
        out_dir: output directory (``parts/``, ``sweep.parquet``, ``series/``).
        workers: worker processes (default: the number of cores; 1: in this process).
        scheduler: ``None`` (local processes), ``"local"`` (a dask LocalCluster of
            ``workers`` workers) or a dask scheduler address ``tcp://HOST:PORT``.
        resume: keep the rows already in ``out_dir/parts`` and skip their runs; without it
            an existing table in ``out_dir`` is an error (so nothing is overwritten by
            accident).
        keep_series: also write each run's full time series as ``series/<run_id>.nc``.
        csv: also write ``sweep.csv``.
        progress: called with a :class:`Progress` after every finished task.
        run_chunk_fn: what runs a task (default :func:`run_chunk`; tests inject failures).
        chunk: runs per task.

    Returns:
        A :class:`SweepOutput`; an interrupted sweep returns what it finished.
    """
    from flexarm.config import load, to_dict
    from flexarm.spec import Config

    t0 = time.perf_counter()
    cfg = config if isinstance(config, Config) else load(config)
    base = to_dict(cfg)
    out = Path(out_dir)
    if out.exists() and not out.is_dir():
        raise InvalidConfig(f"--out {str(out)!r} exists and is not a directory", "out", str(out))
    existing = read_parts(out) if out.is_dir() else pd.DataFrame()
    if len(existing) and not resume:
        raise InvalidConfig(
            f"--out {str(out)!r} already holds a sweep ({len(existing)} rows); use --resume to "
            "continue it or another --out",
            "out",
            str(out),
        )
    if workers is not None and workers < 1:
        raise InvalidConfig(f"--workers must be >= 1, got {workers}", "workers", workers)
    check_keys(spec, base)
    points = spec.points()
    text = _mixed_keys(points)
    items: list[tuple[int, str, dict[str, Any], dict[str, Any]]] = []
    for i, p in enumerate(points):
        try:
            d = point_config(base, p)
            check_point(d)
        except InvalidConfig as error:
            raise InvalidConfig(f"sweep point {i} {p}: {error}", error.field, error.value) from None
        items.append((i, run_key(d, p), d, _as_text(p, text)))
    identity = _identity(base, spec)
    if out.is_dir():
        _check_same_sweep(out, identity, resume)
    done_ids = set(existing["run_id"]) if len(existing) else set()
    todo = [it for it in items if it[1] not in done_ids]
    out.mkdir(parents=True, exist_ok=True)
    if not (out / SPEC_FILE).exists():
        atomic_write_text(out / SPEC_FILE, json.dumps(identity, indent=1, default=str) + "\n")
    series = ""
    if keep_series:
        (out / "series").mkdir(exist_ok=True)
        series = str(out / "series")
    n_cpu = os.cpu_count() or 1
    workers = max(1, workers if workers is not None else n_cpu)
    fn = run_chunk_fn or run_chunk
    if todo:
        from flexarm._cache import prefer_compiled

        prefer_compiled()  # the workers compile (or load) the kernels: a sweep is many runs
    executor: Any
    if scheduler:
        executor = _Dask(fn, scheduler, workers)
    elif workers == 1:
        executor = _Serial(fn)
    else:
        executor = _Processes(fn, workers)
    tasks = [todo[k : k + chunk] for k in range(0, len(todo), chunk)]
    prog = Progress(len(todo))
    buffer: list[dict[str, Any]] = []
    new_rows: list[dict[str, Any]] = []
    interrupted = False
    try:
        with _sigterm_as_interrupt():
            try:
                for rows in executor.run(tasks, series):
                    buffer += rows
                    new_rows += rows
                    prog.update(rows)
                    # in flight: a task per worker (one run at a time in this process)
                    slots = 1 if executor.name == "serial" else workers * chunk
                    prog.running = min(slots, prog.total - prog.done)
                    if len(buffer) >= PART_ROWS:
                        _write_part(out, buffer)
                        buffer = []
                    if progress is not None:
                        progress(prog)
            except KeyboardInterrupt:
                interrupted = True
    finally:
        if buffer:
            _write_part(out, buffer)
        executor.close()
    table = read_parts(out)
    if len(table):
        table = table.drop_duplicates("run_id", keep="first").sort_values("index")
        table = table.reset_index(drop=True)
    files = [] if interrupted else _write_table(out, table, csv)
    return SweepOutput(
        table,
        files,
        len(items),
        len(new_rows),
        len(items) - len(todo),
        interrupted,
        executor.name,
        time.perf_counter() - t0,
    )


# --------------------------------------------------------------------------------------------
# sweep-report
# --------------------------------------------------------------------------------------------
#: Columns of a sweep table that are not swept keys.
FIXED_COLUMNS: tuple[str, ...] = (
    "index",
    "run_id",
    "strategy",
    "status",
    "stop_time_s",
    "stop_reason",
    "error",
    *METRICS,
    "wall_s",
    "worker",
)


def swept_keys(df: pd.DataFrame) -> list[str]:
    """The swept keys of a sweep table (its columns that are not fixed)."""
    return [c for c in df.columns if c not in FIXED_COLUMNS]


@dataclass
class SweepReport:
    """What :func:`report_sweep` wrote: the summary text (Markdown) and the files."""

    summary: str
    files: list[Path]


def _check_key(df: pd.DataFrame, key: str | None, what: str) -> None:
    if key is not None and key not in swept_keys(df):
        valid = ", ".join(swept_keys(df)) or "(none: the sweep only crossed strategies)"
        raise InvalidConfig(
            f"--{what} {key!r} is not a swept key of this table; valid: {valid}", what, key
        )


def summary_table(df: pd.DataFrame, metric: str) -> str:
    """Per strategy: runs by status and the metric over the completed runs (min/median/max)."""
    lines = [
        f"| strategy | runs | completed | diverged | limit exceeded | failed | {metric} min | "
        f"median | max | best point |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    keys = swept_keys(df)
    for name, g in df.groupby("strategy", sort=False):
        ok = g[g["status"] == "completed"]
        vals = pd.to_numeric(ok[metric], errors="coerce").dropna()
        counts = g["status"].value_counts()
        if len(vals):
            best = ok.loc[vals.idxmin()]
            where = ", ".join(f"{k} = {best[k]}" for k in keys) or "-"
            stats = [f"{vals.min():.4g}", f"{vals.median():.4g}", f"{vals.max():.4g}", where]
        else:
            stats = ["n/a", "n/a", "n/a", "-"]
        lines.append(
            f"| `{name}` | {len(g)} | {counts.get('completed', 0)} | {counts.get('diverged', 0)} "
            f"| {counts.get('limit exceeded', 0)} | {counts.get('failed', 0)} | "
            + " | ".join(stats)
            + " |"
        )
    return "\n".join(lines)


def report_sweep(
    df: pd.DataFrame,
    out_dir: str | os.PathLike[str],
    x: str | None = None,
    y: str | None = None,
    metric: str = "residual_mm",
) -> SweepReport:
    """A figure of ``metric`` over one swept key (lines per strategy) or two (heat maps).

    Runs that did not complete are marked (crosses on the lines, hatched cells in the heat
    maps) and never drawn as values: their metrics cover the run up to its stop.

    Raises:
        InvalidConfig: ``x``, ``y`` or ``metric`` is not a column of the table.
    """
    from flexarm.plotting import plot_sweep, save_figure

    if len(df) == 0:
        raise InvalidConfig("the sweep table has no rows", "table", None)
    if metric not in df.columns:
        raise InvalidConfig(
            f"--metric {metric!r} is not a column; valid: {', '.join(METRICS)}", "metric", metric
        )
    keys = swept_keys(df)
    x = x or (keys[0] if keys else None)
    _check_key(df, x, "x")
    _check_key(df, y, "y")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    files = []
    if x is not None:
        name = f"sweep_{metric}_{x}" + (f"_{y}" if y else "") + ".png"
        files.append(save_figure(plot_sweep(df, x, metric, y=y), out / name.replace("/", "_")))
    summary = summary_table(df, metric)
    text = "\n".join(
        [
            "# flexarm sweep",
            "",
            f"{len(df)} runs; swept: {', '.join(keys) or 'strategies only'}; metric `{metric}` "
            "over the completed runs (a run that stopped early is not ranked).",
            "",
            summary,
            "",
            *[f"![{metric}]({p.name})" for p in files],
            "",
        ]
    )
    files.append(atomic_write_text(out / "sweep_report.md", text))
    return SweepReport(summary, files)


__all__ = [
    "METRICS",
    "report_sweep",
    "SweepOutput",
    "SweepSpec",
    "load_table",
    "parse_grid",
    "parse_ranges",
    "point_config",
    "run_key",
    "run_point",
    "sweep",
]
