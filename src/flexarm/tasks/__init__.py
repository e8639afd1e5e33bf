"""Tasks: their specs (:mod:`flexarm.tasks.specs`) and their compiled form (:mod:`~.compiled`).

This package imports only the specs: ``import flexarm`` reads a model file's ``[task]``
without numba.  :mod:`flexarm.tasks.compiled` turns a task into the arrays the kernels read
(``compile_task``) and evaluates it inside the loops (``task_eval``).
"""

from flexarm.tasks.specs import (
    TASK_KINDS,
    AccelerationProfile,
    ArcPath,
    JointMotion,
    JointTable,
    LinePath,
    SpinUp,
    SplinePath,
    Task,
    WaypointPath,
)

__all__ = [
    "TASK_KINDS",
    "AccelerationProfile",
    "ArcPath",
    "JointMotion",
    "JointTable",
    "LinePath",
    "SpinUp",
    "SplinePath",
    "Task",
    "WaypointPath",
]
