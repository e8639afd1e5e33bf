"""Robust plans: ``flexarm optimal --robust KEY=REL,...``, a plan for a family of plants.

A plan of :mod:`flexarm.studies.optimal` is made for one plant; the stiffness, damping or
payload of the real arm are known only roughly.  Here the plan is optimised over an ensemble of
plants at once:

* **The ensemble** (:func:`members`): the nominal model file and the ``2^m`` corners of the
  ``m`` uncertain keys (at most :data:`MAX_KEYS`), each key at its low and its high factor.
  ``KEY=REL`` spreads a key by ``1 -+ REL`` of its nominal value; ``KEY=LO:HI`` multiplies it
  by ``LO`` and ``HI`` (``arm.links[2].damping_ratio=0.5:2``).  The keys are the model file's
  numeric keys as ``--set`` writes them (``arm.links[2].material.E``, ``arm.payload.mass``).
* **The problem** (:class:`Ensemble`, the same NLP as the nominal one): one plan, every member
  run with it.  The objective is the **mean** over the members of the normalised objective
  (each member's R^2 or RMS^2 over the *nominal* pseudo-inverse's); the residual cap is the
  **worst case**: every member's locked residual at most ``F`` times the nominal
  pseudo-inverse's; the speed bound holds on every member (the largest joint speed of any
  member in each window); the joint limits on every member (the worst in each window); the
  rest at the end on the nominal member.  The joint motion hardly depends on the plant (the
  task is the nominal, rigid end-effector), so the speed and rest constraints are the
  nominal's in all but name.
* **The report** (:func:`member_table`): the plan run on each member through the runner, its
  residual, RMS vibration, peak speed and torque, beside the pseudo-inverse's on the same
  member (and, from :func:`optimise_robust`, the nominal plan's: the price and the gain of
  robustness on the same ensemble).

The cost is one run per member for every run of the nominal problem.
"""

from __future__ import annotations

import itertools
import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import Any, Self

import numpy as np
import pandas as pd

from flexarm._types import FloatArray
from flexarm.config import apply_overrides, from_dict, to_dict, value_at
from flexarm.exceptions import FlexarmWarning, InvalidConfig
from flexarm.spec import Config
from flexarm.studies.optimal import (
    DEFAULT_KNOTS,
    DEFAULT_MAX_RESIDUAL,
    Evaluation,
    OptimalPlan,
    Shooter,
    optimise,
)

#: At most this many uncertain keys (2^4 corners and the nominal: 17 plants).
MAX_KEYS = 4


@dataclass(frozen=True)
class Spread:
    """One uncertain key: its path and its low and high factors on the nominal value."""

    key: str
    low: float
    high: float


def parse_spread(text: str) -> list[Spread]:
    """``KEY=REL[,KEY=LO:HI...]`` (``--robust``) as a list of :class:`Spread`.

    Raises:
        InvalidConfig: a malformed item, a factor that is not a finite number > 0, ``REL``
            outside (0, 1), ``LO > HI``, a key given twice, more than :data:`MAX_KEYS` keys.
    """
    out: list[Spread] = []
    for item in (p.strip() for p in str(text).split(",")):
        if not item:
            continue
        key, eq, raw = (s.strip() for s in item.partition("="))
        if not eq or not key or not raw:
            raise InvalidConfig(
                f"--robust item {item!r} must read KEY=REL or KEY=LO:HI, e.g. "
                "arm.links[2].material.E=0.05 or arm.links[2].damping_ratio=0.5:2",
                "robust",
                item,
            )
        try:
            nums = [float(v) for v in raw.split(":")]
        except ValueError:
            nums = []
        if len(nums) == 1 and math.isfinite(nums[0]) and 0 < nums[0] < 1:
            low, high = 1 - nums[0], 1 + nums[0]
        elif len(nums) == 2 and all(math.isfinite(v) and v > 0 for v in nums):
            low, high = nums
            if low > high:
                raise InvalidConfig(
                    f"--robust {key}: LO:HI needs LO <= HI, got {raw}", f"robust.{key}", raw
                )
        else:
            raise InvalidConfig(
                f"--robust {key}={raw}: REL must be a number in (0, 1) (the key varies by "
                "1 -+ REL), or LO:HI two factors > 0",
                f"robust.{key}",
                raw,
            )
        if any(s.key == key for s in out):
            raise InvalidConfig(f"--robust names {key} twice", f"robust.{key}", raw)
        out.append(Spread(key, low, high))
    if not out:
        raise InvalidConfig("--robust names no key", "robust", text)
    if len(out) > MAX_KEYS:
        raise InvalidConfig(
            f"--robust names {len(out)} keys; at most {MAX_KEYS} (2^{MAX_KEYS} corners)",
            "robust",
            text,
        )
    return out


def members(cfg: Config, spread: Sequence[Spread]) -> list[tuple[str, Config]]:
    """The ensemble: ``("nominal", cfg)`` and the ``2^m`` corners, each labelled by its factors.

    Raises:
        InvalidConfig: a key the model file does not hold as a number (naming it and what is
            there), a nominal value of 0 (a relative spread of it is 0), or a corner value the
            model file refuses (e.g. a damping ratio >= 1).
    """
    d = to_dict(cfg)
    nominal: dict[str, float] = {}
    for s in spread:
        v = value_at(d, s.key)
        if isinstance(v, bool) or not isinstance(v, int | float) or not math.isfinite(v):
            raise InvalidConfig(
                f"--robust {s.key}: not a number in the model file, got {v!r}", s.key, v
            )
        if v == 0:
            raise InvalidConfig(
                f"--robust {s.key}: its nominal value is 0, which a factor leaves at 0; set "
                f"a nominal value first (--set {s.key}=...)",
                s.key,
                v,
            )
        nominal[s.key] = float(v)
    out = [("nominal", cfg)]
    # a member's label names each key by its last part (E, damping_ratio, mass) when that is
    # unambiguous, so that tables at 80 columns keep it whole; the full key otherwise
    tails = [s.key.rsplit(".", 1)[-1] for s in spread]
    names = tails if len(set(tails)) == len(tails) else [s.key for s in spread]
    for corner in itertools.product(*[(s.low, s.high) for s in spread]):
        sets = [f"{s.key}={nominal[s.key] * f!r}" for s, f in zip(spread, corner, strict=True)]
        label = ", ".join(f"{n} x{f:g}" for n, f in zip(names, corner, strict=True))
        out.append((label, from_dict(apply_overrides(d, sets), source=cfg.source)))
    return out


def _combine(evs: Sequence[Evaluation]) -> Evaluation:
    """One evaluation of the ensemble: mean objectives, worst-case constraints (module doc)."""
    nominal = evs[0]
    return Evaluation(
        ok=all(e.ok for e in evs),
        res2=float(np.mean([e.res2 for e in evs])),
        locked=max(e.locked for e in evs),
        rms2=float(np.mean([e.rms2 for e in evs])),
        peak=max(e.peak for e in evs),
        windows=np.max(np.stack([e.windows for e in evs]), axis=0),
        rest=nominal.rest,
        limits=np.min(np.stack([e.limits for e in evs]), axis=0),
        tau2=float(np.mean([e.tau2 for e in evs])),
        speed_limits=np.min(np.stack([e.speed_limits for e in evs]), axis=0),
        torque_limits=np.min(np.stack([e.torque_limits for e in evs]), axis=0),
    )


class MemberRuns:
    """The runs of an ensemble: each run one run per member, combined (:func:`_combine`).

    ``members`` are shooters (:class:`~flexarm.studies.optimal.Runs`: the planar
    :class:`~flexarm.studies.optimal.Shooter` or the spatial one), the first the nominal
    plant's; ``labels`` name them.  :class:`Ensemble` (planar) and
    :class:`flexarm.spatial.optimal.SpatialEnsemble` add what the optimiser reads of the
    nominal member.
    """

    labels: list[str]
    members: list[Any]
    runs: int
    sim_time: float

    def close(self) -> None:
        """Stop every member's threads."""
        for m in self.members:
            m.close()

    def __enter__(self) -> Self:
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def measure_torque(self) -> None:
        """Every member measures its runs' mean square joint torque from now on."""
        for m in self.members:
            m.measure_torque()

    def _count(self, before: tuple[int, float]) -> None:
        self.runs += sum(m.runs for m in self.members) - before[0]
        self.sim_time += sum(m.sim_time for m in self.members) - before[1]

    def _totals(self) -> tuple[int, float]:
        return sum(m.runs for m in self.members), sum(m.sim_time for m in self.members)

    def evaluate(self, coefs: Sequence[FloatArray], rows: int | None = None) -> list[Evaluation]:
        """Every coefficient vector on every member; one combined Evaluation each."""
        before = self._totals()
        per = [m.evaluate(coefs, rows) for m in self.members]
        self._count(before)
        return [_combine(evs) for evs in zip(*per, strict=True)]

    def gradient_batch(self, c: FloatArray, h: float, rows: int | None = None) -> list[Evaluation]:
        """The forward-difference batch on every member, combined run by run."""
        before = self._totals()
        per = [m.gradient_batch(c, h, rows) for m in self.members]
        self._count(before)
        return [_combine(evs) for evs in zip(*per, strict=True)]


class Ensemble(MemberRuns, Shooter):
    """A :class:`~flexarm.studies.optimal.Shooter` over an ensemble of plants.

    The first member is the nominal plant: the plan's directions, horizon, rows and reference
    (the pseudo-inverse on the nominal plant, which normalises every member's objective and
    cap) are its.  Every run is one run per member, each member on its own threads
    (:class:`MemberRuns`).
    """

    #: what the optimiser reads of a shooter, taken from the nominal member
    _SHARED = (
        "cfg", "knots", "n_q", "n_f", "n_d", "motion_end", "basis", "template", "plan",
        "coefficients", "n_c", "dt", "k_end", "window", "rms_rows", "want_rms", "limits",
        "lim", "threads", "reference",
    )  # fmt: skip

    def __init__(
        self,
        plants: Sequence[tuple[str, Config]],
        knots: int = DEFAULT_KNOTS,
        threads: int | None = None,
        rms: bool = True,
    ) -> None:
        self.labels = [label for label, _ in plants]
        self.members = []
        try:
            for _, c in plants:
                self.members.append(Shooter(c, knots, threads, rms))
        except BaseException:
            self.close()
            raise
        for name in self._SHARED:
            setattr(self, name, getattr(self.members[0], name))
        self.runs = 0
        self.sim_time = 0.0


def member_table(
    plan_cfgs: dict[str, Config], plants: Sequence[tuple[str, Config]]
) -> pd.DataFrame:
    """Each plan (by name) and the pseudo-inverse run on each member: residual, RMS, speed, torque.

    One row per member; columns ``<name>_residual_mm``, ``<name>_locked_residual_mm``,
    ``<name>_rms_ee_mm``, ``<name>_peak_tau_Nm``, ``<name>_status`` for each plan and for
    ``pseudoinverse``.
    """
    from flexarm.runner import run_config
    from flexarm.studies.common import row_of, strategy_config

    keys = ("residual_mm", "locked_residual_mm", "rms_ee_mm", "peak_qd_deg_s", "peak_tau_Nm")
    rows = []
    for label, plant in plants:
        row: dict[str, Any] = {"member": label}
        runs = {"pseudoinverse": strategy_config(plant, "pseudoinverse")}
        for name, pc in plan_cfgs.items():
            d = to_dict(plant)
            d["strategy"] = to_dict(pc)["strategy"]
            runs[name] = from_dict(d, source=plant.source)
        for name, c in runs.items():
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", FlexarmWarning)
                r = row_of(run_config(c, case_label=name), math.nan)
            row[f"{name}_status"] = r["status"]
            for k in keys:
                row[f"{name}_{k}"] = r[k]
        rows.append(row)
    return pd.DataFrame(rows).set_index("member")


@dataclass
class RobustPlan:
    """What :func:`optimise_robust` found.

    Attributes:
        plan: the robust plan (an :class:`~flexarm.studies.optimal.OptimalPlan`; its status
            counts every member's residual against the cap).
        nominal: the plan optimised for the nominal plant alone (None if not asked for).
        spread: the uncertain keys.
        table: :func:`member_table` of ``robust`` (and ``nominal``) on every member.
    """

    plan: OptimalPlan
    nominal: OptimalPlan | None
    spread: list[Spread]
    table: pd.DataFrame

    def worst(self, name: str = "robust", key: str = "residual_mm") -> float:
        """The largest value of a column over the members (e.g. the worst residual)."""
        return float(self.table[f"{name}_{key}"].max())


def optimise_robust(
    cfg: Config,
    spread: Sequence[Spread] | str,
    objective: str = "residual",
    peak_speed: float | None = None,
    rest: bool = False,
    knots: int = DEFAULT_KNOTS,
    max_residual: float | None = DEFAULT_MAX_RESIDUAL,
    nominal: bool = True,
    threads: int | None = None,
    **kw: Any,
) -> RobustPlan:
    """A plan optimised over the ensemble of ``spread`` (module docstring).

    Args:
        cfg: the nominal arm, task and settings.
        spread: the uncertain keys, as :func:`parse_spread` reads them or parsed.
        objective: as :func:`~flexarm.studies.optimal.optimise`.
        peak_speed: as there [deg/s].
        rest: as there.
        knots: as there.
        max_residual: the cap on every member's locked residual, a fraction of the nominal
            pseudo-inverse's (None: no cap).
        nominal: also optimise for the nominal plant alone and report it on the ensemble.
        threads: worker threads per member.
        **kw: passed to :func:`~flexarm.studies.optimal.optimise` (maxiter, progress, ...).

    Returns:
        The :class:`RobustPlan`.
    """
    spreads = parse_spread(spread) if isinstance(spread, str) else list(spread)
    plants = members(cfg, spreads)
    args = dict(objective=objective, peak_speed=peak_speed, rest=rest, knots=knots)
    with Ensemble(plants, knots, threads) as ens:
        plan = optimise(cfg, **args, shooter=ens, max_residual=max_residual, **kw)  # type: ignore[arg-type]
    base = None
    if nominal:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", FlexarmWarning)  # its status is the nominal one's
            base = optimise(cfg, **args, max_residual=max_residual, threads=threads, **kw)  # type: ignore[arg-type]
    plans = {"robust": plan.config} | ({"nominal": base.config} if base is not None else {})
    table = member_table(plans, plants)
    locked = table["robust_locked_residual_mm"]
    ref = float(table.loc["nominal", "pseudoinverse_locked_residual_mm"])
    plan = family_status(plan, dict(locked.items()), ref, max_residual, "optimal --robust")
    plan.result.annotate(
        plan_status=plan.status,
        plan_violation=plan.violated,
        robust_members="; ".join(table.index),
        robust_residual_mm=np.asarray(table["robust_residual_mm"], dtype=float),
        robust_rms_ee_mm=np.asarray(table["robust_rms_ee_mm"], dtype=float),
    )
    return RobustPlan(plan, base, spreads, table)


def family_status(plan: Any, locked_mm: dict[str, float], ref_mm: float,
                  max_residual: float | None, what: str) -> Any:  # fmt: skip
    """A family's plan with its status over every member (planar and spatial robust plans).

    ``plan`` (an :class:`~flexarm.studies.optimal.OptimalPlan` or a spatial plan: its
    ``status`` and ``violated``) is ``infeasible`` if it breaks its own constraints or a
    member's locked residual (``locked_mm`` by member label [mm]) is above ``max_residual``
    times the nominal pseudo-inverse's ``ref_mm``; a plan whose status changes so warns.
    """
    broken = [plan.violated] if plan.violated else []
    if max_residual is not None:
        cap = max_residual * ref_mm
        over = {k: float(v) for k, v in locked_mm.items() if not v <= cap * (1 + 1e-2)}
        if over and "locked residual" not in plan.violated:
            worst = max(over, key=lambda k: -math.inf if math.isnan(over[k]) else over[k])
            broken.append(
                f"locked residual {max(over.values()):.3g} mm on member {worst!r} "
                f"against the cap {cap:.3g} mm ({100 * max_residual:g} % of the nominal "
                "pseudo-inverse's)"
            )
    status = "infeasible" if broken else "feasible"
    if status != plan.status:
        plan = replace(plan, status=status, violated="; ".join(broken))
        warnings.warn(
            f"{what}: the plan breaks {plan.violated} on the ensemble; it is not a solution",
            FlexarmWarning,
            stacklevel=3,
        )
    return plan


def detuned(
    cfg: Config, stiffness: float = 0.95, damping: float = 2.0, payload: float | None = None
) -> Config:
    """A plant a plan was not made for (docs/optimal.md, "Plan plus feedback").

    Every flexible link's EI times ``stiffness`` (its Young's modulus, or a direct section's
    EI) and its damping ratio times ``damping``; the payload's mass times ``payload`` (None:
    kept).
    """
    d = to_dict(cfg)
    for link, spec in zip(d["arm"]["links"], cfg.arm.links, strict=True):
        if not spec.flexible:
            continue
        if spec.material is not None:
            link["material"] = {"E": stiffness * spec.material.E, "density": spec.material.density}
        else:  # a direct section: EI itself
            link["section"] = {**link["section"], "EI": stiffness * link["section"]["EI"]}
        link["damping_ratio"] = damping * spec.damping_ratio
    if payload is not None:
        d["arm"].setdefault("payload", {})["mass"] = payload * cfg.arm.payload.mass
    return from_dict(d, source=cfg.source)


__all__ = [
    "MAX_KEYS",
    "Ensemble",
    "MemberRuns",
    "RobustPlan",
    "Spread",
    "detuned",
    "family_status",
    "member_table",
    "members",
    "optimise_robust",
    "parse_spread",
]
