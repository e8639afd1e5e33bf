"""Time-stepping schemes behind one contract, chosen by name: THE registry of schemes.

Every scheme integrates a run into the same state buffers (:class:`~flexarm.schemes.base.States`:
rows of ``time, q, q', q'', phi, phi', x''_c`` and the strategy's diagnostics) from the run's
inputs (:class:`~flexarm.schemes.base.RunInputs`) and reports how it stopped
(:class:`~flexarm.schemes.base.Outcome`).  Strategies do not know which scheme calls them: the
scheme describes itself through the velocity map ``q'_new = qd_base + qd_gain q''``.

============  ==========================================================  ==================
name          what                                                        Python strategies
============  ==========================================================  ==================
``paper``     eqs. (29)-(31) with the consistent joint update, Newmark    yes
``rk4``       classical Runge-Kutta on (3) + (8)                          yes
``adaptive``  scipy's DOP853 on (3) + (8), sampled every dt (reference)   no
``forward``   the full coupled system (4) under given joint torques       (torques, not tasks)
============  ==========================================================  ==================

A registry entry names the module that implements the scheme; that module defines

* ``loop(inputs, states, n0, n1) -> (stop, rows, joint, speed)``: rows ``n0 .. n1 - 1`` with a
  compiled strategy (or a prescribed joint motion), compiled for the fixed-step schemes;
* ``python_loop(strategy, inputs, states, n0, n1) -> Outcome``: the same rows with a Python
  strategy (one whose ``self_motion`` calls a Python library each step), or ``None``;
* ``ENTRIES``: the kernels Python calls, which the ahead-of-time compiler exports.

A new scheme is its module and one line here.  This module imports nothing heavy: the model
file's reader checks ``simulation.scheme`` against :data:`SCHEMES`, and a scheme's module is
imported when a run first uses it.
"""

from __future__ import annotations

import importlib
from dataclasses import dataclass
from types import ModuleType
from typing import Any

from flexarm.exceptions import InvalidConfig


@dataclass(frozen=True)
class Scheme:
    """A registered scheme.

    Attributes:
        name: the key in model files (``simulation.scheme``) and the CLI.
        description: one line.
        module: the module holding its ``loop``, ``python_loop`` and ``ENTRIES``.
        continuous: True if it has no velocity map of its own (strategies get ``qd_gain`` NaN
            and use their own velocity horizon).
        chunks: True if its ``loop`` can run any range of rows (the runner then reports
            progress between chunks); False: one call runs the whole run.
        from_config: True if a model file can select it (``forward`` needs torques).
    """

    name: str
    description: str
    module: str
    continuous: bool
    chunks: bool = True
    from_config: bool = True

    @property
    def implementation(self) -> ModuleType:
        """The scheme's module (imported on first use)."""
        return importlib.import_module(self.module)

    @property
    def loop(self) -> Any:
        """Rows ``n0 .. n1 - 1`` with a compiled strategy: ``loop(inputs, states, n0, n1)``."""
        return self.implementation.loop

    @property
    def python_loop(self) -> Any:
        """Rows ``n0 .. n1 - 1`` with a Python strategy, or None if the scheme has no such loop."""
        return getattr(self.implementation, "python_loop", None)


#: The registered schemes by name.
SCHEMES: dict[str, Scheme] = {
    s.name: s
    for s in (
        Scheme(
            "paper",
            "eqs. (29)-(31), consistent joint update, Newmark for (8)",
            "flexarm.schemes.paper",
            continuous=False,
        ),
        Scheme("rk4", "classical Runge-Kutta on (3) + (8)", "flexarm.schemes.rk4", continuous=True),
        Scheme(
            "adaptive",
            "scipy DOP853 on (3) + (8), sampled every dt",
            "flexarm.schemes.adaptive",
            continuous=True,
            chunks=False,
        ),
        Scheme(
            "forward",
            "the coupled system (4) under given joint torques",
            "flexarm.schemes.forward",
            continuous=True,
            chunks=False,
            from_config=False,
        ),
    )
}

#: The schemes a model file can select, in registry order.
CONFIG_SCHEMES: tuple[str, ...] = tuple(n for n, s in SCHEMES.items() if s.from_config)


def scheme(name: str) -> Scheme:
    """The registered scheme ``name``; InvalidConfig listing the valid names otherwise."""
    if name not in SCHEMES:
        raise InvalidConfig(
            f"simulation.scheme {name!r} is not a scheme; valid: {', '.join(CONFIG_SCHEMES)}",
            "simulation.scheme",
            name,
        )
    return SCHEMES[name]


__all__ = ["CONFIG_SCHEMES", "SCHEMES", "Scheme", "scheme"]
