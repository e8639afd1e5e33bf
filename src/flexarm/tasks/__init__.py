"""Tasks: their specs (:mod:`flexarm.tasks.specs`) and their compiled form (:mod:`~.compiled`).

The package itself imports nothing: ``import flexarm`` reads a model file's ``[task]`` through
:mod:`flexarm.spec` (which re-exports the task specs) without numba.
:mod:`flexarm.tasks.compiled` turns a task into the arrays the kernels read (``compile_task``)
and evaluates it inside the loops (``task_eval``).
"""
