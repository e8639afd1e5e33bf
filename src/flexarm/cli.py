"""The ``flexarm`` command line (typer + rich).

    flexarm modes CONFIG [--json]            natural frequencies
    flexarm run CONFIG [--strategy NAME] [--set key=value ...] [--out DIR]
    flexarm reproduce [--out DIR]            the paper's example, figures and report
    flexarm strategies                       the registered strategies and their parameters
    flexarm map CONFIG [--out DIR]           the self-motion map of the initial tip
    flexarm compare CONFIG [--strategies a,b] [--out DIR]   strategies side by side
    flexarm plot RESULT.nc... [--format png,pdf] [--dpi N]  figures of saved runs
    flexarm linearize CONFIG [--at q=...]                   the state-space model (A, B, C, D)
    flexarm report RESULT.nc... [--out DIR]                 a report of saved runs
    flexarm sweep CONFIG --grid KEY=V1,V2 [--scheduler ADDR] [--resume]   many runs, one table
    flexarm sweep-report TABLE [--x KEY --y KEY --metric M]    figures of a sweep
    flexarm optimal CONFIG [--rest] [--pareto]              the best self-motion over the motion
    flexarm replay RESULT [--closed-loop] [--out DIR]       the run's torques on the full plant
    flexarm export-trajectory RESULT [--rate HZ] [--format csv|yaml|mcap]   to a controller
    flexarm import-urdf ROBOT.urdf [--flexible LINK[:modes]] [--out arm.toml]  URDF in
    flexarm --version                        the version

Errors in the input are printed as one clear message (exit code 2), never a traceback.

Only typer and rich are imported at start-up, so that ``flexarm --help`` is quick; numpy and the
flexarm modules that need numpy, scipy, xarray or numba are imported inside the commands.
"""

from __future__ import annotations

import contextlib
import json
import math
import sys
import warnings
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Annotated, Any

import typer
from rich.console import Console
from rich.markup import escape
from rich.table import Table

from flexarm.exceptions import FlexarmError, FlexarmWarning

app = typer.Typer(
    add_completion=False,
    no_args_is_help=True,
    # plain help: flags shown as flags (--json, not --json <bool>), units in brackets kept
    rich_markup_mode=None,
    help="flexarm: flexible redundant manipulators (model, resolve, simulate, report).",
)
# emoji=False: a message naming "link3:x" or a file "run:smile:.nc" is printed as given
console = Console(emoji=False)
err_console = Console(stderr=True, emoji=False)


def main() -> None:
    """Console-script entry point.

    SIGTERM is handled like Ctrl-C: the Python-level unwinding runs, so every atomic write in
    progress removes its temporary file, and the command ends with one "interrupted" line and
    exit code 130 (:func:`_friendly_errors`; sweeps keep their finished rows).  An interrupt
    that Python swallows (raised inside a finalizer, numba's compiler runs many) is not
    printed but raised again at the next file write (:func:`flexarm._io.lost_interrupt`).
    """
    _install_interrupt_hooks()
    app()


def _install_interrupt_hooks() -> None:
    """SIGTERM as Ctrl-C, and a swallowed interrupt recorded, not printed (:func:`main`)."""
    import signal
    import sys

    from flexarm import _io

    with contextlib.suppress(ValueError):  # not the main thread (embedded use)
        signal.signal(signal.SIGTERM, signal.default_int_handler)
    default_hook = sys.unraisablehook

    def unraisable(info: Any) -> None:
        if isinstance(info.exc_value, KeyboardInterrupt):
            _io.lost_interrupt()  # raised again at the next file write
            return
        default_hook(info)

    sys.unraisablehook = unraisable


def _print_version(value: bool) -> None:
    if value:
        from flexarm._version import __version__

        typer.echo(f"flexarm {__version__}")
        raise typer.Exit()


@app.callback()
def _root(
    version: Annotated[
        bool,
        typer.Option(
            "--version",
            callback=_print_version,
            is_eager=True,
            help="Show the version and exit.",
        ),
    ] = False,
) -> None:
    """flexarm: flexible redundant manipulators (model, resolve, simulate, report)."""


@contextmanager
def _friendly_errors() -> Iterator[None]:
    try:
        yield
    except FlexarmError as exc:
        # escape: messages hold brackets (links[0], [mm]) that rich would read as markup;
        # soft_wrap: one line, whatever the terminal width
        err_console.print(f"[bold red]error:[/] {escape(str(exc))}", soft_wrap=True)
        raise typer.Exit(code=2) from None
    except KeyboardInterrupt:
        # Ctrl-C or SIGTERM (main): the atomic writes in progress have removed their files
        err_console.print("[yellow]interrupted[/]: no partial file left", soft_wrap=True)
        raise typer.Exit(code=130) from None
    except MemoryError:
        err_console.print(
            "[bold red]error:[/] out of memory (a larger simulation.dt, a shorter t_end, or "
            "--format nc instead of csv); no partial file left",
            soft_wrap=True,
        )
        raise typer.Exit(code=1) from None
    except OSError as exc:
        import errno

        if exc.errno not in (errno.ENOSPC, errno.EDQUOT, errno.EROFS, errno.EFBIG):
            raise
        where = f" {exc.filename}" if exc.filename else ""
        err_console.print(
            f"[bold red]error:[/] cannot write{escape(where)}: {escape(exc.strerror or str(exc))}"
            " (no partial file left: each file is written whole or not at all)",
            soft_wrap=True,
        )
        raise typer.Exit(code=1) from None


@contextmanager
def out_lock(out: Path) -> Iterator[None]:
    """Hold ``out``'s lock file while a command writes its set of files there.

    Each file is written atomically; the lock makes the set consistent too: two runs into one
    ``--out`` write one after the other, so the .nc, .csv, .json and figures of a stem are
    those of one run (without it, 1 in 25 concurrent pairs mixed them).
    """
    out.mkdir(parents=True, exist_ok=True)
    try:
        import fcntl
    except ImportError:  # not POSIX: the files stay atomic one by one
        yield
        return
    with open(out / ".flexarm.lock", "a") as fh:
        fcntl.flock(fh.fileno(), fcntl.LOCK_EX)
        try:
            yield
        finally:
            fcntl.flock(fh.fileno(), fcntl.LOCK_UN)


def _check_out(out: Path, option: str = "--out") -> None:
    """Fail (exit 2) before any work if ``out`` cannot become an output directory.

    It must not be an existing file, nor lie under /proc, /sys or /dev, and its nearest
    existing ancestor must be a writable directory.  Nothing is created here.
    """
    import os

    from flexarm.exceptions import InvalidConfig

    path = Path(os.path.abspath(out))
    for system in ("/proc", "/sys", "/dev"):
        if path == Path(system) or Path(system) in path.parents:
            raise InvalidConfig(
                f"{option} {str(out)!r} is under {system}, not a place for results",
                option,
                str(out),
            )
    if path.exists() and not path.is_dir():
        raise InvalidConfig(
            f"{option} {str(out)!r} exists and is not a directory", option, str(out)
        )
    parent = path
    while not parent.exists():
        parent = parent.parent
    if not parent.is_dir():
        raise InvalidConfig(
            f"{option} {str(out)!r}: {str(parent)!r} is a file, not a directory", option, str(out)
        )
    if not os.access(parent, os.W_OK | os.X_OK):
        raise InvalidConfig(
            f"{option} {str(out)!r}: {str(parent)!r} is not writable", option, str(out)
        )


def _load(
    config: Path,
    overrides: list[str] | None = None,
    strategy: str | None = None,
    unset: list[str] | None = None,
):
    from flexarm.config import apply_overrides, from_dict, load, to_dict, unset_keys

    cfg = load(config)
    if not strategy and not overrides and not unset:
        return cfg
    d = to_dict(cfg)
    if strategy:
        from flexarm.strategies import swap

        d["strategy"] = swap(d.get("strategy", {}), strategy)
    # --unset first, so that a removed key can be set anew (a whole task replaced)
    d = unset_keys(d, list(unset or []))
    return from_dict(apply_overrides(d, list(overrides or [])), source=cfg.source, text=cfg.text)


def _iteration_line(head: str, info: dict[str, Any]) -> None:
    """One optimiser iteration on stderr (``info``: the planner's progress dict)."""
    err_console.print(
        f"[dim]{escape(head)}[/] iteration {info['iteration']:>3}  objective "
        f"{info['objective']:.5g}  violation {info['violation']:.2g}  runs "
        f"{info['runs']:>5}  {info['elapsed_s']:.1f} s",
        soft_wrap=True,
        highlight=False,
    )


#: A plan's cap on the locked residual (``flexarm optimal``, ``spatial-run --strategy optimal``).
MaxResidualOption = Annotated[
    float,
    typer.Option(
        "--max-residual",
        help="a plan's cap on the locked residual vibration, a fraction of the "
        "pseudo-inverse's (inf: no cap)",
    ),
]

#: The --unset option of the commands that take a model file.
UnsetOption = Annotated[
    list[str] | None,
    typer.Option(
        "--unset",
        help="remove a key before the --set overrides, e.g. --unset task.segments "
        "--set task.kind=line --set task.goal=[1.2,0.8] --set task.duration=2",
    ),
]


#: The --set option of the commands whose source is a result or a model file (run first).
SourceSetOption = Annotated[
    list[str] | None,
    typer.Option("--set", help="override for a model file, e.g. --set simulation.dt=5e-4"),
]


def _cache_is_cold() -> bool:
    """True when kernels are compiled and none is cached yet for this source (a first run).

    The first run of a new version (or of an edited kernel module) compiles every kernel of
    its path; the command line says so before it starts.  Not cold when the kernels were
    compiled ahead of time (:mod:`flexarm._aot`).
    """
    from flexarm import _aot, _cache, _jit

    if not _jit.ENABLED:
        return False
    return not _aot.available() and not _cache.any_cached()


def _prefer_compiled() -> None:
    """A command of many runs: compiled kernels, after a running background compile."""
    from flexarm import _cache

    _cache.prefer_compiled(lambda text: err_console.print(escape(text), soft_wrap=True))


@contextmanager
def _progress(simulates: bool = True) -> Iterator[Callable[[str], Callable[[float], None]]]:
    """Progress bars on stderr; ``simulates``: the command runs the compiled kernels."""
    from rich.progress import BarColumn, Progress, TextColumn, TimeElapsedColumn

    # the bars would sit still for the minutes numba takes, or a first run would be slow for
    # no visible reason: say why (commands that only draw saved results compile nothing)
    if simulates:
        from flexarm import _cache, _jit  # importing the switch decides, under auto

        notice = _cache.take_notice()
        if notice is not None:  # uncompiled while a background process compiles
            err_console.print(escape(notice), soft_wrap=True)
        elif err_console.is_terminal and _cache_is_cold():
            err_console.print(
                "flexarm: first run of this version: compiling the simulation kernels "
                "(once: about 1.5 minutes for one run, 4 for `flexarm reproduce`, on two cores; "
                "`flexarm compile` does it ahead of "
                f"time); later runs load them in about a second from {escape(_jit.cache_dir())}",
                soft_wrap=True,
            )

    prog = Progress(
        TextColumn("{task.description:<34}"),
        BarColumn(),
        TextColumn("{task.percentage:>5.1f} %"),
        TimeElapsedColumn(),
        console=err_console,
        transient=False,
    )
    # the display starts, and each bar is added, at its first report: a run that fails before
    # it starts (bad strategy parameter, unreachable task) prints its error and nothing else
    started: list[bool] = []

    class Bar:
        """One bar: called with the completed fraction; :meth:`stopped` relabels it."""

        def __init__(self, label: str) -> None:
            self.label = label
            self.task: Any = None

        def __call__(self, frac: float) -> None:
            if self.task is None:
                if not started:
                    prog.start()
                    started.append(True)
                self.task = prog.add_task(self.label, total=1.0)
            prog.update(self.task, completed=frac)

        def stopped(self, status: str) -> None:
            """A run that ended early: the bar says so instead of a plain 100 %."""
            if self.task is not None:
                prog.update(self.task, description=f"{self.label} [{status}]")

    def factory(label: str) -> Callable[[float], None]:
        return Bar(label)

    try:
        yield factory
    finally:
        if started:
            prog.stop()


def _warn_once() -> Any:
    seen: set[str] = set()

    def show(
        message: Any, category: type, filename: str, lineno: int, file: Any = None, line: Any = None
    ) -> None:
        text = str(message)
        if text not in seen:
            seen.add(text)
            err_console.print(f"[yellow]warning:[/] {escape(text)}", soft_wrap=True)

    return show


@app.command(short_help="Natural frequencies of the links and the arm.")
def modes(
    config: Annotated[Path, typer.Argument(help="model file (TOML)")],
    json_out: Annotated[bool, typer.Option("--json", help="print JSON for scripts")] = False,
    set_: Annotated[list[str] | None, typer.Option("--set", help="override key=value")] = None,
) -> None:
    """Natural frequencies of the links and of the whole arm.

    Each flexible link clamped at its base, and the whole arm linearised at its initial
    configuration with its joints locked.
    """
    with _friendly_errors():
        import numpy as np

        from flexarm.modal import locked_joint_frequencies
        from flexarm.model import build

        cfg = _load(config, set_)
        b = build(cfg.arm)
        links: list[dict[str, Any]] = []
        for i, ms in enumerate(b.modesets):
            if ms is None:
                continue
            link = cfg.arm.links[i]
            links.append(
                {
                    "link": i + 1,
                    "name": link.name or f"link{i + 1}",
                    "kind": ms.kind,
                    "tip_mass_kg": ms.tip_mass,
                    "tip_inertia_kg_m2": ms.tip_inertia,
                    "frequencies_hz": [float(f) for f in ms.frequency_hz],
                }
            )
        w, _ = locked_joint_frequencies(b.model, np.asarray(cfg.initial.q))
        arm = [float(x) for x in w / (2 * math.pi)]
        q_deg = [round(math.degrees(x), 10) for x in cfg.initial.q]  # 60, not 59.99999999999999
        if json_out:
            typer.echo(
                json.dumps(
                    {"arm": cfg.arm.name, "q_deg": q_deg, "links": links, "locked_joints_hz": arm},
                    indent=2,
                )
            )
            return
        t = Table(title=f"{escape(cfg.arm.name)}: clamped-link frequencies")
        t.add_column("link", overflow="fold")
        t.add_column("mode shapes", overflow="fold")
        t.add_column("tip load", overflow="fold")
        t.add_column(escape("frequencies [Hz]"), overflow="fold")
        for lk in links:
            t.add_row(
                escape(f"{lk['link']} ({lk['name']})"),
                lk["kind"],
                f"{lk['tip_mass_kg']:.4g} kg, {lk['tip_inertia_kg_m2']:.4g} kg m^2",
                ", ".join(f"{f:.4f}" for f in lk["frequencies_hz"]),
            )
        console.print(t)
        if not links:
            console.print("(no flexible links)")
        t2 = Table(
            title="whole arm, joints locked at q0 = ("
            + ", ".join(f"{x:.1f}" for x in q_deg)
            + ") deg"
        )
        t2.add_column("mode", overflow="fold")
        t2.add_column(escape("frequency [Hz]"), overflow="fold")
        t2.add_column(escape("omega [rad/s]"), overflow="fold")
        for k, f in enumerate(arm, start=1):
            t2.add_row(str(k), f"{f:.4f}", f"{2 * math.pi * f:.4f}")
        console.print(t2)


@app.command(short_help="Print a model file shipped with flexarm.")
def example(
    name: Annotated[
        str | None,
        typer.Argument(help="example to print (omit to list them): paper, five_joint, ..."),
    ] = None,
) -> None:
    """Print a model file shipped with flexarm, e.g. `flexarm example paper > paper.toml`."""
    from importlib import resources

    from flexarm.exceptions import InvalidConfig

    data = resources.files("flexarm") / "data"
    names = sorted(p.name.removesuffix(".toml") for p in data.iterdir() if p.name.endswith(".toml"))
    if name is None:
        console.print("\n".join(names), markup=False, highlight=False)
        return
    key = name.removesuffix(".toml")
    with _friendly_errors():
        if key not in names:
            raise InvalidConfig(
                f"example {name!r} is not shipped with flexarm; valid: {', '.join(names)}",
                "example",
                name,
            )
    sys.stdout.write((data / f"{key}.toml").read_text(encoding="utf-8"))


@app.command(short_help="The strategies and their parameters.")
def strategies() -> None:
    """List the registered redundancy-resolution strategies and their parameters."""
    from flexarm.strategies.base import strategy_rows

    t = Table(title="strategies")
    t.add_column("name", no_wrap=True)
    t.add_column("parameters (default)", overflow="fold")
    t.add_column("what it does", overflow="fold")
    t.add_column("loop", overflow="fold")
    for name, params, what, loop in strategy_rows():
        t.add_row(escape(name), escape(params), escape(what), loop)
    console.print(t)


def _print_summary_table(summaries: dict[str, dict[str, Any]]) -> None:
    """The headline metrics as a terminal table: a row per metric, a column per case."""
    from flexarm.report import TABLE_HEADER, format_table

    lines = format_table(summaries, paper={}).splitlines()
    rows = [[c.strip() for c in ln.strip().strip("|").split("|")] for ln in lines[2:]]
    tab = Table(title="summary", title_justify="left")
    tab.add_column("metric", overflow="fold")
    for row in rows:
        tab.add_column(escape(row[0]), overflow="fold")
    for k, name in enumerate(TABLE_HEADER[1:], start=1):
        tab.add_row(escape(name), *[escape(row[k]) for row in rows])
    console.print(tab)
    if any("†" in c for row in rows for c in row):
        from flexarm.report import STOPPED_NOTE

        console.print(STOPPED_NOTE, soft_wrap=True, markup=False)


_RESULT_FORMATS = ("nc", "csv", "mat")


def _result_formats(text: str) -> list[str]:
    """``"nc,csv,mat"`` -> the formats, checked (an input error names a wrong one)."""
    from flexarm.exceptions import InvalidConfig

    formats = [f.strip().lower() for f in text.split(",") if f.strip()]
    bad = [f for f in formats if f not in _RESULT_FORMATS]
    if bad or not formats:
        raise InvalidConfig(
            f"--format {text!r}: valid formats are {', '.join(_RESULT_FORMATS)}", "format", text
        )
    return formats


def _write_result(res: Any, out: Path, stem: str, formats: list[str]) -> list[Path]:
    """A result's files in the given formats (each written atomically)."""
    out.mkdir(parents=True, exist_ok=True)
    writers = {"nc": res.to_netcdf, "csv": res.to_csv, "mat": res.to_mat}
    return [writers[f](out / f"{stem}.{f}") for f in formats]


def _load_results(paths: list[Path]) -> dict[str, Any]:
    """Saved results by a unique label (their case label, else the file name)."""
    from flexarm.exceptions import InvalidConfig
    from flexarm.results import Result

    results: dict[str, Any] = {}
    for p in paths:
        if not p.is_file():
            raise InvalidConfig(f"result {str(p)!r} does not exist", "result", str(p))
        try:
            r = Result.load(p)
        except (OSError, ValueError, KeyError, TypeError) as error:
            raise InvalidConfig(
                f"result {str(p)!r} is not a flexarm result file ({error})", "result", str(p)
            ) from None
        label = str(r.ds.attrs.get("case_label") or p.stem)
        if label in results:
            label = f"{label} ({p.stem})"
        results[label] = r
    return results


@app.command(short_help="Simulate one run; write its result and figures.")
def run(
    config: Annotated[Path, typer.Argument(help="model + task file (TOML)")],
    strategy: Annotated[
        str | None, typer.Option(help="strategy name (see `flexarm strategies`)")
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set", help="override, e.g. --set strategy.xi_c=0.5 --set simulation.dt=5e-4"
        ),
    ] = None,
    unset: UnsetOption = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-out"),
    format_: Annotated[
        str,
        typer.Option("--format", help="result files, comma-separated: nc, csv, mat (MATLAB)"),
    ] = "nc,csv",
    figures: Annotated[bool, typer.Option(help="write figures")] = True,
    animation: Annotated[bool, typer.Option(help="write a GIF animation")] = False,
) -> None:
    """Simulate one run; write its result (NetCDF, CSV), summary (JSON) and figures."""
    with _friendly_errors():
        _check_out(out)
        formats = _result_formats(format_)
        from flexarm.metrics import save_summary, summarize
        from flexarm.runner import run_config

        cfg = _load(config, set_, strategy, unset)
        from flexarm.spec import JointMotion

        joint = isinstance(cfg.task, JointMotion)
        what = "prescribed joint motion" if joint else cfg.strategy.name
        # file names carry the run: several runs share an --out without overwriting
        stem = f"{Path(config).stem}-{'prescribed' if joint else cfg.strategy.name}"
        label = f"{Path(config).stem}: {what}"
        with warnings.catch_warnings():
            warnings.simplefilter("always", FlexarmWarning)
            warnings.showwarning = _warn_once()
            with _progress() as factory:
                bar = factory(label)
                res = run_config(cfg, progress=bar, case_label=label)
                if res.stopped:
                    getattr(bar, "stopped", lambda _: None)(res.status)
        s = summarize(res)
        with out_lock(out):  # a second run into the same --out writes its set after this one
            paths = _write_result(res, out, stem, formats)
            paths.append(save_summary(s, out / f"{stem}.json"))
            if figures:
                from flexarm.plotting import animate, save_standard_figures

                figs = save_standard_figures({label: res}, out / "figures", prefix=f"{stem}_")
                paths += list(figs.values())
                if animation:
                    paths.append(animate(res, out / "figures" / f"{stem}.gif"))
        _print_summary_table({label: s})  # a stopped run: its status row, and the warning above
        console.print(f"wrote {len(paths)} files to {escape(str(out))}/", soft_wrap=True)


@app.command(short_help="The paper's example (section 7), with a report.")
def reproduce(
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-reproduce"),
    config: Annotated[
        Path | None,
        typer.Option(help="the paper's model file (default: the copy shipped with flexarm)"),
    ] = None,
    t_end: Annotated[
        float | None, typer.Option(help="shorter horizon [s] for a quick look")
    ] = None,
    studies: Annotated[
        bool, typer.Option(help="sensitivity, MATLAB-pinv and five-joint studies")
    ] = True,
    animation: Annotated[bool, typer.Option(help="write GIF animations")] = True,
    answer: Annotated[
        bool,
        typer.Option(
            help="also the ZVD shaper and the optimal plans, on a Pareto figure (about 30 s)"
        ),
    ] = True,
) -> None:
    """Reproduce the paper's example (section 7): three cases, Figs. 2-8, animation, report.md."""
    with _friendly_errors():
        _prefer_compiled()
        _check_out(out)
        from flexarm.studies.reproduce import reproduce as _reproduce

        with _progress() as factory:
            outcome = _reproduce(
                out,
                config,
                t_end=t_end,
                studies=studies,
                animation=animation,
                progress=factory,
                answer=answer,
            )
        from flexarm.report import format_table

        console.print(
            format_table(outcome.summaries), markup=False, highlight=False, soft_wrap=True
        )
        for label, s in outcome.summaries.items():
            for w in s["run"].get("warnings", []):
                err_console.print(
                    f"[yellow]warning[/] ({escape(label)}): {escape(str(w))}", soft_wrap=True
                )
        console.print(f"report: {escape(str(outcome.report))}", soft_wrap=True)
        console.print(f"wrote {len(outcome.files)} files to {escape(str(out))}/", soft_wrap=True)


@app.command("map", short_help="Self-motion map: where the vibration task fails.")
def map_(
    config: Annotated[Path, typer.Argument(help="model file (TOML); its initial.q fixes the tip")],
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-map"),
    points: Annotated[
        int | None,
        typer.Option(help="samples along the curve (default 361) or per grid axis (default 41)"),
    ] = None,
    result: Annotated[
        Path | None, typer.Option(help="a saved run (.nc) of the same arm to overlay")
    ] = None,
    fraction: Annotated[
        float, typer.Option(help="ill-conditioned below this fraction of the median coupling")
    ] = 0.1,
    set_: Annotated[list[str] | None, typer.Option("--set", help="override key=value")] = None,
) -> None:
    """Self-motion map of the initial tip: manipulability, coupling, frequencies along it.

    The configurations reaching the tip xi(initial.q) (a curve for one redundant joint, a
    (q1, q2) grid otherwise), with manipulability, sigma_min(J), the coupling |P^T G n| of the
    self-motion to each mode and the locked-arm frequencies; where the vibration task is
    ill-conditioned; optionally a run's trajectory.  Writes map.png and map.csv.
    """
    with _friendly_errors():
        _prefer_compiled()
        _check_out(out)
        import numpy as np
        import pandas as pd

        from flexarm._io import atomic_path
        from flexarm.model import build
        from flexarm.plotting import plot_self_motion_map, save_figure
        from flexarm.results import Result
        from flexarm.studies.selfmotion import self_motion_map

        cfg = _load(config, set_)
        res = Result.load(result) if result is not None else None
        b = build(cfg.arm)
        if res is not None and int(res.ds.sizes["joint"]) != b.n_q:
            from flexarm.exceptions import InvalidConfig

            raise InvalidConfig(
                f"--result has {int(res.ds.sizes['joint'])} joints, the arm of {config} has "
                f"{b.n_q}: not a run of this arm",
                "result",
                str(result),
            )
        lim = getattr(cfg, "limits", None)  # joint limits, if the model file has any
        q_min = getattr(lim, "q_min", None)
        q_max = getattr(lim, "q_max", None)
        smap = self_motion_map(
            b,
            np.asarray(cfg.initial.q),
            points,
            fraction=fraction,
            q_min=None if q_min is None else np.asarray(q_min, dtype=float),
            q_max=None if q_max is None else np.asarray(q_max, dtype=float),
        )
        out.mkdir(parents=True, exist_ok=True)
        png = save_figure(plot_self_motion_map(smap, res), out / "map.png")
        csv = out / "map.csv"
        with atomic_path(csv) as tmp:
            pd.DataFrame(smap.columns()).to_csv(tmp, index=False)

        deg = 180.0 / math.pi

        def q_deg(q: Any) -> str:
            """Joint angles [rad] as "q1, q2, ..." in degrees, one decimal."""
            return ", ".join(f"{v * deg:.1f}" for v in q)

        ok = smap.valid
        what = (
            f"{int(ok.sum())} points along the "
            + ("closed " if smap.closed else "")
            + "self-motion curve"
            if smap.kind == "curve"
            else f"{int(ok.sum())} of {ok.size} grid points (q1, q2) reach x0"
        )
        console.print(
            f"{escape(cfg.arm.name)}: tip fixed at x0 = ({smap.x0[0]:.4f}, {smap.x0[1]:.4f}) m; "
            f"{what}",
            soft_wrap=True,
        )
        flat_q = smap.q.reshape(-1, smap.n_q)

        def smallest(values: Any) -> tuple[float, str]:
            """The smallest of a map's ``values`` (NaN passed over) and its q in degrees."""
            flat = values.reshape(-1)
            k = int(np.nanargmin(flat))
            return flat[k], q_deg(flat_q[k])

        if np.isfinite(smap.manipulability).any():
            m_min, q_at = smallest(smap.manipulability)
            console.print(
                f"min manipulability {m_min:.4g} m^2 at q = ({q_at}) deg; "
                f"min sigma_min(J) {np.nanmin(smap.sigma_min):.4g} m/rad",
                soft_wrap=True,
            )
        else:
            err_console.print(
                f"[yellow]warning:[/] no sampled point reaches x0 with --points {points}: "
                "nothing to measure (more --points samples the manifold finer)",
                soft_wrap=True,
            )
        for note in smap.notes:
            console.print(f"note: {escape(note)}", soft_wrap=True)
        c = smap.coupling_index
        if smap.coupling_defined and np.isfinite(c).any():
            c_min, qc = smallest(c)
            console.print(
                f"min coupling {c_min:.3g} kg^0.5 m at q = ({qc}) deg "
                f"(median {np.nanmedian(c):.3g}; ill-conditioned below {smap.threshold:.3g})",
                soft_wrap=True,
            )
            ill = smap.ill_conditioned
            if not ill.any():
                console.print("ill-conditioned: nowhere", soft_wrap=True)
            elif smap.kind == "curve":
                t = Table(title=f"ill-conditioned (coupling < {smap.fraction:g} x median)")
                t.add_column(escape("q1 [deg]"), overflow="fold")
                t.add_column(escape("q2 [deg]"), overflow="fold")
                t.add_column(escape("q3 [deg]"), overflow="fold")
                if smap.parameter_name == "s":
                    t.add_column(escape("s [deg]"), overflow="fold")
                for lo, hi in smap.ill_conditioned_ranges():
                    sel = (smap.parameter >= lo) & (smap.parameter <= hi)
                    qs = smap.q[sel] * deg

                    def span(a: Any) -> str:
                        return f"{a[0]:.1f} .. {a[-1]:.1f}"

                    row = [span(qs[:, j]) for j in range(3)]
                    if smap.parameter_name == "s":
                        row.append(f"{lo * deg:.1f} .. {hi * deg:.1f}")
                    t.add_row(*row)
                console.print(t)
            else:
                ranges = ", ".join(
                    f"{lo * deg:.1f} .. {hi * deg:.1f}" for lo, hi in smap.ill_conditioned_ranges()
                )
                console.print(
                    f"ill-conditioned on {int(ill.sum())} of {int(ok.sum())} grid points; "
                    f"q1 in {ranges} deg",
                    soft_wrap=True,
                )
        if res is not None:
            state = "diverged" if res.diverged else res.status
            console.print(
                f"overlaid run {escape(res.name)} ({state}, t = {res.time[0]:.3f} .. "
                f"{res.time[-1]:.3f} s)",
                soft_wrap=True,
            )
            q_run = np.asarray(res.ds["q"].values, dtype=float)
            fin = np.flatnonzero(np.all(np.isfinite(q_run), axis=1))
            if res.diverged and fin.size:
                from flexarm.studies.selfmotion import project

                q_end = q_run[fin[-1]]
                _coord, dist = project(smap, q_end[None, :])
                console.print(
                    f"the run stopped at q = ({q_deg(q_end)}) deg, {dist[0] * deg:.0f} deg "
                    "(joint space) from the map's nearest point",
                    soft_wrap=True,
                )
        console.print(
            f"wrote {escape(png.name)}, {escape(csv.name)} to {escape(str(out))}/", soft_wrap=True
        )


@app.command(short_help="Figures of saved runs, overlaid.")
def plot(
    results: Annotated[list[Path], typer.Argument(help="saved results (.nc), overlaid")],
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-plots"),
    format_: Annotated[
        str, typer.Option("--format", help="figure formats, comma-separated: png, pdf, svg")
    ] = "png",
    dpi: Annotated[int, typer.Option(help="resolution of PNG figures [dots per inch]")] = 150,
) -> None:
    """Figures of saved runs, several runs overlaid (the figures of `flexarm run`)."""
    with _friendly_errors():
        from flexarm.exceptions import InvalidConfig

        _check_out(out)
        exts = [f.strip().lower() for f in format_.split(",") if f.strip()]
        if not exts or any(e not in ("png", "pdf", "svg") for e in exts):
            raise InvalidConfig(
                f"--format {format_!r}: valid formats are png, pdf, svg", "format", format_
            )
        if not 10 <= dpi <= 1200:
            raise InvalidConfig(f"--dpi must be in [10, 1200], got {dpi}", "dpi", dpi)
        rs = _load_results(results)
        from flexarm.plotting import save_standard_figures

        paths: list[Path] = []
        with _progress(simulates=False) as factory:
            for ext in exts:
                paths += list(
                    save_standard_figures(
                        rs, out, progress=factory(f"figures ({ext})"), ext=ext, dpi=dpi
                    ).values()
                )
        console.print(f"wrote {len(paths)} figures to {escape(str(out))}/", soft_wrap=True)


@app.command(short_help="A Markdown report of saved runs.")
def report(
    results: Annotated[list[Path], typer.Argument(help="saved results (.nc) to report on")],
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-report"),
) -> None:
    """A Markdown report (metrics table, figures, diagnostics) of saved runs."""
    with _friendly_errors():
        _check_out(out)
        rs = _load_results(results)
        from flexarm.plotting import save_standard_figures
        from flexarm.report import write_report

        with _progress(simulates=False) as factory:
            figs = save_standard_figures(rs, out / "figures", progress=factory("figures"))
        path = write_report(rs, None, out, figs, paper={})
        console.print(f"report: {escape(str(path))}", soft_wrap=True)


@app.command(short_help="The linear state-space model about rest.")
def linearize(
    config: Annotated[Path, typer.Argument(help="model file (TOML)")],
    at: Annotated[
        str | None,
        typer.Option(help="the configuration, q=Q1,Q2,... [deg] (default: initial.q_deg)"),
    ] = None,
    set_: Annotated[list[str] | None, typer.Option("--set", help="override key=value")] = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-linearize"),
    format_: Annotated[
        str, typer.Option("--format", help="files, comma-separated: npz, mat")
    ] = "npz,mat",
) -> None:
    """The linearised state-space model (A, B, C, D) about rest at a configuration."""
    with _friendly_errors():
        import numpy as np

        from flexarm._io import atomic_path
        from flexarm.exceptions import InvalidConfig
        from flexarm.model import build
        from flexarm.studies.linearize import linearize as lin

        _check_out(out)
        formats = [f.strip().lower() for f in format_.split(",") if f.strip()]
        if not formats or any(f not in ("npz", "mat") for f in formats):
            raise InvalidConfig(
                f"--format {format_!r}: valid formats are npz, mat", "format", format_
            )
        cfg = _load(config, set_)
        q = np.asarray(cfg.initial.q, dtype=float)
        if at is not None:
            key, sep, values = at.partition("=")
            try:
                q_deg = [float(v) for v in values.split(",")] if sep and key.strip() == "q" else []
            except ValueError:
                q_deg = []
            if len(q_deg) != q.size or not all(math.isfinite(v) for v in q_deg):
                raise InvalidConfig(
                    f"--at {at!r} must be q=Q1,...,Q{q.size} in degrees ({q.size} finite numbers)",
                    "at",
                    at,
                )
            q = np.radians(q_deg)
        lm = lin(build(cfg), q)
        out.mkdir(parents=True, exist_ok=True)
        stem = f"{Path(config).stem}-linear"
        paths = []
        if "npz" in formats:
            with atomic_path(out / f"{stem}.npz") as tmp:
                with open(tmp, "wb") as fh:
                    np.savez(fh, **lm.arrays())
            paths.append(out / f"{stem}.npz")
        if "mat" in formats:
            from scipy.io import savemat

            with atomic_path(out / f"{stem}.mat") as tmp:
                savemat(tmp, lm.arrays())
            paths.append(out / f"{stem}.mat")
        tab = Table(
            title=f"{Path(config).stem}: linearised at q = {np.degrees(q).round(3).tolist()} deg"
        )
        tab.add_column("mode", overflow="fold")
        tab.add_column(escape("frequency [Hz]"), justify="right", overflow="fold")
        tab.add_column("damping ratio", justify="right", overflow="fold")
        poles = lm.poles()
        osc = poles[poles.imag > 1e-9]
        for k, p in enumerate(sorted(osc, key=abs), start=1):
            tab.add_row(str(k), f"{abs(p) / (2 * math.pi):.6g}", f"{-p.real / abs(p):.4g}")
        console.print(tab)
        n_rigid = int(np.sum(np.abs(poles) < 1e-6))
        console.print(
            f"{lm.A.shape[0]} states, {lm.B.shape[1]} inputs (joint torques), "
            f"{lm.C.shape[0]} outputs (end-effector x, y and the joint angles); {n_rigid} "
            f"poles at 0 (the free joints); wrote {', '.join(escape(str(p)) for p in paths)}",
            soft_wrap=True,
        )
        console.print(
            "these are the modes with the joints free (u = tau held constant): a link's base "
            "turns with its vibration, so they lie above the locked-joint frequencies of "
            "`flexarm modes` (far above where a light link meets a heavy arm); a stiff joint "
            "servo brings them down toward the locked ones",
            soft_wrap=True,
        )


@app.command(short_help="Several strategies on one arm: table, findings.")
def compare(
    config: Annotated[Path, typer.Argument(help="model + task file (TOML)")],
    strategies: Annotated[
        str | None,
        typer.Option(help="comma-separated strategy names (default: every one that applies)"),
    ] = None,
    set_: Annotated[
        list[str] | None,
        typer.Option("--set", help="override applied to every run, e.g. --set simulation.dt=5e-4"),
    ] = None,
    unset: UnsetOption = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-compare"),
    results: Annotated[bool, typer.Option(help="also write each run's NetCDF")] = False,
    optimal: Annotated[
        bool,
        typer.Option(
            help="add the rows 'optimal' (the self-motion optimised over the motion) and "
            "'plan_feedback' (about 5 s more on the paper's arm)"
        ),
    ] = True,
    replay: Annotated[
        bool,
        typer.Option(
            "--replay",
            help="add each run's plant replay (its torques on the full plant, open and closed "
            "loop; seconds per run)",
        ),
    ] = False,
) -> None:
    """Run several strategies on one arm and task: a table, overlay plots and a report."""
    with _friendly_errors():
        _prefer_compiled()
        _check_out(out)
        from flexarm.studies.compare import COLUMNS
        from flexarm.studies.compare import compare as run_compare

        cfg = _load(config, None, None, unset)
        names = [s.strip() for s in strategies.split(",") if s.strip()] if strategies else None
        with _progress() as factory:
            cmp = run_compare(
                cfg,
                names,
                out,
                list(set_ or []),
                progress=factory,
                save_results=results,
                optimal=optimal,
                replay=replay,
            )
        tab = Table(title=f"{Path(config).stem}: strategies compared")
        shown: tuple[str, ...] = (
            "status",
            "max_ee_mm",
            "residual_mm",
            "peak_qd_deg_s",
            "qd_after_1s_deg_s",
        )
        if replay:
            shown += ("replay_open_mm", "replay_closed_mm")
        heads = {k: h for k, h, _ in COLUMNS}
        tab.add_column("strategy", overflow="fold")
        for k in shown:
            tab.add_column(
                escape(heads[k]), justify="right" if k != "status" else "left", overflow="fold"
            )
        from flexarm.studies.compare import replay_cell

        for name, row in cmp.table.iterrows():
            cells = [str(name)]
            for k in shown:
                v = row[k]
                text = v if isinstance(v, str) else ("n/a" if not math.isfinite(v) else f"{v:.3g}")
                cells.append(replay_cell(row, k, text) if k.startswith("replay_") else text)
            tab.add_row(*cells)
        console.print(tab)
        for line in cmp.findings:
            console.print(f"- {escape(line)}", soft_wrap=True)
        for name, why in cmp.skipped.items():
            err_console.print(f"[yellow]skipped[/] {name}: {escape(why)}", soft_wrap=True)
        console.print(f"wrote {len(cmp.files)} files to {escape(str(out))}/", soft_wrap=True)


@app.command(short_help="Many variants of one model file, resumable.")
def sweep(
    config: Annotated[Path, typer.Argument(help="the base model + task file (TOML)")],
    grid: Annotated[
        list[str] | None,
        typer.Option(help="KEY=V1,V2,... swept as a product with the other --grid keys"),
    ] = None,
    random: Annotated[int, typer.Option(help="number of random (Latin hypercube) samples")] = 0,
    range_: Annotated[
        list[str] | None,
        typer.Option("--range", help="KEY=LO:HI sampled by --random (in the file's units)"),
    ] = None,
    seed: Annotated[int, typer.Option(help="seed of the random samples")] = 0,
    strategies: Annotated[
        str | None, typer.Option(help="comma-separated strategies, crossed with the points")
    ] = None,
    workers: Annotated[
        int | None, typer.Option(help="worker processes (default: the cores; 1: serial)")
    ] = None,
    scheduler: Annotated[
        str | None,
        typer.Option(help="dask scheduler tcp://HOST:PORT, or 'local' for a LocalCluster"),
    ] = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-sweep"),
    resume: Annotated[bool, typer.Option(help="skip the runs already in --out")] = False,
    keep_series: Annotated[
        bool, typer.Option(help="also write every run's time series (series/<run_id>.nc)")
    ] = False,
    csv: Annotated[bool, typer.Option(help="also write sweep.csv")] = False,
    set_: Annotated[
        list[str] | None,
        typer.Option(
            "--set", help="a fixed override of every point, e.g. --set simulation.dt=1e-3"
        ),
    ] = None,
    unset: UnsetOption = None,
) -> None:
    """Run many variants of one model file; one table (Parquet), resumable."""
    with _friendly_errors():
        _prefer_compiled()
        _check_out(out)
        base = _load(config, set_, None, unset)
        from rich.progress import (
            BarColumn,
            MofNCompleteColumn,
            Progress,
            TextColumn,
            TimeElapsedColumn,
            TimeRemainingColumn,
        )

        from flexarm.studies.sweep import SweepSpec, parse_grid, parse_ranges
        from flexarm.studies.sweep import sweep as run_sweep

        spec = SweepSpec(
            grid=parse_grid(grid or []),
            ranges=parse_ranges(range_ or []),
            n_random=random,
            seed=seed,
            strategies=[s.strip() for s in strategies.split(",") if s.strip()]
            if strategies
            else (),
        )
        prog = Progress(
            TextColumn("sweep"),
            BarColumn(),
            MofNCompleteColumn(),
            TextColumn("{task.fields[failed]} failed, {task.fields[running]} running"),
            TextColumn("{task.fields[rate]}"),
            TimeElapsedColumn(),
            TimeRemainingColumn(),
            console=err_console,
        )
        import time

        bar: list[Any] = []
        t0 = [time.perf_counter()]

        def report(p: Any) -> None:
            if not bar:
                prog.start()
                bar.append(prog.add_task("sweep", total=p.total, failed=0, running=0, rate=""))
            dt = max(time.perf_counter() - t0[0], 1e-9)
            prog.update(
                bar[0],
                completed=p.done,
                failed=p.failed,
                running=p.running,
                rate=f"{p.done / dt:.1f} runs/s",
            )

        try:
            res = run_sweep(
                base,
                spec,
                out,
                workers=workers,
                scheduler=scheduler,
                resume=resume,
                keep_series=keep_series,
                csv=csv,
                progress=report,
            )
        finally:
            if bar:
                prog.stop()
        df = res.table
        counts = df["status"].value_counts().to_dict() if len(df) else {}
        text = ", ".join(f"{v} {k}" for k, v in counts.items()) or "no rows"
        console.print(
            f"{res.n_points} points: {res.n_run} run now ({res.executor}), {res.n_skipped} "
            f"already done; {text}; {res.wall_s:.1f} s",
            soft_wrap=True,
        )
        if res.interrupted:
            err_console.print(
                f"[yellow]interrupted:[/] {len(df)} rows kept in {escape(str(out))}/parts; "
                "run again with --resume to finish",
                soft_wrap=True,
            )
            raise typer.Exit(130)
        console.print(f"wrote {', '.join(escape(str(p)) for p in res.files)}", soft_wrap=True)


@app.command("sweep-report", short_help="Figures and a summary of a sweep's table.")
def sweep_report(
    table: Annotated[Path, typer.Argument(help="sweep.parquet, sweep.csv or a sweep's --out")],
    x: Annotated[str | None, typer.Option(help="swept key on the x axis")] = None,
    y: Annotated[str | None, typer.Option(help="second swept key: a heat map")] = None,
    metric: Annotated[str, typer.Option(help="metric column")] = "residual_mm",
    out: Annotated[
        Path | None, typer.Option(help="output directory (default: beside TABLE)")
    ] = None,
) -> None:
    """Figures and a summary of a sweep's table: a metric over one or two swept keys."""
    with _friendly_errors():
        if out is not None:
            _check_out(out)
        from flexarm.studies.sweep import load_table, report_sweep

        df = load_table(table)
        dest = out if out is not None else (table if table.is_dir() else table.parent)
        rep = report_sweep(df, dest, x=x, y=y, metric=metric)
        console.print(rep.summary, markup=False, highlight=False, soft_wrap=True)
        console.print(f"wrote {', '.join(escape(str(p)) for p in rep.files)}", soft_wrap=True)


@app.command(short_help="The self-motion optimised over the whole motion.")
def optimal(
    config: Annotated[Path, typer.Argument(help="model + task file (TOML)")],
    objective: Annotated[
        str, typer.Option(help="residual | rms | peak | weighted (docs/optimal.md)")
    ] = "residual",
    peak_speed: Annotated[
        float | None,
        typer.Option(
            "--peak-speed",
            help="bound on every joint's speed [deg/s] (default: the pseudo-inverse's peak; "
            "inf: none)",
        ),
    ] = None,
    rest: Annotated[bool, typer.Option("--rest", help="the joints at rest at the end")] = False,
    knots: Annotated[int, typer.Option(help="spline coefficients per self-motion direction")] = 30,
    weights: Annotated[
        str, typer.Option(help="w_res,w_rms,w_peak of --objective weighted")
    ] = "1,1,1",
    maxiter: Annotated[int, typer.Option(help="SLSQP iterations per start")] = 100,
    max_residual: MaxResidualOption = 0.01,
    torque_weight: Annotated[
        float,
        typer.Option(
            "--torque-weight",
            help="weight of the mean square joint torque (over the pseudo-inverse's) in the "
            "objective (0: torque not weighed)",
        ),
    ] = 0.0,
    continuation: Annotated[
        bool,
        typer.Option(
            help="solve without the speed bound first, then warm-start at the bound "
            "(docs/optimal.md)"
        ),
    ] = True,
    threads: Annotated[int | None, typer.Option(help="threads (default: the cores)")] = None,
    set_: Annotated[
        list[str] | None, typer.Option("--set", help="override key=value, e.g. simulation.dt=5e-4")
    ] = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-optimal"),
    pareto: Annotated[
        bool,
        typer.Option(
            "--pareto",
            help="the vibration against 8 peak-speed bounds, with every greedy strategy",
        ),
    ] = False,
    feedback: Annotated[
        bool,
        typer.Option(
            "--feedback",
            help="also write optimal_feedback.toml: the plan with vibration feedback on the "
            "deviation from it (strategy plan_feedback)",
        ),
    ] = False,
    robust: Annotated[
        str | None,
        typer.Option(
            "--robust",
            help="plan for a family of plants: KEY=REL (nominal -+ REL) or KEY=LO:HI "
            "(factors), comma-separated, e.g. 'arm.links[2].material.E=0.05,"
            "arm.links[2].damping_ratio=0.5:2'",
        ),
    ] = None,
) -> None:
    """The self-motion optimised over the whole motion (direct shooting, SLSQP)."""
    with _friendly_errors():
        _prefer_compiled()
        _check_out(out)
        import time

        from flexarm.exceptions import InvalidConfig
        from flexarm.studies.compare import COLUMNS
        from flexarm.studies.optimal import check_settings, optimise, write_pareto, write_plan
        from flexarm.studies.optimal import pareto as run_pareto

        try:
            w = tuple(float(v) for v in weights.split(","))
        except ValueError:
            w = ()
        if len(w) != 3:
            raise InvalidConfig(
                f"--weights needs three numbers w_res,w_rms,w_peak, got {weights!r}",
                "weights",
                weights,
            )
        check_settings(peak_speed, w, maxiter)  # before any run: a NaN bound is not "none"
        cfg = _load(config, set_)
        spread = None
        if robust is not None:
            from flexarm.studies.robust import members, parse_spread

            if pareto:
                raise InvalidConfig("--robust and --pareto do not combine yet", "robust", robust)
            spread = parse_spread(robust)
            members(cfg, spread)  # every key checked before any run
        t0 = time.perf_counter()

        def report(info: dict[str, Any]) -> None:
            _iteration_line(f"{info['start']:>9}", info)

        heads = {k: h for k, h, _ in COLUMNS}
        shown = (
            "residual_mm",
            "locked_residual_mm",
            "rms_ee_mm",
            "peak_qd_deg_s",
            "peak_tau_Nm",  # the torque beside the speed: a plan's price
            "qd_after_1s_deg_s",
            "max_err_nominal_mm",
        )
        if pareto:
            front = run_pareto(
                cfg, objective=objective, rest=rest, knots=knots, maxiter=maxiter,
                threads=threads, progress=report, max_residual=max_residual,
            )  # fmt: skip
            files = write_pareto(front, out)
            tab = Table(title=f"{Path(config).stem}: optimal {objective} per peak-speed bound")
            tab.add_column(escape("bound [deg/s]"), justify="right", overflow="fold")
            tab.add_column("status", overflow="fold")
            for k in shown:
                tab.add_column(escape(heads[k]), justify="right", overflow="fold")
            for _, row in front.table.iterrows():
                tab.add_row(
                    f"{row['bound_deg_s']:.3g}", str(row["plan_status"]),
                    *[f"{float(row[k]):.3g}" for k in shown],
                )  # fmt: skip
            console.print(tab)
        else:
            ensemble = None
            if spread is not None:
                from flexarm.studies.robust import optimise_robust

                ensemble = optimise_robust(
                    cfg, spread, objective, peak_speed, rest, knots, max_residual,
                    weights=w, maxiter=maxiter, threads=threads, progress=report,
                    continuation=continuation, torque_weight=torque_weight,
                )  # fmt: skip
                plan = ensemble.plan
            else:
                plan = optimise(
                    cfg, objective, peak_speed, rest, knots, weights=w,  # type: ignore[arg-type]
                    maxiter=maxiter, threads=threads, progress=report, max_residual=max_residual,
                    continuation=continuation, torque_weight=torque_weight,
                )  # fmt: skip
            files = write_plan(plan, out)
            if feedback:
                from flexarm._io import atomic_write_text
                from flexarm.config import dumps
                from flexarm.studies.optimal import with_feedback

                files.append(
                    atomic_write_text(out / "optimal_feedback.toml", dumps(with_feedback(plan)))
                )
            shown_after = None
            if ensemble is not None:
                from flexarm._io import atomic_path

                with atomic_path(out / "optimal_members.csv") as tmp:
                    ensemble.table.to_csv(tmp)
                files.append(out / "optimal_members.csv")
                mt = Table(title="the plan on each plant of the ensemble")
                mt.add_column("plant", overflow="fold")
                member_heads = (
                    ("residual_mm", "residual [mm]"),
                    ("rms_ee_mm", "RMS [mm]"),
                    ("peak_tau_Nm", "peak torque [N m]"),
                )
                cols = [("pseudoinverse", "residual_mm", "pinv residual [mm]")]
                cols += [("robust", k, f"robust {h}") for k, h in member_heads]
                if ensemble.nominal is not None:
                    cols += [("nominal", k, f"nominal plan {h}") for k, h in member_heads]
                for _, _, h in cols:
                    mt.add_column(escape(h), justify="right", overflow="fold")
                for label, row in ensemble.table.iterrows():
                    mt.add_row(
                        escape(str(label)), *[f"{float(row[f'{n}_{k}']):.3g}" for n, k, _ in cols]
                    )
                shown_after = mt
            tab = Table(title=f"{Path(config).stem}: optimal {objective} vs greedy")
            tab.add_column("strategy", overflow="fold")
            for k in shown:
                tab.add_column(escape(heads[k]), justify="right", overflow="fold")
            for name, row in plan.table.iterrows():
                tab.add_row(str(name), *[f"{float(row[k]):.3g}" for k in shown])
            console.print(tab)
            for st in plan.starts:  # convergence: each start's end and why it stopped
                console.print(
                    f"  {escape(st.name)}: objective {st.objective:.4g}, violation "
                    f"{st.violation:.2g}, {st.iterations} iterations ({escape(st.message)})",
                    soft_wrap=True,
                    highlight=False,
                )
            if shown_after is not None:
                console.print(shown_after)
            bound = "none" if plan.bound is None else f"{math.degrees(plan.bound):.4g} deg/s"
            cap = (
                "none"
                if plan.max_residual is None
                else f"{100 * plan.max_residual:g} % of the pseudo-inverse's"
            )
            console.print(
                f"objective {plan.objective:.4g} (pseudo-inverse: 1), constraint violation "
                f"{plan.violation:.2g}, peak-speed bound {bound}, residual cap {cap}, "
                f"{plan.runs} runs",
                soft_wrap=True,
            )
        console.print(
            f"{time.perf_counter() - t0:.1f} s; wrote {len(files)} files to {escape(str(out))}/",
            soft_wrap=True,
        )
        if not pareto and plan.interrupted:
            err_console.print(
                f"[yellow]interrupted:[/] the plan written is the best iterate so far "
                f"({plan.status})",
                soft_wrap=True,
            )
            raise typer.Exit(code=130)
        if not pareto and not plan.feasible:
            hint = ""
            if plan.suggested_bound is not None:
                hint = (
                    f"; the tightest bound at which a plan met every constraint was "
                    f"{math.degrees(plan.suggested_bound):.4g} deg/s (try that --peak-speed)"
                )
            err_console.print(
                f"[bold red]infeasible:[/] the plan breaks {escape(plan.violated)}; its files "
                f"are written for inspection, not as a solution{escape(hint)}",
                soft_wrap=True,
            )
            raise typer.Exit(code=3)


@app.command(short_help="The run rebuilt in Exudyn, compared.")
def validate(
    source: Annotated[
        Path, typer.Argument(help="a result (.nc) or a model file (TOML), run first")
    ],
    elements: Annotated[int, typer.Option(min=1, help="ANCF cable elements per flexible link")] = 8,
    step: Annotated[float, typer.Option(min=1e-7, help="Exudyn's time step [s]")] = 1e-3,
    set_: SourceSetOption = None,
    converge: Annotated[
        bool, typer.Option(help="also run Exudyn with elements doubled and the step halved")
    ] = True,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-validate"),
) -> None:
    """Rebuild the arm in Exudyn (ANCF cables) under the run's joint motion and compare."""
    with _friendly_errors():
        _prefer_compiled()
        _check_out(out)
        import time

        from flexarm.studies.validate import exudyn_missing
        from flexarm.studies.validate import validate as run_validate

        missing = exudyn_missing()
        if missing is not None:
            err_console.print(f"[bold red]error:[/] {escape(missing)}", soft_wrap=True)
            raise typer.Exit(code=2)
        t0 = time.perf_counter()
        cmp = run_validate(source, elements, step, out, converge, list(set_ or []))
        tab = Table(title=f"{Path(source).stem}: flexarm against Exudyn")
        for head in ("link", "quantity", "metric", "flexarm", "Exudyn", "error", "Exudyn conv."):
            left = head in ("link", "quantity", "metric")
            tab.add_column(head, justify="left" if left else "right", overflow="fold")

        def num(v: float) -> str:
            return "n/a" if not math.isfinite(v) else f"{v:.5g}"

        def pct(v: float) -> str:
            return "n/a" if not math.isfinite(v) else f"{100 * v:+.3f} %"

        for row in cmp.rows:
            tab.add_row(
                row["link"],
                row["quantity"],
                row["metric"],
                f"{num(row['flexarm'])} {row['unit']}",
                f"{num(row['exudyn'])} {row['unit']}",
                pct(row["rel_error"]),
                pct(row["exudyn_convergence"]),
            )
        console.print(tab)
        if cmp.damped:
            console.print(
                "the damping models differ (flexarm: modal; Exudyn: stiffness-proportional, "
                "matched at each link's first mode)"
                + (
                    ": undamped, the same arm and motion agree "
                    + ", ".join(
                        f"{r['link']} {r['metric'].replace('_', ' ')} {pct(r['rel_error'])}"
                        for r in cmp.undamped.rows
                        if r["quantity"] == "tip_w" and r["metric"] != "frequency"
                    )
                    + f"; end effector within {1e3 * cmp.undamped.ee_max_deviation:.3f} mm"
                    if cmp.undamped is not None
                    else "; validate with every arm.links[i].damping_ratio=0 for the model check"
                ),
                soft_wrap=True,
            )
        console.print(
            f"{time.perf_counter() - t0:.1f} s; wrote validate.md, validate.csv and figures "
            f"to {escape(str(out))}/",
            soft_wrap=True,
        )


@app.command(short_help="The run's torques on the full plant.")
def replay(
    source: Annotated[
        Path,
        typer.Argument(help="a result (.nc), a model file (TOML, run first) or a spatial-run .nc"),
    ],
    closed_loop: Annotated[
        bool,
        typer.Option(
            "--closed-loop",
            help="also replay with the joint servo tau = tau_plan + D (Kp e + Kd e')",
        ),
    ] = False,
    frequency_hz: Annotated[
        float, typer.Option("--frequency-hz", help="servo natural frequency f_n [Hz]")
    ] = 20.0,
    damping_ratio: Annotated[
        float, typer.Option("--damping-ratio", help="servo damping ratio zeta [-]")
    ] = 1.0,
    limits: Annotated[
        bool,
        typer.Option(help="saturate the torque at the model file's limits.tau_Nm"),
    ] = True,
    tau_max_nm: Annotated[
        str | None,
        typer.Option(
            "--tau-max-nm",
            help="torque bounds |tau| [N m], one or one per joint, comma-separated "
            "(instead of the model file's)",
        ),
    ] = None,
    interpolation: Annotated[
        str, typer.Option(help="torque samples between the steps: cubic | linear")
    ] = "cubic",
    set_: SourceSetOption = None,
    trajectory: Annotated[
        Path | None,
        typer.Option(
            "--trajectory",
            help="command an exported trajectory (csv, yaml or a ROS 2 bag; export-trajectory) "
            "instead of the run's own samples",
        ),
    ] = None,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("flexarm-replay"),
) -> None:
    """Apply the run's joint torques of eq. (10) to the full plant: does the plan happen?"""
    with _friendly_errors():
        _check_out(out)
        from flexarm.exceptions import InvalidConfig
        from flexarm.studies.replay import Gains, figure, summary_rows
        from flexarm.studies.replay import replay as run_replay

        gains = Gains(frequency_hz, damping_ratio)
        bounds: Any = "model" if limits else None
        if tau_max_nm is not None:
            try:
                bounds = [float(v) for v in tau_max_nm.split(",") if v.strip()]
            except ValueError:
                bounds = []
            if not bounds:
                raise InvalidConfig(
                    f"--tau-max-nm needs numbers [N m], got {tau_max_nm!r}",
                    "tau-max-nm",
                    tau_max_nm,
                )
            if len(bounds) == 1:
                bounds = bounds[0]
        with warnings.catch_warnings():
            warnings.simplefilter("always", FlexarmWarning)
            warnings.showwarning = _warn_once()
            from flexarm.spatial.replay import is_spatial_run

            if source.suffix == ".nc" and is_spatial_run(source):
                one = _spatial_replayer(source, trajectory, gains, bounds, interpolation, set_)
            else:
                from flexarm.studies.validate import load_run

                cfg, res, _, _ = load_run(source, list(set_ or []))
                reference = _reference(trajectory, cfg.arm.joint_names, "the model file's",
                                       float(res.time[0]), cfg.arm.joint_offsets)  # fmt: skip

                def one(loop: bool, bar: Any) -> Any:
                    return run_replay(
                        res,
                        cfg,
                        closed_loop=loop,
                        gains=gains,
                        limits=bounds,
                        interpolation=interpolation,
                        progress=bar,
                        reference=reference,
                    )

            replays = []
            with _progress() as factory:
                for loop in [False, True] if closed_loop else [False]:
                    bar = factory(f"{source.stem}: {'closed' if loop else 'open'} loop")
                    replays.append(one(loop, bar))
                    if replays[-1].status != "completed":
                        getattr(bar, "stopped", lambda _: None)(replays[-1].status)
        stem = f"{source.stem}-replay"
        paths: list[Path] = []
        for r in replays:
            paths += list(r.save(out, f"{stem}-{'closed' if r.closed_loop else 'open'}").values())
        from flexarm.metrics import save_summary
        from flexarm.plotting import save_figure

        metrics = {("closed" if r.closed_loop else "open"): r.metrics() for r in replays}
        paths.append(save_summary(metrics, out / f"{stem}.json"))  # strict JSON: NaN -> null
        paths.append(save_figure(figure(replays), out / "figures" / f"{stem}.png"))
        first = replays[0]
        given = "" if trajectory is None else f", commanding {trajectory.name}"
        tab = Table(
            title=f"{source.stem}: plant replay ({first.scheme}, dt = {first.plan_dt:g} s, "
            f"plan {first.plan_status}{given})"
        )
        heads = (
            ("loop", "loop"),
            ("max_ee_mm", "EE max [mm]"),
            ("final_ee_mm", "EE final [mm]"),
            ("max_joint_deg", "joint max [deg]"),
            ("final_joint_deg", "joint final [deg]"),
            ("saturated_pct", "saturated [%]"),
            ("first_saturation_s", "from [s]"),
            ("status", "status"),
        )
        for key, head in heads:
            tab.add_column(
                escape(head),
                justify="left" if key in ("loop", "status") else "right",
                overflow="fold",
            )
        for row in summary_rows(replays):
            cells = []
            for key, _ in heads:
                v = row[key]
                cells.append(
                    v if isinstance(v, str) else ("n/a" if not math.isfinite(v) else f"{v:.4g}")
                )
            tab.add_row(*cells)
        console.print(tab)
        console.print(
            "drift of the replayed actual end-effector (EE) and joints from the plan; "
            "saturated: samples with a torque at its bound",
            soft_wrap=True,
        )
        for r in replays:
            if r.message:
                err_console.print(f"[yellow]{r.loop}:[/] {escape(r.message)}", soft_wrap=True)
        if closed_loop:
            console.print(
                f"closed loop: f_n = {gains.frequency_hz:g} Hz, zeta = {gains.damping_ratio:g} "
                f"(Kp = {gains.kp:.4g} 1/s^2, Kd = {gains.kd:.4g} 1/s, times D(q))",
                soft_wrap=True,
            )
        console.print(f"wrote {len(paths)} files to {escape(str(out))}/", soft_wrap=True)


@app.command("import-urdf", short_help="A URDF chain as a model file (planar, or --spatial).")
def import_urdf(
    urdf: Annotated[Path, typer.Argument(help="the URDF file")],
    flexible: Annotated[
        list[str] | None,
        typer.Option(
            "--flexible",
            help="a link that bends, LINK[:modes] (its beam from a <flexarm:beam> element in the "
            "link), repeatable",
        ),
    ] = None,
    tip: Annotated[
        str | None, typer.Option(help="the end-effector's link (default: the chain's end)")
    ] = None,
    gravity: Annotated[
        str,
        typer.Option(help="gravity in the URDF's world frame [m/s^2], x,y,z"),
    ] = "0,0,-9.81",
    spatial: Annotated[
        bool,
        typer.Option(
            "--spatial",
            help="a spatial model file (any serial chain, in 3-D; flexarm spatial-run runs it); "
            "--flexible then also takes LINK:BEND,TORSION",
        ),
    ] = False,
    out: Annotated[
        Path | None, typer.Option(help="the model file to write (default: standard output)")
    ] = None,
) -> None:
    """A URDF robot as a flexarm model file: a planar chain of revolute joints.

    The joints' names, the links' lengths, masses and inertias, the joint limits and the
    URDF's zero configuration (as each joint's offset) are carried over; a flexible link's
    section and material come from its <flexarm:beam> element.  Add a [task] to run it.

    With `--spatial` the file is a spatial model file: the URDF (by its path), the flexible
    links, the tip and gravity, and a placeholder [task] (a line) to edit; `flexarm
    spatial-run FILE` runs it (docs/spatial-runs.md, "The spatial model file").
    """
    with _friendly_errors():
        from flexarm.config import dumps
        from flexarm.exceptions import InvalidConfig
        from flexarm.urdf import import_urdf as read_urdf

        if spatial:
            _import_spatial(urdf, list(flexible or []), tip, gravity, out)
            return
        links: dict[str, int | None] = {}
        for item in flexible or []:
            name, _, modes = item.partition(":")
            if not name or (modes and not modes.isdigit()):
                raise InvalidConfig(
                    f"--flexible {item}: expected LINK or LINK:modes (modes a whole number)",
                    "flexible",
                    item,
                )
            links[name] = int(modes) if modes else None
        g = _triple(gravity, "--gravity", "m/s^2")
        with warnings.catch_warnings():
            warnings.simplefilter("always", FlexarmWarning)
            warnings.showwarning = _warn_once()
            cfg = read_urdf(urdf, links, tip, g)
        _write_model(
            dumps(cfg),
            out,
            f"{cfg.arm.n_joints} joints ({', '.join(cfg.arm.joint_names)}), "
            f"{len(cfg.arm.flexible_links)} flexible links; add a [task] to run it",
        )


def _write_model(text: str, out: Path | None, note: str) -> None:
    """A model file's text to standard output, or to ``out`` atomically with a line saying so."""
    if out is None:
        sys.stdout.write(text)
        return
    from flexarm._io import atomic_write_text

    _check_out(out.parent, "--out")
    out.parent.mkdir(parents=True, exist_ok=True)
    atomic_write_text(out, text)
    err_console.print(f"wrote {escape(str(out))}: {escape(note)}", soft_wrap=True)


def _import_spatial(
    urdf: Path, flexible: list[str], tip: str | None, gravity: str, out: Path | None
) -> None:
    """``import-urdf --spatial``: the URDF's spatial model file, to ``out`` or standard output."""
    import os

    from flexarm.spatial import spec as sp
    from flexarm.spatial.urdf import import_spatial_urdf

    g = _triple(gravity, "--gravity", "m/s^2")
    arm = import_spatial_urdf(urdf, sp.parse_flexible(flexible), tip, g)  # refuses what fails
    where = out.parent if out is not None else Path.cwd()
    rel = Path(os.path.relpath(urdf.resolve(), where.resolve()))
    move = _triple(_SPATIAL_LINE[0], "--move", "m")
    model = sp.SpatialModel(
        sp.ArmTable(rel.as_posix(), tuple(flexible), tip, g),
        sp.InitialTable((0.0,) * arm.n_q),  # the URDF's zero, written out to edit
        task=sp.LineMove(move, *_SPATIAL_LINE[1:]),
    )
    header = (
        f"flexarm spatial model file of {urdf.name}: {arm.n_q} joints "
        f"({', '.join(arm.joint_names)}).\n"
        'Run it with: flexarm spatial-run FILE (docs/spatial-runs.md, "The spatial model file").\n'
        "The [task] is a placeholder line: edit it (kind: line, pose, waypoints, arc or "
        "spline).\nEvery point of a task is an offset from the tip's start [m]; the URDF's path "
        f"is relative to this file{'' if out else ' (written for a file in this directory)'}."
    )
    _write_model(
        sp.dumps(model, header),
        out,
        f"{arm.n_q} joints, {len(flexible)} flexible links; run it with flexarm spatial-run "
        f"{out} (its [task] is a placeholder line)",
    )


@app.command("export-trajectory", short_help="A run as a controller's joint trajectory.")
def export_trajectory(
    source: Annotated[
        Path,
        typer.Argument(help="a result (.nc), a model file (TOML, run first) or a spatial-run .nc"),
    ],
    rate: Annotated[float, typer.Option("--rate", help="the controller's rate [Hz]")] = 1000.0,
    format_: Annotated[
        str,
        typer.Option(
            "--format", help="csv | yaml (the ROS 2 message) | mcap (a ROS 2 bag directory)"
        ),
    ] = "csv",
    topic: Annotated[str, typer.Option(help="the bag's topic (mcap)")] = "/joint_trajectory",
    set_: SourceSetOption = None,
    out: Annotated[
        Path | None,
        typer.Option(help="the file (a directory for mcap); default SOURCE-trajectory.FORMAT"),
    ] = None,
) -> None:
    """A run as a controller's joint trajectory, in the layout of ROS JointTrajectory.

    Joint positions, velocities, accelerations and feed-forward torques at the controller's
    rate, with the joint names of the model file.  The torques are those of eq. (10) on the
    flexible arm.  Replay the file on the plant with `flexarm replay RESULT --trajectory FILE`.
    """
    with _friendly_errors():
        import numpy as np

        from flexarm.exceptions import InvalidConfig
        from flexarm.studies import trajectory as tr

        if format_ not in tr.FORMATS:
            raise InvalidConfig(
                f"--format {format_!r} unknown; valid: {', '.join(tr.FORMATS)}", "format", format_
            )
        path = out if out is not None else Path(f"{source.stem}-trajectory{tr.FORMATS[format_]}")
        _check_out(path.parent if format_ != "mcap" else path, "--out")
        with warnings.catch_warnings():
            warnings.simplefilter("always", FlexarmWarning)
            warnings.showwarning = _warn_once()
            from flexarm.spatial.replay import is_spatial_run

            if source.suffix == ".nc" and is_spatial_run(source):
                traj = _spatial_trajectory(source, rate, set_)
            else:
                from flexarm.studies.validate import load_run

                cfg, res, _, _ = load_run(source, list(set_ or []))
                traj = tr.from_result(res, rate, cfg)
        written = tr.save(traj, path, format_, topic)
        peak = np.max(np.abs(traj.effort), axis=0)
        console.print(
            f"wrote {escape(str(written))}: {len(traj.joint_names)} joints "
            f"({escape(', '.join(traj.joint_names))}), {traj.time.shape[0]} points at {rate:g} Hz "
            f"over {traj.time[-1]:.6g} s; peak feed-forward torque "
            f"{', '.join(f'{v:.3g}' for v in peak)} N m",
            soft_wrap=True,
        )


def _numbers(text: str) -> tuple[float, ...] | None:
    """``"a,b,c"`` as finite numbers, or None (:func:`_triple`'s and :func:`_angles`' parse)."""
    try:
        v = tuple(float(x) for x in text.split(","))
    except ValueError:
        return None
    return v if all(math.isfinite(x) for x in v) else None


def _triple(text: str, option: str, unit: str) -> tuple[float, float, float]:
    """``"x,y,z"`` as three finite numbers, else an input error naming the option."""
    from flexarm.exceptions import InvalidConfig

    v = _numbers(text)
    if v is None or len(v) != 3:
        raise InvalidConfig(
            f"{option} needs three finite numbers x,y,z [{unit}], got {text!r}",
            option.removeprefix("--").replace("-", "_"),
            text,
        )
    return v[0], v[1], v[2]


def _reference(
    trajectory: Path | None, joints: tuple[str, ...], whose: str, t0: float,
    offsets: Any = None,
) -> Any:  # fmt: skip
    """A controller's trajectory file as a replay's reference from the run's start ``t0``.

    Its joints must be ``joints`` (``whose``: where the names come from, for the message);
    ``offsets`` are the arm's joint offsets [rad].  None without a file.
    """
    if trajectory is None:
        return None
    from flexarm.exceptions import InvalidConfig
    from flexarm.studies import trajectory as tr

    traj = tr.read(trajectory)
    if traj.joint_names != joints:
        raise InvalidConfig(
            f"{trajectory}: joints {list(traj.joint_names)}, {whose} {list(joints)}",
            "trajectory",
            str(trajectory),
        )
    return traj.reference(offsets)._replace(time=traj.time + t0)


def _spatial_run(source: Path, set_: list[str] | None) -> Any:
    """A run ``flexarm spatial-run`` saved: ``(arm, result, source)``; ``--set`` refused."""
    from flexarm.exceptions import InvalidConfig
    from flexarm.spatial.replay import load_run

    if set_:
        raise InvalidConfig(
            f"--set changes a model file; {source.name} is a spatial run (its arm is its URDF)",
            "set",
            list(set_),
        )
    return load_run(source)


def _spatial_trajectory(source: Path, rate: float, set_: list[str] | None) -> Any:
    """The joint trajectory of a saved spatial run at ``rate`` (export-trajectory)."""
    from flexarm.spatial.run import spatial_trajectory

    arm, res, _ = _spatial_run(source, set_)
    return spatial_trajectory(res, rate, arm.joint_names, arm.prismatic)


def _spatial_replayer(
    source: Path, trajectory: Path | None, gains: Any, bounds: Any, interpolation: str,
    set_: list[str] | None,
) -> Callable[[bool, Any], Any]:  # fmt: skip
    """The replay of a saved spatial run (``flexarm spatial-run``), one loop at a time."""
    from flexarm.spatial.replay import replay

    arm, res, src = _spatial_run(source, set_)
    reference = _reference(trajectory, arm.joint_names, "the arm's", float(res.time[0]))
    limits = None if isinstance(bounds, str) else bounds  # a URDF run has no model file

    def one(loop: bool, bar: Any) -> Any:
        return replay(arm, res, reference, loop, gains, src.damping_ratio, None, interpolation,
                      limits=limits, progress=bar)  # fmt: skip

    return one


#: ``spatial-run``'s line from a URDF: ``--move`` [m], ``--duration`` and ``--hold`` [s] (and
#: the placeholder task of ``import-urdf --spatial``).
_SPATIAL_LINE = ("0.1,0.1,-0.1", 1.0, 0.5)

#: The options of ``spatial-run`` that describe the motion: with a model file its [task] does.
_SPATIAL_TASK_OPTIONS = ("move", "turn_deg", "duration", "hold")


def _angles(text: str, option: str) -> tuple[float, ...]:
    """``"a,b,c"`` [deg] as radians, else an input error naming the option."""
    from flexarm.exceptions import InvalidConfig

    values = _numbers(text)
    if values is None:
        raise InvalidConfig(
            f"{option} needs comma-separated angles [deg], got {text!r}",
            option.removeprefix("--").replace("-", "_"),
            text,
        )
    return tuple(math.radians(x) for x in values)


def _spatial_model(source: Path, given: Callable[[str], bool], o: dict[str, Any]) -> Any:
    """``spatial-run``'s model: a model file with the options given over it, or a URDF's.

    ``given(name)``: the option was given on the command line; ``o``: the options' values.
    """
    from flexarm._validate import prefixed
    from flexarm.exceptions import InvalidConfig
    from flexarm.spatial import spec as sp

    if source.suffix == ".toml":
        model = sp.load(source)
        fixed = [f"--{n.replace('_', '-')}" for n in _SPATIAL_TASK_OPTIONS if given(n)]
        if fixed:
            raise InvalidConfig(
                f"{', '.join(fixed)}: the [task] of {source.name} gives the motion; change it "
                "there",
                fixed[0].removeprefix("--").replace("-", "_"),
                [o[f.removeprefix("--").replace("-", "_")] for f in fixed],
            )
        if model.task is None:
            raise InvalidConfig(
                f"{source}: no [task]; add one (a kind: {', '.join(sp.SPATIAL_TASK_KINDS)})", "task"
            )
    else:
        move = _triple(o["move"], "--move", "m")
        if o["turn_deg"] is None:
            task: Any = sp.LineMove(move, o["duration"], o["hold"])
        else:
            turn = tuple(math.radians(x) for x in _triple(o["turn_deg"], "--turn-deg", "deg"))
            task = sp.PoseMove(move, o["duration"], turn, o["hold"])
        model = sp.SpatialModel(sp.ArmTable(str(source)), task=task)

        def given(name: str) -> bool:
            return True

    def pick(names: dict[str, tuple[str, Callable[[Any], Any]]]) -> dict[str, Any]:
        """The table's fields of the options given: ``{option: (field, reader)}``."""
        return {
            field: read(o[name])
            for name, (field, read) in names.items()
            if given(name) and o[name] is not None
        }

    try:
        return _spatial_options(model, pick, sp)
    except InvalidConfig as error:  # an option's value: the message names the option
        if not error.field:
            raise
        raise prefixed(error, "", _SPATIAL_OPTION_NAMES) from None


#: The fields of a spatial model file that ``spatial-run``'s options set, by option.
_SPATIAL_OPTION_NAMES = {
    "flexible": "--flexible", "tip": "--tip", "gravity": "--gravity",
    "damping_ratio": "--damping-ratio", "q": "--q0-deg", "strategies": "--strategy",
    "dt": "--dt", "scheme": "--scheme", "peak_speed": "--peak-speed", "knots": "--knots",
    "maxiter": "--maxiter", "max_residual": "--max-residual",
    "robust_stiffness": "--robust-stiffness",
    "rate": "--rate", "format": "--format",
}  # fmt: skip


def _spatial_options(model: Any, pick: Callable[[Any], dict[str, Any]], sp: Any) -> Any:
    """The model with the options ``pick`` gives (``{option: (field, reader)}`` per table)."""

    def same(x: Any) -> Any:
        return x

    def flexible(items: list[str]) -> tuple[str, ...]:
        sp.parse_flexible(items)  # its errors name --flexible
        return tuple(items)

    def peak(deg_s: float) -> float:
        from flexarm._validate import check_real

        if deg_s == math.inf:
            return deg_s
        return math.radians(check_real(deg_s, "--peak-speed", gt=0, unit="deg/s, or inf: none"))

    return sp.with_options(
        model,
        arm=pick({
            "flexible": ("flexible", flexible), "tip": ("tip", same),
            "gravity": ("gravity", lambda g: _triple(g, "--gravity", "m/s^2")),
            "damping_ratio": ("damping_ratio", same),
        }),
        initial=pick({"q0_deg": ("q", lambda q: _angles(q, "--q0-deg"))}),
        run=pick({"strategy": ("strategies", tuple), "dt": ("dt", same),
                  "scheme": ("scheme", same)}),
        optimal=pick({
            "peak_speed": ("peak_speed", peak), "knots": ("knots", same),
            "maxiter": ("maxiter", same), "max_residual": ("max_residual", same),
            "robust_stiffness": ("robust_stiffness", same),
        }),
        trajectory=pick({"rate": ("rate", same), "format_": ("format", same)}),
    )  # fmt: skip


@app.command("spatial-run", short_help="A URDF arm in 3-D: a line, vibration damped, exported.")
def spatial_run(
    ctx: typer.Context,
    source: Annotated[
        Path,
        typer.Argument(
            help="the robot (URDF, with <flexarm:beam> links), or a spatial model file (.toml) "
            "whose settings the options given replace"
        ),
    ],
    flexible: Annotated[
        list[str] | None,
        typer.Option(help="a link that bends: LINK, LINK:BEND or LINK:BEND,TORSION modes"),
    ] = None,
    move: Annotated[
        str, typer.Option(help="the tip's straight move from its start, dx,dy,dz [m]")
    ] = _SPATIAL_LINE[0],
    turn_deg: Annotated[
        str | None,
        typer.Option(
            "--turn-deg",
            help="also turn the tip frame by this rotation vector, rx,ry,rz [deg] (a 6-D pose "
            "task; 0,0,0 holds the start orientation)",
        ),
    ] = None,
    duration: Annotated[
        float, typer.Option(help="time of the move (minimum jerk) [s]")
    ] = _SPATIAL_LINE[1],
    hold: Annotated[
        float, typer.Option(help="time the goal is held afterwards [s]")
    ] = _SPATIAL_LINE[2],
    q0_deg: Annotated[
        str | None,
        typer.Option("--q0-deg", help="start joint angles, comma-separated [deg] (default 0)"),
    ] = None,
    strategy: Annotated[
        list[str] | None,
        typer.Option(
            help="strategy (repeat to compare; default pseudoinverse and vibration); 'optimal' "
            "plans the self-motion over the whole motion (--peak-speed, --knots)"
        ),
    ] = None,
    peak_speed: Annotated[
        float | None,
        typer.Option(
            "--peak-speed",
            help="optimal: bound on every joint's speed [deg/s] (default: the pseudo-inverse's "
            "peak; inf: none)",
        ),
    ] = None,
    knots: Annotated[
        int, typer.Option(help="optimal: spline coefficients per self-motion direction")
    ] = 8,
    maxiter: Annotated[int, typer.Option(help="optimal: SLSQP iterations per start")] = 100,
    max_residual: MaxResidualOption = 0.01,
    robust_stiffness: Annotated[
        float,
        typer.Option(
            "--robust-stiffness",
            help="optimal: also plan for the flexible links' stiffness at 1 -+ this fraction "
            "(a robust plan over three arms; 0: the nominal arm only)",
        ),
    ] = 0.0,
    dt: Annotated[float, typer.Option(help="time step [s]")] = 1e-3,
    scheme: Annotated[
        str,
        typer.Option(
            help="time integrator: rk4 (four evaluations a step) or paper (eqs. (29)-(31) with "
            "Newmark's rule for the modes, one evaluation a step; compiled strategies only)"
        ),
    ] = "rk4",
    damping_ratio: Annotated[
        float, typer.Option(help="structural damping ratio of the beams' modes [-]")
    ] = 0.0,
    gravity: Annotated[
        str, typer.Option(help="gravity in the URDF's root frame, x,y,z [m/s^2]")
    ] = "0,0,-9.81",
    tip: Annotated[str | None, typer.Option(help="the end-effector link")] = None,
    rate: Annotated[float, typer.Option(help="the trajectory's rate [Hz] (divides 1/dt)")] = 100.0,
    format_: Annotated[str, typer.Option("--format", help="trajectory: csv | yaml | mcap")] = "csv",
    figures: Annotated[bool, typer.Option(help="3-D snapshots of each run")] = True,
    out: Annotated[Path, typer.Option(help="output directory")] = Path("spatial-out"),
) -> None:
    """A spatial arm from its URDF moves its tip along a 3-D path; each strategy's run is saved.

    Given a URDF, the tip moves along a line (`--move`); with `--turn-deg` the tip frame also
    turns (a 6-D pose task: position and orientation).  Given a spatial model file
    (`flexarm import-urdf robot.urdf --spatial` writes one), its tables give the arm, the
    start, the task (a line, a pose, waypoints, an arc or a spline), the strategies, the
    plan's settings and the trajectory; an option given replaces the file's setting (but the
    task's: `--move`, `--turn-deg`, `--duration`, `--hold` are refused).
    `--strategy optimal` plans the self-motion over the whole motion (direct shooting): the
    least locked residual vibration with the joints at rest at the motion's end and every
    joint below `--peak-speed`; a plan that meets no constraint set is reported infeasible
    and gets no trajectory.

    The redundancy is resolved by eq. (3) with flexarm's strategies (`vibration` damps the
    beams' modes through the self-motion; `qp` keeps to the URDF's joint limits); the joints
    of every run are written as a controller's trajectory (positions, velocities,
    accelerations, feed-forward torques), its numbers as JSON, and 3-D snapshots.  The first
    line printed is the verdict: the residual vibration of each strategy against the first
    one's.
    """
    with _friendly_errors():
        import numpy as np

        from flexarm.exceptions import InvalidConfig
        from flexarm.metrics import save_summary
        from flexarm.spatial.compare import verdict_lines
        from flexarm.spatial.replay import Source, save_run
        from flexarm.spatial.run import (
            check_strategy,
            nominal,
            simulate,
            spatial_trajectory,
            trajectory_stride,
        )
        from flexarm.spatial.tasks import from_model
        from flexarm.spatial.urdf import import_spatial_urdf, joint_limits
        from flexarm.studies import trajectory as tr

        options = {
            "flexible": flexible, "move": move, "turn_deg": turn_deg, "duration": duration,
            "hold": hold, "q0_deg": q0_deg, "strategy": strategy, "peak_speed": peak_speed,
            "knots": knots, "maxiter": maxiter, "max_residual": max_residual,
            "robust_stiffness": robust_stiffness, "dt": dt, "scheme": scheme,
            "damping_ratio": damping_ratio,
            "gravity": gravity, "tip": tip, "rate": rate, "format_": format_,
        }  # fmt: skip

        def given(name: str) -> bool:  # typer may carry its own click: the source by name
            return getattr(ctx.get_parameter_source(name), "name", "") == "COMMANDLINE"

        model = _spatial_model(source, given, options)
        _check_out(out)
        urdf, opt, fmt = model.urdf, model.optimal, model.trajectory.format
        if not urdf.is_file():
            raise InvalidConfig(f"URDF not found: {urdf}", "urdf", str(urdf))
        modes, a = model.arm.modes, model.arm
        arm = import_spatial_urdf(urdf, modes, a.tip, a.gravity)
        limits = joint_limits(urdf, a.tip)  # the URDF's <limit>s: what qp keeps to
        src = Source.read(urdf, modes, a.tip, a.gravity, a.damping_ratio)
        q0 = np.zeros(arm.n_q) if model.initial.q is None else np.array(model.initial.q)
        if q0.shape != (arm.n_q,):
            cli = given("q0_deg") or source.suffix != ".toml"
            raise InvalidConfig(
                f"{'--q0-deg' if cli else 'initial.q_deg'} needs {arm.n_q} angles (one per "
                f"joint) [deg], got {q0.shape[0]}",
                "q0_deg" if cli else "initial.q_deg",
                [round(math.degrees(x), 12) for x in q0],
            )
        task = from_model(model.task, nominal(arm, q0, np.zeros(arm.n_q))[0])
        names, dt, rate = list(model.run.strategies), model.run.dt, model.trajectory.rate
        peak_speed = None if opt.peak_speed is None else math.degrees(opt.peak_speed)
        # every strategy and the trajectory's rate checked before the first run starts
        pose = model.task.kind == "pose"
        for name in names:
            check_strategy(arm, "planned" if name == "optimal" else name, pose=pose, q0=q0,
                           scheme=model.run.scheme)  # fmt: skip
        if "optimal" in names and model.run.scheme != "rk4":
            raise InvalidConfig(
                f"{'--scheme' if given('scheme') else 'run.scheme'} {model.run.scheme!r}: the "
                "planner ('optimal') runs rk4; give the other strategies their own run",
                "scheme",
                model.run.scheme,
            )
        if "optimal" in names:
            from flexarm.spatial.optimal import check_plan, optimise

            check_plan(arm, peak_speed, opt.knots, opt.maxiter, max_residual=opt.max_residual)
        trajectory_stride(dt, rate)
        stem0 = source.stem
        runs = {}
        plans: dict[str, Any] = {}

        def report(info: dict[str, Any]) -> None:
            _iteration_line(f"optimal {info['bound']:>12}", info)

        family: dict[str, dict[str, float]] = {}
        with _progress() as factory:
            for name in names:
                if name == "optimal" and opt.robust_stiffness > 0:
                    from flexarm.spatial.optimal import detune, optimise_robust

                    r_s, zeta = opt.robust_stiffness, a.damping_ratio
                    plants = [("nominal", arm, zeta)] + [
                        (f"stiffness x{f:g}", detune(arm, f), zeta) for f in (1 - r_s, 1 + r_s)
                    ]
                    robust = optimise_robust(
                        plants, task, q0, nominal=False, knots=opt.knots, dt=dt,
                        limits=limits, max_residual=opt.max_residual, peak_speed=peak_speed,
                        maxiter=opt.maxiter, progress=report,
                    )  # fmt: skip
                    plans[name], family = robust.plan, robust.table
                    runs[name] = plans[name].result
                    continue
                if name == "optimal":
                    plans[name] = optimise(
                        arm, task, q0, peak_speed, knots=opt.knots, dt=dt,
                        damping_ratio=a.damping_ratio, limits=limits, maxiter=opt.maxiter,
                        max_residual=opt.max_residual, progress=report,
                    )  # fmt: skip
                    runs[name] = plans[name].result
                    continue
                runs[name] = simulate(
                    arm, task, name, q0=q0, dt=dt, damping_ratio=a.damping_ratio,
                    progress=factory(f"{stem0}: {name}"), limits=limits, scheme=model.run.scheme,
                )  # fmt: skip
        out.mkdir(parents=True, exist_ok=True)
        summaries = {
            name: plans[name].summary() if name in plans else r.summary()
            for name, r in runs.items()
        }
        if family:  # the robust plan on each arm it was made for [m]
            summaries["optimal"].update(
                robust_members=list(family),
                robust_locked_residual=[v["robust_locked_residual"] for v in family.values()],
                robust_pseudoinverse_locked_residual=[
                    v["pseudoinverse_locked_residual"] for v in family.values()
                ],
            )
        written = []
        for name, r in runs.items():
            stem = f"{stem0}-{name}"
            written.append(save_summary(summaries[name], out / f"{stem}.json"))  # strict JSON
            written.append(save_run(r, src, out / f"{stem}.nc"))  # flexarm replay reads it
            if name in plans and not plans[name].feasible:  # never given as a solution
                err_console.print(
                    f"[yellow]{name}:[/] the plan is infeasible ({escape(plans[name].violated)}); "
                    "no trajectory written",
                    soft_wrap=True,
                )
            elif r.status == "completed":
                traj = spatial_trajectory(r, rate, arm.joint_names, arm.prismatic)
                dest = out / f"{stem}-trajectory{tr.FORMATS[fmt]}"
                written.append(tr.save(traj, dest, fmt))
            else:  # a controller should not be given a motion that stopped early
                err_console.print(
                    f"[yellow]{name}:[/] {escape(r.reason)}; no trajectory written",
                    soft_wrap=True,
                )
            if figures:
                from flexarm.plotting import save_figure
                from flexarm.spatial.plotting import plot_snapshots_3d

                psi = np.hstack([r.q, r.phi])
                fig = plot_snapshots_3d(arm, r.time, psi, title=f"{stem0}: {name}")
                written.append(save_figure(fig, out / "figures" / f"{stem}-snapshots.png"))
        lines = verdict_lines(summaries, {name: r.reason for name, r in runs.items()})
        for label, v in family.items():  # the robust plan on each arm it was made for
            lines.append(
                f"optimal on the {label} arm: locked residual "
                f"{1e3 * v['robust_locked_residual']:.3g} mm (pseudoinverse "
                f"{1e3 * v['pseudoinverse_locked_residual']:.3g} mm)"
            )
        for line in lines:
            console.print(escape(line), soft_wrap=True)
        console.print(
            f"wrote {len(written)} files to {escape(str(out))} "
            f"(runs .nc, summaries .json, trajectories at {rate:g} Hz"
            f"{', figures' if figures else ''})",
            soft_wrap=True,
        )


@app.command("compile", short_help="Compile the kernels ahead of time (opt-in).")
def compile_kernels(
    out: Annotated[
        Path | None,
        typer.Option(
            "--out",
            help="directory of the module (default: the installed package, where runs find it)",
        ),
    ] = None,
) -> None:
    """Compile the kernels ahead of time (opt-in; a few minutes), for this CPU architecture.

    Without it the kernels compile on a first run into numba's cache.  The module is built for
    the architecture's portable baseline CPU, so it can be copied to any machine of that
    architecture; a module that does not fit the machine is refused with a warning.
    """
    import time

    _prefer_compiled()  # under auto on a cold cache a process would not compile
    from flexarm import _aot, _compile

    target = out if out is not None else Path(__file__).resolve().parent
    err_console.print(
        f"flexarm: compiling the kernels ahead of time for {_aot.portable_cpu()} "
        f"into {escape(str(target))} (a few minutes)",
        soft_wrap=True,
    )
    t0 = time.perf_counter()
    path = _compile.build(target, say=lambda s: err_console.print(escape(s), soft_wrap=True))
    console.print(f"wrote {escape(str(path))} in {time.perf_counter() - t0:.0f} s", soft_wrap=True)


if __name__ == "__main__":  # pragma: no cover
    main()  # exits through typer; main() itself returns None
    sys.exit()
