"""The simulation result: an :class:`xarray.Dataset` with a fixed contract, and its files.

Everything downstream of the simulation core (metrics, plots, reports, the CLI) reads ONLY a
:class:`Result`, i.e. a dataset obeying the contract written down in ``docs/results.md``:
coordinates ``time`` [s], ``joint``, ``flex``, ``mode``, ``flink``, ``xy``, ``point``; data
variables such as ``q`` [rad], ``deflection_ee`` [m], ``tau`` [N m]; and run attributes such as
``dt`` [s], ``motion_end`` [s], ``status``.

Files are written atomically: the bytes go to a temporary file in the destination directory
which is renamed over the destination only once it is complete (:func:`atomic_path`).  A reader
therefore sees either the old file or the new one, never a half-written one, also when the
writer raises midway.

This module imports neither matplotlib nor the simulation core: a Result holds data and computes
nothing; the derived outputs come from the callback the runner hands it (:mod:`flexarm.outputs`).
xarray and pandas are imported where a dataset or a table is made, so a run and its summary
load neither.
"""

from __future__ import annotations

import json
import math
import os
import re
from collections.abc import Callable, Mapping
from pathlib import Path
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from flexarm._io import atomic_path, atomic_write
from flexarm.exceptions import FlexarmError

if TYPE_CHECKING:
    from collections.abc import Sequence

    import pandas as pd
    import xarray as xr

    from flexarm.model import BuiltArm

#: A per-step diagnostic a strategy declares: ``(name, units, long_name)``
#: (:class:`flexarm.strategies.base.Diagnostic`).
Diagnostic = tuple[str, str, str]

__all__ = [
    "COORDS",
    "GROUPS",
    "Coords",
    "OPTIONAL_ATTRS",
    "REQUIRED_ATTRS",
    "SCHEMA",
    "STATUSES",
    "Var",
    "VAR_DIMS",
    "Result",
    "csv_columns",
]

#: Coordinates every result must have.
COORDS: tuple[str, ...] = ("time", "joint", "flex", "mode", "flink", "xy", "point")


class Var(NamedTuple):
    """One data variable of the result contract.

    Attributes:
        dims: dimensions after ``time``.
        units: unit (the same in NetCDF, CSV and docs).
        long_name: description.
        csv: CSV column template (``{joint}``, ``{flex}``, ``{flink}``, ``{xy}`` filled from the
            coordinate), or ``""`` for a variable that is not in the CSV.
        group: who fills it: ``state`` (the time loop), ``diagnostic`` (a strategy: NaN if
            the run's strategy does not declare it), or an output group of
            :mod:`flexarm.outputs` (:data:`GROUPS`).
    """

    dims: tuple[str, ...]
    units: str
    long_name: str
    csv: str
    group: str


#: THE schema of a Result: every data variable, its dimensions, unit, description, CSV column
#: and origin.  docs/results.md is checked against this table; a strategy's own diagnostics are
#: added to it per run (any (time,) variable a strategy declares reaches NetCDF and CSV).
SCHEMA: dict[str, Var] = {
    "q": Var(("joint",), "rad", "joint angle", "q{joint}_rad", "state"),
    "qd": Var(("joint",), "rad/s", "joint rate", "qd{joint}_rad_s", "state"),
    "qdd": Var(("joint",), "rad/s^2", "joint acceleration", "qdd{joint}_rad_s2", "state"),
    "phi": Var(("flex",), "m", "flexural coordinate", "phi_{flex}_m", "state"),
    "phid": Var(("flex",), "m/s", "flexural rate", "", "state"),
    "xdd_cmd": Var(("xy",), "m/s^2", "commanded end-effector acceleration", "", "state"),
    "eta": Var(("mode",), "kg^0.5 m", "modal coordinate", "", "modal"),
    "etad": Var(("mode",), "kg^0.5 m/s", "modal rate", "", "modal"),
    "omega": Var(("mode",), "rad/s", "natural frequency, joints locked", "", "modal"),
    "tip_deflection": Var(
        ("flink",),
        "m",
        "tip deflection of the flexible link in its frame",
        "tip_defl_link{flink}_m",
        "kinematics",
    ),
    "tip_axial": Var(
        ("flink",),
        "m",
        "axial tip displacement of the flexible link in its frame (foreshortening, <= 0)",
        "tip_axial_link{flink}_m",
        "kinematics",
    ),
    "x_nominal": Var(
        ("xy",), "m", "nominal (rigid) end-effector position", "{xy}_nom_m", "kinematics"
    ),
    "x_actual": Var(
        ("xy",), "m", "actual (deformed) end-effector position", "{xy}_act_m", "kinematics"
    ),
    "x_desired": Var(("xy",), "m", "desired end-effector position", "{xy}_des_m", "kinematics"),
    "xd_nominal": Var(("xy",), "m/s", "nominal end-effector velocity", "", "kinematics"),
    "xd_desired": Var(("xy",), "m/s", "desired end-effector velocity", "", "kinematics"),
    "deflection_ee": Var(
        ("xy",), "m", "end-effector vibration (actual - nominal)", "ee_defl_{xy}_m", "kinematics"
    ),
    "err_nominal": Var((), "m", "nominal tracking error", "err_nom_m", "kinematics"),
    "err_actual": Var((), "m", "actual tracking error", "err_act_m", "kinematics"),
    "tau": Var(("joint",), "N m", "joint torque, eq. (10)", "tau{joint}_Nm", "torques"),
    "manipulability": Var(
        (), "m^2", "manipulability sqrt(det(J J^T))", "manipulability_m2", "jacobian"
    ),
    "sigma_min": Var((), "m/rad", "smallest singular value of J", "sigma_min_m_rad", "jacobian"),
    "sigma_max": Var((), "m/rad", "largest singular value of J", "sigma_max_m_rad", "jacobian"),
    "coupling": Var(
        (), "kg^0.5 m", "weakest singular value of P^T G Z (|P^T G n|)", "coupling_kg05_m", "modal"
    ),
    "rank_A": Var((), "1", "numerical rank of A = P^T G N", "rank_A", "modal"),
    "norm_A": Var((), "kg^0.5 m", "spectral norm of A", "norm_A_kg05_m", "modal"),
    "rank_Q": Var((), "1", "numerical rank of Q, eq. (31)", "rank_Q", "diagnostic"),
    "norm_Q": Var(
        (),
        "s",
        "spectral norm of Q, eq. (31)",
        "norm_Q_s",
        "diagnostic",
    ),
    "residual": Var(
        (),
        "kg^0.5 m/s^2",
        "least-squares residual |A eps1 - b|",
        "residual_kg05_m_s2",
        "diagnostic",
    ),
    "eps1_norm": Var((), "rad/s^2", "norm of eps1", "eps1_norm_rad_s2", "diagnostic"),
    "arm_nominal": Var(("point", "xy"), "m", "nominal arm centreline", "", "centrelines"),
    "arm_deformed": Var(("point", "xy"), "m", "deformed arm centreline", "", "centrelines"),
}

#: The output groups of :mod:`flexarm.outputs`, in the order they are computed: the
#: variables of :data:`SCHEMA` whose ``group`` is one of them are derived from the states.
GROUPS: tuple[str, ...] = ("kinematics", "torques", "modal", "jacobian", "centrelines")

#: Variables of :data:`SCHEMA` that a dataset may lack (results written before they existed);
#: :class:`Result` fills them with NaN.
OPTIONAL_VARS: tuple[str, ...] = ("xdd_cmd", "tip_axial")

#: Required data variables and their dimensions (the contract), from :data:`SCHEMA`.
VAR_DIMS: dict[str, tuple[str, ...]] = {
    k: ("time", *v.dims) for k, v in SCHEMA.items() if k not in OPTIONAL_VARS
}

#: Dataset attributes that must be present.
REQUIRED_ATTRS: tuple[str, ...] = (
    "strategy",
    "scheme",
    "dt",
    "t_end",
    "motion_end",
    "status",
    "stop_time",
    "stop_reason",
)

#: Dataset attributes that are filled with these defaults when absent (``None``: derived).
OPTIONAL_ATTRS: dict[str, Any] = {
    "strategy_params": "{}",
    "limit_exceeded": "",  # the first joint-limit violation, whether the run stopped there or not
    "eps2_ineffective": 0,
    "n_joints": None,  # len(joint)
    "n_flex": None,  # len(flex)
    "arm_name": "",
    "case_label": "",
    "config_toml": "",
    "flexarm_version": "",
    "wall_time_s": math.nan,
    "warnings": "[]",
    "joint_points": None,  # [] (no joint markers)
    "plan_status": "",  # "feasible" / "infeasible" for an optimal plan
    "plan_violation": "",
}

#: Allowed values of ``attrs["status"]``.
STATUSES: tuple[str, ...] = ("completed", "diverged", "limit exceeded")

_INT_ATTRS = ("eps2_ineffective", "n_joints", "n_flex")
_FLOAT_ATTRS = ("dt", "t_end", "motion_end", "stop_time", "wall_time_s")
_JSON_ATTRS = ("strategy_params", "warnings")


# --------------------------------------------------------------------------------------------
# atomic file writing
# --------------------------------------------------------------------------------------------
# --------------------------------------------------------------------------------------------
# attribute normalisation (Python types in memory, netCDF3-compatible types on disk)
# --------------------------------------------------------------------------------------------
def _py(value: Any) -> Any:
    """Convert numpy scalars / arrays (as read back from netCDF) to plain Python values."""
    if isinstance(value, np.ndarray):
        return [_py(v) for v in value.tolist()]
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, bytes):
        return value.decode("utf-8")
    return value


def _normalise_attrs(attrs: Mapping[str, Any], ds: xr.Dataset) -> dict[str, Any]:
    """Plain-Python, contract-typed copy of the dataset attributes with defaults filled in."""
    out = {k: _py(v) for k, v in attrs.items()}
    for key, default in OPTIONAL_ATTRS.items():
        if key not in out or out[key] is None:
            if key == "n_joints":
                default = int(ds.sizes.get("joint", 0))
            elif key == "n_flex":
                default = int(ds.sizes.get("flex", 0))
            elif key == "joint_points":
                default = []
            out[key] = default
    for key in _INT_ATTRS:
        out[key] = int(out[key])
    for key in _FLOAT_ATTRS:
        if key in out:
            v = out[key]
            out[key] = math.nan if v is None or v == "" else float(v)
    for key in _JSON_ATTRS:
        if not isinstance(out[key], str):
            out[key] = json.dumps(out[key])
    jp = out["joint_points"]
    if isinstance(jp, str):
        jp = json.loads(jp) if jp.strip() else []
    if isinstance(jp, int | float):
        jp = [jp]
    out["joint_points"] = [int(i) for i in jp]
    for key in ("strategy", "scheme", "status", "stop_reason", "arm_name", "case_label"):
        if key in out:
            out[key] = "" if out[key] is None else str(out[key])
    return out


def _nc3_attr(value: Any) -> Any:
    """Convert one attribute value to a type netCDF3 (scipy engine) can store."""
    value = _py(value)
    if value is None:
        return ""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, int | float | str):
        return value
    if isinstance(value, list | tuple):
        items = list(value)
        if items and all(isinstance(v, int | bool) for v in items):
            return np.asarray(items, dtype=np.int32)
        if items and all(isinstance(v, int | float) and not isinstance(v, bool) for v in items):
            return np.asarray(items, dtype=np.float64)
        return json.dumps(items)
    if isinstance(value, dict):
        return json.dumps(value)
    return str(value)


#: The attribute that lists the variables left out of a netCDF3 file for an empty dimension.
_EMPTY_ATTR = "flexarm_empty_variables"


def _nc3_ready(ds: xr.Dataset) -> xr.Dataset:
    """A copy of ``ds`` whose attributes, dtypes and dimensions netCDF3 can represent.

    netCDF3 has no empty dimension of fixed size (a length-0 dimension is read back as the
    unlimited one, and a second one breaks the reader): the variables on an empty dimension (a
    rigid arm's ``flex`` and ``mode`` variables) are left out and listed, with their dims and
    dtype, in the attribute ``flexarm_empty_variables``, from which :meth:`Result.load` makes
    them again.
    """
    out = ds.copy(deep=False)
    empty = {d for d, n in out.sizes.items() if n == 0}
    gone = {
        str(name): [list(map(str, var.dims)), var.dtype.str]
        for name, var in out.variables.items()
        if empty & set(var.dims)
    }
    if gone:
        out = out.drop_vars(list(gone))
        out.attrs[_EMPTY_ATTR] = json.dumps(gone)
    out.attrs = {k: _nc3_attr(v) for k, v in out.attrs.items()}
    for name in list(out.variables):
        var = out.variables[name]
        var.attrs = {k: _nc3_attr(v) for k, v in var.attrs.items()}
        if var.dtype == bool:
            out[name] = var.astype(np.int8) if name not in out.coords else var
    return out


# --------------------------------------------------------------------------------------------
# CSV columns
# --------------------------------------------------------------------------------------------
def _slug(label: Any) -> str:
    """Column-name-safe form of a coordinate label (``"link3.mode1"`` -> ``"link3_mode1"``)."""
    return re.sub(r"[^0-9A-Za-z]+", "_", str(label)).strip("_")


def csv_columns(ds: xr.Dataset) -> list[tuple[str, str, Any, str]]:
    """The CSV/DataFrame columns of a result dataset, in order, from :data:`SCHEMA`.

    Variables of the schema with a CSV template come first, in schema order; then every
    other ``(time,)`` variable of the dataset (a strategy's own diagnostics), named by the
    variable and its unit.

    Args:
        ds: a result dataset.

    Returns:
        ``(column, variable, selection, unit)`` tuples: the column name, the data variable it
        comes from, the ``.sel`` indexer (or ``None`` for (time,) variables) and the unit.
    """
    cols: list[tuple[str, str, Any, str]] = []
    for var, spec in SCHEMA.items():
        if not spec.csv or var not in ds.data_vars:
            continue
        if not spec.dims:
            cols.append((spec.csv, var, None, spec.units))
            continue
        dim = spec.dims[0]
        for label in ds[dim].values:
            lab = _py(label)
            cols.append((spec.csv.format(**{dim: _slug(lab)}), var, {dim: lab}, spec.units))
    for key in ds.data_vars:
        name = str(key)
        if name in SCHEMA or tuple(ds[name].dims) != ("time",):
            continue
        unit = str(ds[name].attrs.get("units", ""))
        suffix = _slug(unit) if unit not in ("", "1", "-") else ""
        cols.append((f"{name}_{suffix}" if suffix else name, name, None, unit))
    return cols


# --------------------------------------------------------------------------------------------
# Result
# --------------------------------------------------------------------------------------------
class Coords(NamedTuple):
    """The labels of a result's dimensions, as the runner gives them (no arm needed).

    Attributes:
        flex: a label per flexural coordinate (``"link3.mode1"``).
        flink: the 1-based number of each flexible link.
        joint_points: the indices along ``point`` of the joints, the tip last.
    """

    flex: tuple[str, ...]
    flink: tuple[int, ...]
    joint_points: tuple[int, ...]


#: ``derive(groups) -> {variable: array}``: the derived outputs of a run (:mod:`flexarm.outputs`).
Derive = Callable[[tuple[str, ...]], Mapping[str, np.ndarray]]


class Result:
    """A simulation result: its states, attributes and derived outputs; data, no computation.

    A Result is made either by the runner from a run's state arrays
    (:meth:`from_states`), or from a result dataset (``Result(ds)``, :meth:`load`).  Its
    arrays are read by name, ``result["q"]`` (NumPy, time first); the labelled
    :class:`xarray.Dataset` of the contract (``docs/results.md``) is built only when asked for
    (:attr:`ds`: save, plot).  The derived outputs of a run (:mod:`flexarm.outputs`) are
    computed by the callback the runner hands it, a group at a time, when one of their
    variables is first read; the variables of groups the run did not ask for are NaN.

    The constructor checks the dataset's contract (coordinates, data variables with their
    dimensions, required attributes, ``status`` value, increasing ``time``) and raises
    :class:`~flexarm.exceptions.FlexarmError` naming everything that is missing.  Attributes
    are normalised to plain Python types (``eps2_ineffective`` -> int, ``joint_points`` -> list
    of int, ``strategy_params`` / ``warnings`` -> JSON str) and optional attributes get their
    defaults (:data:`OPTIONAL_ATTRS`).  The caller's dataset is not modified.

    Args:
        ds: the result dataset.

    Raises:
        FlexarmError: the dataset does not satisfy the contract.
    """

    def __init__(self, ds: xr.Dataset) -> None:
        import xarray as xr  # imported where a dataset is needed: a run and its summary need none

        if not isinstance(ds, xr.Dataset):
            raise FlexarmError(f"Result needs an xarray.Dataset, got {type(ds).__name__}")
        missing_coords = [c for c in COORDS if c not in ds.coords]
        missing_vars = [v for v in VAR_DIMS if v not in ds.data_vars]
        missing_attrs = [a for a in REQUIRED_ATTRS if a not in ds.attrs]
        problems = []
        if missing_coords:
            problems.append("coordinate(s) " + ", ".join(map(repr, missing_coords)))
        if missing_vars:
            problems.append("data variable(s) " + ", ".join(map(repr, missing_vars)))
        if missing_attrs:
            problems.append("attribute(s) " + ", ".join(map(repr, missing_attrs)))
        if problems:
            raise FlexarmError("result dataset is missing required " + "; ".join(problems))
        wrong = [
            f"{v!r} has dims {tuple(ds[v].dims)}, expected {dims}"
            for v, dims in VAR_DIMS.items()
            if tuple(ds[v].dims) != dims
        ]
        if wrong:
            raise FlexarmError("result dataset has wrong dimensions: " + "; ".join(wrong))
        t = np.asarray(ds["time"].values, dtype=float)
        if t.ndim != 1 or (t.size > 1 and not np.all(np.diff(t) > 0)):
            raise FlexarmError("result coordinate 'time' must be 1-D and strictly increasing")
        status = str(_py(ds.attrs["status"]))
        if status not in STATUSES:
            raise FlexarmError(
                f"result attribute 'status' must be one of {STATUSES}, got {status!r}"
            )
        self._ds: xr.Dataset | None = ds.copy(deep=False)
        self._ds.attrs = _normalise_attrs(ds.attrs, ds)
        for name in OPTIONAL_VARS:
            if name not in self._ds.data_vars:
                spec = SCHEMA[name]
                shape = (ds.sizes["time"], *(ds.sizes[d] for d in spec.dims))
                self._ds[name] = (
                    ("time", *spec.dims),
                    np.full(shape, np.nan),
                    {"units": spec.units, "long_name": spec.long_name},
                )
        self._attrs: dict[str, Any] = self._ds.attrs
        self._time = np.asarray(ds["time"].values, dtype=float)
        self._values: dict[str, np.ndarray] = {}
        self._derive: Derive | None = None
        self._groups: tuple[str, ...] = ()
        self._defs: tuple[Diagnostic, ...] = ()
        self._coords: Coords | None = None
        #: The run's arm (:class:`flexarm.model.BuiltArm`), when the result comes from a run of
        #: this process; None for a result read from a file.
        self.built: BuiltArm | None = None

    @classmethod
    def from_states(
        cls,
        states: Mapping[str, np.ndarray],
        diagnostics: Mapping[str, np.ndarray],
        diagnostic_defs: Sequence[Diagnostic],
        attrs: Mapping[str, Any],
        coords: Coords,
        derive: Derive | None,
        groups: Sequence[str],
        built: BuiltArm | None = None,
    ) -> Result:
        """A Result from a run's stored states (what :func:`flexarm.runner.finish` makes).

        Status, time, the attributes and the states are there at once; a derived output of
        ``groups`` is computed by ``derive`` when one of its group's variables is first read,
        and the dataset is built when :attr:`ds` is first used.

        Args:
            states: ``time, q, qd, qdd, phi, phid, xdd_cmd``.
            diagnostics: the strategy's per-step diagnostics by name.
            diagnostic_defs: their declarations (units, long names).
            attrs: run attributes (:data:`REQUIRED_ATTRS`, :data:`OPTIONAL_ATTRS`); a value may
                be a callable without arguments, called when the attributes are first read
                (the TOML text of a config built in code: a dump costs about 0.1 ms, a
                third of the setup of a batch run).
            coords: the labels of the dimensions.
            derive: ``derive(groups) -> {variable: array}`` (None: no derived outputs).
            groups: the output groups ``derive`` may compute (:data:`GROUPS`).
            built: the run's arm (kept for the edges that draw or analyse it).
        """
        self = cls.__new__(cls)
        self._ds = None
        self._attrs = dict(attrs, joint_points=list(coords.joint_points))
        self._time = np.asarray(states["time"], dtype=float)
        self._values = {**states, **diagnostics}
        self._derive = derive
        self._groups = tuple(g for g in groups if derive is not None)
        self._defs = tuple(diagnostic_defs)
        self._coords = coords
        self.built = built
        return self

    def __getitem__(self, name: str) -> np.ndarray:
        """The variable ``name`` of the contract as a NumPy array, time first.

        A derived output is computed (its whole group) when first read; one of a group the
        run did not compute is NaN.  Reading does not build the dataset.

        Raises:
            KeyError: ``name`` is not a variable of this result.
        """
        if self._ds is not None:
            return np.asarray(self._ds[name].values)
        got = self._values.get(name)
        if got is not None:
            return got
        spec = SCHEMA.get(name)
        if spec is None:
            raise KeyError(f"{name!r} is not a variable of this result")
        if spec.group in self._groups:
            assert self._derive is not None
            self._values.update(self._derive((spec.group,)))
            self._groups = tuple(g for g in self._groups if g != spec.group)
            got = self._values.get(name)
            if got is not None:
                return got
        shape = (self._time.shape[0], *(self._size(d) for d in spec.dims))
        return np.full(shape, np.nan)

    def compute(self, groups: Sequence[str]) -> None:
        """Compute the derived output groups ``groups`` now, in one call of the run's derive.

        Reading a variable computes its group alone; a reader of several groups (a summary)
        asks for them together, so that they share their work (the torques and the modal
        group evaluate the dynamics once a row for both).  A group already computed, or one
        the run does not give, is skipped.
        """
        todo = tuple(g for g in self._groups if g in groups)
        if self._ds is None and todo:
            assert self._derive is not None
            self._values.update(self._derive(todo))
            self._groups = tuple(g for g in self._groups if g not in todo)

    def labels(self, dim: str) -> np.ndarray:
        """The labels of a dimension (``joint``: 1..n_R, ``flink``: the flexible links, ...)."""
        if self._ds is not None:
            return np.asarray(self._ds[dim].values)
        assert self._coords is not None
        c = self._coords
        return {
            "joint": np.arange(1, int(self._attrs["n_joints"]) + 1),
            "flex": np.array(c.flex, dtype=str),
            "mode": np.arange(1, len(c.flex) + 1),
            "flink": np.array(c.flink, dtype=int),
            "xy": np.array(["x", "y"]),
            "point": np.arange(int(c.joint_points[-1]) + 1 if c.joint_points else 0),
        }[dim]

    def _size(self, dim: str) -> int:
        return int(self.labels(dim).shape[0])

    def _build(self) -> xr.Dataset:
        import xarray as xr

        from flexarm._version import __version__

        self._settle()
        if self._groups:
            assert self._derive is not None
            self._values.update(self._derive(self._groups))
            self._groups = ()
        T = self._time.shape[0]
        coords = {
            "time": ("time", self._time, {"units": "s", "long_name": "time"}),
            **{d: (d, self.labels(d)) for d in COORDS if d != "time"},
        }
        schema = dict(SCHEMA)
        for dg_name, dg_units, dg_long in self._defs:
            if dg_name not in schema:
                schema[dg_name] = Var((), dg_units, dg_long, "", "diagnostic")
        data = {}
        for name, spec in schema.items():
            shape = (T, *(self._size(d) for d in spec.dims))
            arr = self._values.get(name)
            arr = np.full(shape, np.nan) if arr is None else np.asarray(arr).reshape(shape)
            data[name] = (
                ("time", *spec.dims),
                arr,
                {"units": spec.units, "long_name": spec.long_name},
            )
        attrs = dict(self._attrs, flexarm_version=__version__)
        ds = xr.Dataset(data, coords=coords, attrs=attrs)
        ds.attrs = _normalise_attrs(ds.attrs, ds)
        return ds

    # -- properties ---------------------------------------------------------------------------
    @property
    def ds(self) -> xr.Dataset:
        """The labelled dataset of the contract (attributes normalised); built on first use."""
        if self._ds is None:
            self._ds = self._build()
            self._attrs = self._ds.attrs
            self._values = {}
        return self._ds

    def annotate(self, **attrs: Any) -> None:
        """Add run attributes after the run (a study's verdict on it, e.g. ``plan_status``)."""
        self._settle()
        self._attrs.update(attrs)
        if self._ds is not None:
            self._ds.attrs.update(attrs)

    @property
    def attrs(self) -> Mapping[str, Any]:
        """The run's attributes (without building the dataset)."""
        self._settle()
        return self._attrs

    def _settle(self) -> None:
        """Replace the attributes given as callables by their values (see :meth:`from_states`)."""
        for key, value in self._attrs.items():
            if callable(value):
                self._attrs[key] = value()

    @property
    def time(self) -> np.ndarray:
        """Time samples [s], shape (T,)."""
        return self._time

    @property
    def status(self) -> str:
        """``"completed"``, ``"diverged"`` or ``"limit exceeded"``."""
        return str(self._attrs["status"])

    @property
    def stopped(self) -> bool:
        """True if the run ended before its end time (diverged or a joint limit exceeded)."""
        return self.status != "completed"

    @property
    def diverged(self) -> bool:
        """True if the run stopped early because it diverged."""
        return self.status == "diverged"

    @property
    def name(self) -> str:
        """Display name: ``case_label``, else ``strategy``, else ``"result"``."""
        a = self._attrs
        return str(a.get("case_label") or a.get("strategy") or "result")

    @property
    def motion_end(self) -> float:
        """Time the commanded motion stops [s]."""
        return float(self._attrs["motion_end"])

    @property
    def joint_points(self) -> list[int]:
        """Indices along ``point`` of the joints, tip last (may be empty)."""
        return [int(i) for i in self._attrs.get("joint_points", [])]

    def __repr__(self) -> str:
        return (
            f"Result(name={self.name!r}, status={self.status!r}, "
            f"steps={self._time.shape[0]}, joints={self._attrs.get('n_joints')})"
        )

    # -- tabular ------------------------------------------------------------------------------
    def to_dataframe(self) -> pd.DataFrame:
        """One row per time step with unit-suffixed columns (see ``docs/results.md``).

        Returns:
            DataFrame with column ``t_s`` [s] first, then :func:`csv_columns` order.
        """
        import pandas as pd

        ds = self.ds
        data: dict[str, np.ndarray] = {"t_s": self.time}
        for col, var, sel, _unit in csv_columns(ds):
            da = ds[var] if sel is None else ds[var].sel(sel)
            data[col] = np.asarray(da.values)
        return pd.DataFrame(data)

    def to_csv(self, path: str | os.PathLike[str]) -> Path:
        """Write :meth:`to_dataframe` as CSV, atomically.

        Args:
            path: destination ``.csv`` file; its directory must exist.

        Returns:
            The destination path.
        """
        return atomic_write(path, lambda tmp: self.to_dataframe().to_csv(tmp, index=False))

    def to_mat(self, path: str | os.PathLike[str]) -> Path:
        """Write the dataset as a MATLAB ``.mat`` file (``scipy.io.savemat``), atomically.

        Every data variable and coordinate becomes a MATLAB variable of the same name, time
        along the first dimension (``q`` is T x n_R, ``arm_deformed`` T x points x 2); the
        units and descriptions go into a struct ``units`` / ``long_names`` (one field per
        variable) and the run's attributes into a struct ``attrs``.  In MATLAB:
        ``r = load("paper-vibration.mat"); plot(r.time, r.q)``.

        Args:
            path: destination ``.mat`` file; its directory must exist.

        Returns:
            The destination path.
        """
        from scipy.io import savemat

        ds = _nc3_ready(self.ds)
        data: dict[str, Any] = {}
        units: dict[str, str] = {}
        names: dict[str, str] = {}
        for name, var in {**ds.coords, **ds.data_vars}.items():
            key = str(name)
            values = np.asarray(var.values)
            if values.dtype.kind in "US":
                values = np.asarray(values, dtype=object)
            data[key] = values
            units[key] = str(var.attrs.get("units", ""))
            names[key] = str(var.attrs.get("long_name", ""))
        data["units"] = units
        data["long_names"] = names
        data["attrs"] = {
            str(k): (v if isinstance(v, int | float | str) else str(v)) for k, v in ds.attrs.items()
        }
        options = {"long_field_names": True, "do_compression": True, "oned_as": "column"}
        return atomic_write(path, lambda tmp: savemat(tmp, data, **options))

    # -- files --------------------------------------------------------------------------------
    def to_netcdf(self, path: str | os.PathLike[str]) -> Path:
        """Write the dataset as netCDF3 (scipy engine), atomically.

        Bool attributes/variables become int, lists of numbers become int/float arrays, other
        containers become JSON strings; string coordinates (``flex``, ``xy``) are kept.

        Args:
            path: destination ``.nc`` file; its directory must exist.

        Returns:
            The destination path.
        """
        return atomic_write(path, lambda tmp: _nc3_ready(self.ds).to_netcdf(tmp, engine="scipy"))

    def save(self, out_dir: str | os.PathLike[str], stem: str) -> dict[str, Path]:
        """Write ``<stem>.nc`` and ``<stem>.csv`` into ``out_dir`` (created if missing).

        Both files are first written to temporary files; only when both are complete are they
        renamed into place, so a failure leaves any previous pair untouched.

        Args:
            out_dir: output directory.
            stem: file name without extension.

        Returns:
            ``{"nc": path, "csv": path}``.
        """
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        paths = {"nc": out / f"{stem}.nc", "csv": out / f"{stem}.csv"}
        with atomic_path(paths["nc"]) as tmp_nc, atomic_path(paths["csv"]) as tmp_csv:
            _nc3_ready(self.ds).to_netcdf(tmp_nc, engine="scipy")
            self.to_dataframe().to_csv(tmp_csv, index=False)
        return paths

    @classmethod
    def load(cls, path: str | os.PathLike[str]) -> Result:
        """Read a result written by :meth:`save` / :meth:`to_netcdf`.

        Args:
            path: a ``.nc`` file.

        Returns:
            The validated result (data loaded into memory, file closed).

        Raises:
            FlexarmError: the file does not exist, is not netCDF, or breaks the contract.
        """
        p = Path(path)
        if not p.is_file():
            raise FlexarmError(f"result file not found: {p}")
        with open(p, "rb") as fh:
            magic = fh.read(4)
        if magic[:3] != b"CDF":
            what = "a netCDF4 / HDF5 file" if magic == b"\x89HDF" else "not a netCDF file"
            raise FlexarmError(
                f"cannot read result file {p}: {what}; flexarm reads the netCDF3 .nc files it "
                "writes (flexarm run --out DIR, Result.save)"
            )
        import xarray as xr

        try:
            ds = xr.load_dataset(p, engine="scipy", decode_times=False, decode_timedelta=False)
        except Exception as exc:  # scipy raises TypeError/ValueError on non-netCDF input
            raise FlexarmError(f"cannot read result file {p}: {exc}") from exc
        gone = json.loads(str(ds.attrs.pop(_EMPTY_ATTR, "{}")))
        for name, (dims, dtype) in gone.items():  # the variables on an empty dimension
            shape = tuple(0 if d not in ds.sizes else ds.sizes[d] for d in dims)
            ds[name] = (tuple(dims), np.empty(shape, dtype=np.dtype(dtype)))
        for name in ds.variables:
            var = ds.variables[name]
            var.attrs = {k: _py(v) for k, v in var.attrs.items()}
        return cls(ds)


# --------------------------------------------------------------------------------------------
# documentation, from the schema
# --------------------------------------------------------------------------------------------
_ORIGIN = {
    "state": "the time loop",
    "diagnostic": "the strategy (NaN if it has none)",
}


def schema_markdown() -> str:
    """The data-variable and CSV tables of docs/results.md, written from :data:`SCHEMA`."""
    rows = ["| variable | dims | unit | meaning | filled by |", "|---|---|---|---|---|"]
    for name, v in SCHEMA.items():
        dims = ", ".join(("time", *v.dims))
        origin = _ORIGIN.get(v.group, f"output group `{v.group}`")
        meaning = v.long_name.replace("|", "\\|")
        rows.append(f"| `{name}` | ({dims}) | {v.units} | {meaning} | {origin} |")
    rows += ["", "| column | unit | source |", "|---|---|---|", "| `t_s` | s | `time` |"]
    labels = {"joint": "<j>", "flex": "<flex>", "flink": "<n>", "xy": "<xy>"}
    for name, v in SCHEMA.items():
        if v.csv:
            col = v.csv.format(**labels)
            rows.append(f"| `{col}` | {v.units} | `{name}` |")
    return "\n".join(rows) + "\n"
