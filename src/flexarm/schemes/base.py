"""The scheme registry and the outcome of a run (no compiled code here)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

from flexarm.exceptions import InvalidConfig


class Outcome(NamedTuple):
    """How the time loop ended.

    Attributes:
        stop: 0 completed, 1 non-finite state, 2 joint speed beyond qd_max, 3 integrator failure.
        rows: number of valid rows.
        joint: 0-based joint of a speed stop (-1 otherwise).
        speed: its speed [rad/s].
        message: integrator message for stop 3.
    """

    stop: int
    rows: int
    joint: int = -1
    speed: float = 0.0
    message: str = ""


@dataclass(frozen=True)
class SchemeInfo:
    """A registered scheme.

    Attributes:
        name: the key in model files (``simulation.scheme``) and the CLI.
        description: one line.
        module: the module holding its ``loop`` (compiled) or ``run`` (Python-driven).
        compiled: True if its loop is compiled (strategies with kernels run inside it).
        continuous: True if it has no velocity map of its own (qd_gain NaN).
        from_config: True if a model file can select it (``forward`` needs torques).
    """

    name: str
    description: str
    module: str
    compiled: bool
    continuous: bool
    from_config: bool = True


SCHEMES: dict[str, SchemeInfo] = {
    s.name: s
    for s in (
        SchemeInfo(
            "paper",
            "eqs. (29)-(31), consistent joint update, Newmark for (8)",
            "flexarm.schemes.paper",
            compiled=True,
            continuous=False,
        ),
        SchemeInfo(
            "rk4",
            "classical Runge-Kutta on (3) + (8)",
            "flexarm.schemes.rk4",
            compiled=True,
            continuous=True,
        ),
        SchemeInfo(
            "adaptive",
            "scipy DOP853 on (3) + (8), sampled every dt",
            "flexarm.schemes.adaptive",
            compiled=False,
            continuous=True,
        ),
        SchemeInfo(
            "forward",
            "the coupled system (4) under given joint torques",
            "flexarm.schemes.forward",
            compiled=False,
            continuous=True,
            from_config=False,
        ),
    )
}


def scheme_info(name: str) -> SchemeInfo:
    """The registered scheme ``name``; InvalidConfig listing the valid names otherwise."""
    if name not in SCHEMES:
        valid = ", ".join(n for n, s in SCHEMES.items() if s.from_config)
        raise InvalidConfig(
            f"simulation.scheme {name!r} is not a scheme; valid: {valid}", "simulation.scheme", name
        )
    return SCHEMES[name]
