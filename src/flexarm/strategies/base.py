"""The strategy contract: what a redundancy-resolution strategy sees and returns.

A strategy chooses only the self-motion ``eps1`` of eq. (3); the caller forms
``q'' = J^+ (x''_d - J' q') + N eps1`` with ``N = I - J^+ J`` in one place, so no strategy can
move the nominal end-effector.  Strategies do not know which time-stepping scheme calls them:
the scheme describes itself through ``qd_base`` and ``qd_gain``, the affine map from this
step's joint acceleration to the joint velocity it produces,
``q'_new = qd_base + qd_gain q''`` (for the paper's scheme, eq. (30)-(31):
``qd_base = (q_{n-1} - q_{n-2}) / dt`` and ``qd_gain = 3 dt / 2``).
"""

from __future__ import annotations

import abc
import collections
import functools
import math
from collections.abc import Mapping
from dataclasses import dataclass, fields
from typing import Any, ClassVar, NamedTuple

import numpy as np

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.strategies.diagnostics import (  # noqa: F401 - re-exported
    DIAGNOSTIC_KEYS,
    EPS1_NORM,
    NORM_Q,
    RANK_Q,
    RESIDUAL,
    Diagnostic,
)


class StepContext(NamedTuple):
    """Everything a strategy may use at one step (arrays in SI units).

    Attributes:
        t: time [s].
        q, qd: joint positions [rad] and rates [rad/s], (n_R,).
        phi, phid: flexural coordinates [m] and rates [m/s], (n_F,).
        J: rigid Jacobian, (m, n_R) [m/rad]; J_pinv: its pseudo-inverse (n_R, m);
        N: null-space projector I - J^+ J, (n_R, n_R).
        qdd_p: particular joint acceleration J^+ (x''_d - J' q'), (n_R,) [rad/s^2].
        D, U, G, M, C, K: the blocks of eqs. (5)-(8).
        f: flexible component of the nonlinear force, (n_F,); tau_R: rigid component, (n_R,).
        P: mass-normalised mode matrix (P^T M P = I), (n_F, n_F); omega: (n_F,) [rad/s].
        eta, etad: modal coordinates and rates, eq. (11), (n_F,).
        A: P^T G N, eq. (21), (n_F, n_R).
        qd_base, qd_gain: the scheme's velocity map q'_new = qd_base + qd_gain q''.
        model: the :class:`~flexarm.model.ArmModel` the step was evaluated on.
        motion_end: when the task's commanded motion ends [s] (inf: not known).
        Apv: the partial velocities the strategies read besides J, as
            :class:`StepArrays` carries them (a spatial arm's: row 0 the joints' axes, row 1
            the tip's ``J_v``, (2, 3, n)); None: the planar chain's, from ``model``.
    """

    t: float
    q: FloatArray
    qd: FloatArray
    phi: FloatArray
    phid: FloatArray
    J: FloatArray
    J_pinv: FloatArray
    N: FloatArray
    qdd_p: FloatArray
    D: FloatArray
    U: FloatArray
    G: FloatArray
    M: FloatArray
    C: FloatArray
    K: FloatArray
    f: FloatArray
    tau_R: FloatArray
    P: FloatArray
    omega: FloatArray
    eta: FloatArray
    etad: FloatArray
    A: FloatArray
    qd_base: FloatArray
    qd_gain: float
    model: Any = None
    motion_end: float = math.inf
    Apv: FloatArray | None = None

    def mass_matrix(self) -> FloatArray:
        """The system mass matrix M_s of eq. (4) from the blocks D, U, G, M."""
        return np.block([[self.D, self.U], [self.G, self.M]])

    def partial_velocities(self) -> FloatArray:
        """``Apv``: the context's own, else the planar chain's at ``(q, phi)``."""
        if self.Apv is not None:
            return self.Apv
        from flexarm.kinematics import chain

        psi = np.concatenate((self.q, self.phi))
        return chain(self.model, psi, np.zeros_like(psi)).A


class StepArrays(NamedTuple):
    """What a compiled strategy kernel reads at one step (arrays in SI units).

    Every kernel takes ``(params, model, st, diag, ar)`` with ``st`` this tuple, so one call
    serves every strategy: the compiled loop's (:func:`flexarm.step.evaluate`) and the
    Python-level :meth:`Strategy.self_motion`.

    Attributes:
        t: time [s].
        q, qd: joint positions [rad] and rates [rad/s], (n_R,).
        d, dd: flexural coordinates [m] and rates [m/s], (n_F,).
        J, Jp, N: J (2, n_R), J^+ (n_R, 2), N = I - J^+ J (n_R, n_R).
        qdd_p: J^+ (x''_c - J' q'), (n_R,) [rad/s^2].
        Ms: the system mass matrix M_s of eq. (4), (n, n); f: f of eq. (6), (n_F,).
        qd_base, qd_gain: the scheme's velocity map q'_new = qd_base + qd_gain q''.
        Apv: the chain's partial velocities (:func:`flexarm.kinematics.chain`).
    """

    t: float
    q: FloatArray
    qd: FloatArray
    d: FloatArray
    dd: FloatArray
    J: FloatArray
    Jp: FloatArray
    N: FloatArray
    qdd_p: FloatArray
    Ms: FloatArray
    f: FloatArray
    qd_base: FloatArray
    qd_gain: float
    Apv: FloatArray


class SelfMotion(NamedTuple):
    """A strategy's answer: eps1 [rad/s^2] and its per-step diagnostics."""

    eps1: FloatArray
    diagnostics: dict[str, float]


Size = int | str


@dataclass(frozen=True, init=False)
class Layout:
    """The named slots of a strategy's parameter vector, stated once.

    Every vector starts with the slots every strategy has (:data:`COMMON`: the task's
    ``motion_end`` [s] and the strategy's ``null_damping`` [s]), then the strategy's own, in
    order.  A slot's size is 1, an int, or a product of named sizes (``"n_f"``, ``"n_q*n_d"``)
    given when the vector is packed.  :attr:`at` holds the offset of every slot that does not
    follow a slot of variable size: the compiled kernel reads ``params[at.xi_c]`` (numba
    freezes the global NamedTuple into constants), :meth:`pack` writes the vector and
    :meth:`slices` tells a caller (the optimiser) where a slot lies.

    Args:
        *slots: slot names (size 1) or ``(name, size)`` pairs.
    """

    slots: tuple[tuple[str, Size], ...]

    def __init__(self, *slots: str | tuple[str, Size]) -> None:
        own = tuple((s, 1) if isinstance(s, str) else (s[0], s[1]) for s in slots)
        object.__setattr__(self, "slots", (("motion_end", 1), ("null_damping", 1), *own))

    @functools.cached_property
    def at(self) -> Any:
        """The fixed offsets by slot name (a NamedTuple), up to the first after a variable slot."""
        names: list[str] = []
        offsets: list[int] = []
        o = 0
        for name, size in self.slots:
            names.append(name)
            offsets.append(o)
            if not isinstance(size, int):
                break
            o += size
        return collections.namedtuple("Offsets", names)._make(offsets)  # type: ignore[attr-defined]

    def slices(self, **sizes: int) -> dict[str, slice]:
        """Where each slot lies, for the named sizes (``n_q``, ``n_f``, ...)."""
        out: dict[str, slice] = {}
        o = 0
        for name, size in self.slots:
            n = size if isinstance(size, int) else math.prod(sizes[k] for k in size.split("*"))
            out[name] = slice(o, o + n)
            o += n
        return out

    def pack(self, values: Mapping[str, Any], **sizes: int) -> FloatArray:
        """The parameter vector, each slot's value in order.

        A value is a number (broadcast to the slot's size), a bool (0 / 1), None (NaN: the
        kernel's default) or a sequence of the slot's size.
        """
        where = self.slices(**sizes)
        out = np.empty(max((s.stop for s in where.values()), default=0))
        for name, sl in where.items():
            value = values[name]
            v = np.asarray(math.nan if value is None else value, dtype=float).ravel()
            if v.size == 1:
                v = np.full(sl.stop - sl.start, v[0])
            if v.size != sl.stop - sl.start:
                raise ValueError(f"parameter slot {name!r} has {v.size} values, expected {sl}")
            out[sl] = v
        return out


#: The slots every strategy's parameter vector starts with (:class:`Layout`).
COMMON = Layout().at


@dataclass(frozen=True)
class Strategy(abc.ABC):
    """Chooses the self-motion eps1 of eq. (3); the projection N is applied by the caller.

    Implementers: a frozen dataclass whose fields are the parameters (validated in
    ``__post_init__``), a ``name`` ClassVar (the key in configs, the CLI and sweeps) and
    :meth:`self_motion`.  For strategies with ``uses_eps2``, the simulator checks whether eps2
    had any effect (Q = 0 at every step) and reports it once per run.

    Attributes:
        null_damping: null-space velocity damping, a time constant T [s] (0: off), for every
            strategy: ``eps1 - q' / T`` replaces the strategy's eps1, so that after projection
            the self-motion velocity ``N q'`` decays with T wherever the strategy itself does
            not drive it.  It stops the self-motion when the task does (docs/strategies.md).
    """

    null_damping: float = 0.0

    name: ClassVar[str]
    description: ClassVar[str] = ""
    #: True for strategies whose result depends on eps2 (the run checks Q = 0 for them).
    uses_eps2: ClassVar[bool] = False
    #: Code of the compiled kernel (:mod:`flexarm.strategies.kernels`); None: the strategy
    #: is Python (its ``self_motion`` runs in a Python-driven loop over the compiled kernels).
    kernel_code: ClassVar[int | None] = None
    #: The compiled kernel ``kernel(params, model, st, diag, ar) -> eps1`` (:class:`StepArrays`);
    #: None for a Python strategy.
    kernel: ClassVar[Any] = None
    #: The per-step diagnostics the strategy fills, in the order of its kernel's ``diag``.
    diagnostics: ClassVar[tuple[Diagnostic, ...]] = ()
    #: The named slots of the kernel's parameter vector (:class:`Layout`).
    layout: ClassVar[Layout] = Layout()

    @property
    def compiled(self) -> bool:
        """True if the strategy runs inside the compiled time loop."""
        return self.kernel is not None

    def slot_values(self, n_q: int, n_f: int) -> dict[str, Any]:
        """The value of each of the strategy's own slots (override for computed slots).

        By default the dataclass field of the slot's name (:meth:`Layout.pack` turns it into
        floats).
        """
        return {name: getattr(self, name) for name, _ in self.layout.slots[2:]}

    def slot_sizes(self, n_q: int, n_f: int) -> dict[str, int]:
        """The named sizes of the layout's variable slots (``n_q``, ``n_f``; override for more)."""
        return {"n_q": n_q, "n_f": n_f}

    def packed_params(self, n_q: int, n_f: int, motion_end: float = math.inf) -> FloatArray:
        """What the kernel reads: the :attr:`layout`'s slots packed, the common ones first.

        ``motion_end`` [s] is when the task's commanded motion ends (inf: not known; the runner
        passes the task's), ``null_damping`` [s] the strategy's (0: off).
        """
        check_positive("null_damping", self.null_damping, allow_zero=True)
        values = {
            "motion_end": float(motion_end),
            "null_damping": float(self.null_damping),
            **self.slot_values(n_q, n_f),
        }
        return self.layout.pack(values, **self.slot_sizes(n_q, n_f))

    def self_motion(self, step: StepContext) -> SelfMotion:
        """Return eps1 [rad/s^2] and diagnostics for the current step.

        A compiled strategy needs no override: this calls its kernel with the parameters and
        arrays the compiled loop passes it (the motion end from ``step.motion_end``), but
        without ``null_damping`` (the callers, :func:`flexarm.step.resolve` and the
        Python-driven loop, apply it).  A Python strategy (``kernel`` None) must override it.
        """
        if self.kernel is None:
            raise NotImplementedError(
                f"strategy {self.name!r} has no compiled kernel: it must define self_motion"
            )
        from flexarm._linalg import arena

        c = np.ascontiguousarray
        q, qd, d, dd = (c(x, dtype=np.float64) for x in (step.q, step.qd, step.phi, step.phid))
        n_q, n_f = q.shape[0], d.shape[0]
        params = self.packed_params(n_q, n_f, float(step.motion_end))  # the loop's layout
        params[COMMON.null_damping] = 0.0  # off here
        Apv = step.partial_velocities()  # weighted's mode weights
        st = StepArrays(
            float(step.t),
            q,
            qd,
            d,
            dd,
            c(step.J),
            c(step.J_pinv),
            c(step.N),
            c(step.qdd_p),
            c(step.mass_matrix()),
            c(step.f),
            c(step.qd_base, dtype=np.float64),
            float(step.qd_gain),
            Apv,
        )
        diag = np.zeros(len(self.diagnostics))
        eps1 = np.array(type(self).kernel(params, step.model, st, diag, arena(0)), dtype=float)
        names = [dg.name for dg in self.diagnostics]
        return SelfMotion(eps1, {k: float(v) for k, v in zip(names, diag, strict=True)})

    def bind(self, n_q: int, n_f: int) -> None:  # noqa: B027 - optional hook
        """Check the parameters against the arm's sizes (override when needed)."""

    def params(self) -> dict[str, Any]:
        """The parameters as plain values (for results and reports)."""
        out: dict[str, Any] = {}
        for f_ in fields(self):
            v = getattr(self, f_.name)
            out[f_.name] = list(v) if isinstance(v, tuple) else v
        return out


_REGISTRY: dict[str, type[Strategy]] = {}


def register(cls: type[Strategy]) -> type[Strategy]:
    """Class decorator: register a strategy under ``cls.name``."""
    _REGISTRY[cls.name] = cls
    return cls


def available() -> dict[str, type[Strategy]]:
    """Registered strategies by name."""
    return dict(_REGISTRY)


def strategy_class(name: str, params: Mapping[str, Any] | None = None) -> type[Strategy]:
    """The registered class of strategy ``name``, its parameter names checked (not the values).

    Raises:
        InvalidConfig: unknown name (the message lists the valid names) or unknown parameter
            (the message lists the valid parameters).
    """
    import difflib

    if name not in _REGISTRY:
        close = difflib.get_close_matches(name, list(_REGISTRY), n=1)
        hint = f" (did you mean {close[0]!r}?)" if close else ""
        raise InvalidConfig(
            f"strategy.name {name!r} is not a strategy{hint}; "
            f"valid: {', '.join(sorted(_REGISTRY))}",
            "strategy.name",
            name,
        )
    cls = _REGISTRY[name]
    # the strategy's own parameters first, the common null_damping last
    valid = sorted((f_.name for f_ in fields(cls)), key=lambda k: k == "null_damping")
    for key, value in (params or {}).items():
        if key not in valid:
            close = difflib.get_close_matches(key, valid, n=1)
            hint = f" (did you mean {close[0]!r}?)" if close else ""
            raise InvalidConfig(
                f"strategy.{key} is not a parameter of strategy {name!r}{hint}; "
                f"valid: {', '.join(valid)}",
                f"strategy.{key}",
                value,
            )
    return cls


def make(name: str, params: Mapping[str, Any] | None = None) -> Strategy:
    """Build a registered strategy from its name and parameters.

    Raises:
        InvalidConfig: unknown name or parameter (:func:`strategy_class`), or an invalid
            parameter value.
    """
    cls = strategy_class(name, params)
    kw: dict[str, Any] = {
        k: tuple(v) if isinstance(v, list) else v for k, v in (params or {}).items()
    }
    return cls(**kw)


def strategy_rows() -> list[tuple[str, str, str, str]]:
    """``(name, parameters with defaults, what it does, loop)`` of every registered strategy.

    ``flexarm strategies`` prints them and docs/cli.md holds them (a test checks it).
    """
    rows = []
    for name, cls in sorted(_REGISTRY.items()):
        params = ", ".join(f"{f.name}={f.default!r}" for f in fields(cls))
        loop = "compiled" if cls.kernel is not None else "Python-driven"
        rows.append((name, params or "-", cls.description, loop))
    return rows


def strategies_markdown() -> str:
    """The table of :func:`strategy_rows` as Markdown (docs/cli.md, ``flexarm strategies``)."""
    lines = ["| name | parameters (default) | what it does | loop |", "|---|---|---|---|"]
    lines += [f"| `{n}` | `{p}` | {d} | {lp} |" for n, p, d, lp in strategy_rows()]
    return "\n".join(lines)


def applicable_params(name: str, params: Mapping[str, Any]) -> dict[str, Any]:
    """The entries of ``params`` that strategy ``name`` takes.

    Used when a config's strategy is swapped (``--strategy``, the reproduce cases): ``xi_c``
    carries over from ``vibration_mobility`` to ``vibration`` but not to ``pseudoinverse``.
    An unregistered name keeps every entry, so that :func:`make` reports the unknown name.
    """
    if name not in _REGISTRY:
        return dict(params)
    valid = {f_.name for f_ in fields(_REGISTRY[name])}
    return {k: v for k, v in params.items() if k in valid}


def swap(table: Mapping[str, Any], name: str) -> dict[str, Any]:
    """A model file's ``[strategy]`` table with the strategy swapped to ``name``.

    The parameters that ``name`` takes are carried over (:func:`applicable_params`), the rest
    dropped: ``--strategy``, the reproduce cases, compare and sweeps all swap this way.
    """
    params = {k: v for k, v in table.items() if k != "name"}
    return {"name": name, **applicable_params(name, params)}


def check_positive(name: str, value: Any, allow_zero: bool = False) -> None:
    """Raise InvalidConfig unless ``value`` is a finite number > 0 (or >= 0)."""
    ok = isinstance(value, int | float) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (value >= 0 if allow_zero else value > 0)
    if not ok:
        rel = ">= 0" if allow_zero else "> 0"
        raise InvalidConfig(
            f"strategy.{name} must be a finite number {rel}, got {value!r}",
            f"strategy.{name}",
            value,
        )


def check_numbers(name: str, values: Any) -> None:
    """Raise InvalidConfig unless ``values`` is a tuple of finite numbers (a list parameter).

    A long list is named by its size and its first bad entry, not printed whole.
    """

    def good(v: Any) -> bool:
        return isinstance(v, int | float) and not isinstance(v, bool) and math.isfinite(v)

    if isinstance(values, tuple) and all(good(v) for v in values):
        return
    shown: Any = values
    if isinstance(values, tuple) and len(values) > 8:
        bad = next(v for v in values if not good(v))
        shown = f"{len(values)} values, one of them {bad!r}"
    raise InvalidConfig(
        f"strategy.{name} must be a list of finite numbers, got {shown}",
        f"strategy.{name}",
        values if not isinstance(shown, str) else len(values),
    )


__all__ = [
    "COMMON",
    "DIAGNOSTIC_KEYS",
    "Diagnostic",
    "Layout",
    "applicable_params",
    "SelfMotion",
    "StepArrays",
    "StepContext",
    "Strategy",
    "available",
    "check_numbers",
    "make",
    "register",
    "swap",
]
