"""Redundancy-resolution strategies, registered by name (``flexarm.strategies.make``)."""

from flexarm.strategies import damped as _damped  # noqa: F401  (registers 'damped_vibration')
from flexarm.strategies import gradient as _gradient  # noqa: F401  (gradient strategies)
from flexarm.strategies import paper as _paper  # noqa: F401  (registers the paper's strategies)
from flexarm.strategies import plan_feedback as _plan_feedback  # noqa: F401  (registers it)
from flexarm.strategies import planned as _planned  # noqa: F401  (registers 'planned')
from flexarm.strategies import priority as _priority  # noqa: F401  (registers 'task_priority')
from flexarm.strategies import qp as _qp  # noqa: F401  (registers 'qp')
from flexarm.strategies import shaping as _shaping  # noqa: F401  (registers the input shapers)
from flexarm.strategies import weighted as _weighted  # noqa: F401  (registers 'weighted')
from flexarm.strategies.base import (
    DIAGNOSTIC_KEYS,
    SelfMotion,
    StepContext,
    Strategy,
    applicable_params,
    available,
    make,
    register,
    swap,
)

__all__ = [
    "DIAGNOSTIC_KEYS",
    "SelfMotion",
    "StepContext",
    "Strategy",
    "applicable_params",
    "available",
    "make",
    "register",
    "swap",
]
