"""The per-step diagnostics a strategy declares, and the ones the paper's strategies share."""

from __future__ import annotations

from typing import NamedTuple


class Diagnostic(NamedTuple):
    """A per-step diagnostic a strategy declares: it reaches the Result, NetCDF and CSV.

    Attributes:
        name: variable name in the Result (and CSV column), e.g. ``"residual"``.
        units: its unit, e.g. ``"kg^0.5 m/s^2"``.
        long_name: a description for files and plots.
    """

    name: str
    units: str
    long_name: str


RESIDUAL = Diagnostic("residual", "kg^0.5 m/s^2", "least-squares residual |A eps1 - b|")
EPS1_NORM = Diagnostic("eps1_norm", "rad/s^2", "norm of eps1")
RANK_Q = Diagnostic("rank_Q", "1", "numerical rank of Q, eq. (31)")
NORM_Q = Diagnostic("norm_Q", "s", "spectral norm of Q, eq. (31)")

#: The diagnostics of the paper's strategies (NaN in a Result whose strategy has not them).
DIAGNOSTIC_KEYS = ("residual", "eps1_norm", "rank_Q", "norm_Q")
