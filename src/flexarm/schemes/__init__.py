"""Time-stepping schemes behind one contract, chosen by name.

Every scheme integrates a run into the same state arrays (rows of ``time, q, q', q'', phi,
phi', x''_c`` and the strategy's diagnostics) and reports how it stopped
(:class:`~flexarm.schemes.base.Outcome`).  Strategies do not know which scheme calls them: the
scheme describes itself through the velocity map ``q'_new = qd_base + qd_gain q''``.

============  ==========================================================  ==========
name          what                                                         loop
============  ==========================================================  ==========
``paper``     eqs. (29)-(31) with the consistent joint update, Newmark    compiled
``rk4``       classical Runge-Kutta on (3) + (8)                          compiled
``adaptive``  scipy's DOP853 on (3) + (8), sampled every dt (reference)    Python-driven
``forward``   the full coupled system (4) under given joint torques       Python-driven
============  ==========================================================  ==========

A strategy with a compiled kernel runs inside the compiled loops; a Python strategy runs in a
Python-driven loop (:mod:`flexarm.schemes.driven`) over the same compiled evaluation.  The
compiled loops release the GIL, so a batch of runs (:func:`flexarm.runner.run_batch`) steps on
every core from a thread pool.
"""

from __future__ import annotations

from flexarm.schemes.base import SCHEMES, Outcome, SchemeInfo, scheme_info

__all__ = ["SCHEMES", "Outcome", "SchemeInfo", "scheme_info"]
