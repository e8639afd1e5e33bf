"""flexarm: flexible redundant manipulators.

Model planar arms with rigid and flexible links (assumed modes, Kane's method), resolve their
redundancy so that the self-motion damps the links' vibration while the end-effector follows
its path, simulate, and report.

Typical use::

    import flexarm
    cfg = flexarm.load("examples/paper.toml")
    result = flexarm.run(cfg)            # one run, a Result (xarray.Dataset inside)
    print(flexarm.summarize(result))
"""

from __future__ import annotations

from typing import Any

from flexarm._version import __version__
from flexarm.config import apply_overrides, dumps, from_dict, load, loads, to_dict
from flexarm.exceptions import (
    ConfigFileError,
    FlexarmError,
    FlexarmWarning,
    InvalidConfig,
    SimulationError,
    UnreachableTask,
)
from flexarm.spec import (
    AccelerationProfile,
    Arm,
    Config,
    InitialState,
    JointMotion,
    LinePath,
    Link,
    Material,
    Payload,
    Section,
    SimulationSpec,
    StrategySpec,
    WaypointPath,
)

#: Names imported on first use, so that ``import flexarm`` loads neither numpy's heavier
#: friends (scipy, xarray, pandas) nor numba: ``flexarm.run`` is
#: :func:`flexarm.runner.run_config`, the one entry point.
_LAZY = {
    "ArmModel": ("flexarm.model", "ArmModel"),
    "BuiltArm": ("flexarm.model", "BuiltArm"),
    "build": ("flexarm.model", "build"),
    "run": ("flexarm.runner", "run_config"),
    "run_config": ("flexarm.runner", "run_config"),
    "simulate": ("flexarm.runner", "simulate"),
    "forward_dynamics": ("flexarm.schemes.forward", "forward_dynamics"),
    "Strategy": ("flexarm.strategies", "Strategy"),
    "available_strategies": ("flexarm.strategies", "available"),
    "make_strategy": ("flexarm.strategies", "make"),
    "Result": ("flexarm.results", "Result"),
    "summarize": ("flexarm.metrics", "summarize"),
}


def __getattr__(name: str) -> Any:
    """Import the heavier parts (kernels, numba, the result edge) only when they are used."""
    if name in _LAZY:
        import importlib

        mod, attr = _LAZY[name]
        value = getattr(importlib.import_module(mod), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'flexarm' has no attribute {name!r}")


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(_LAZY))


__all__ = [
    "AccelerationProfile",
    "Arm",
    "ArmModel",
    "BuiltArm",
    "Config",
    "ConfigFileError",
    "FlexarmError",
    "FlexarmWarning",
    "InitialState",
    "InvalidConfig",
    "JointMotion",
    "LinePath",
    "Link",
    "Material",
    "Payload",
    "Result",
    "Section",
    "SimulationError",
    "SimulationSpec",
    "Strategy",
    "StrategySpec",
    "UnreachableTask",
    "WaypointPath",
    "__version__",
    "apply_overrides",
    "available_strategies",
    "build",
    "dumps",
    "forward_dynamics",
    "from_dict",
    "load",
    "loads",
    "make_strategy",
    "run",
    "run_config",
    "simulate",
    "summarize",
    "to_dict",
]
