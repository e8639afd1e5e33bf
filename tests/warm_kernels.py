"""Compile the suite's kernels into the cache before the tests: ``python tests/warm_kernels.py``.

``tests/conftest.py`` starts it twice on an empty kernel cache, ``planar`` and ``spatial`` side
by side, and waits for both before the test workers start.  Without it, both workers reach the
same uncompiled loops at about the same time and each compiles them (numba compiles a kernel
in every process that does not find it cached); split by part, the two cores compile
different kernels, once each (docs/performance.md, "The suite: its tests against its
compile").

Each part runs what the suite's first callers of its loops run: the planar part the paper
example under its three schemes with every output, and a Python strategy; the spatial part a
short run of the seven-joint example under both schemes.  A kernel it misses is compiled by
the first test that needs it, as without it.
"""

from __future__ import annotations

import dataclasses
import os
import sys
import warnings
from pathlib import Path

os.environ["FLEXARM_JIT"] = "1"

ROOT = Path(__file__).resolve().parents[1]


def planar() -> None:
    """The paper example's kernels: three schemes, every output, a Python strategy."""
    import flexarm
    from flexarm.studies.common import strategy_config

    paper = flexarm.load(ROOT / "examples" / "paper.toml")
    for scheme in ("paper", "rk4", "adaptive"):
        sim = dataclasses.replace(paper.simulation, scheme=scheme, t_end=0.2)
        result = flexarm.run(dataclasses.replace(paper, simulation=sim))
        flexarm.summarize(result)
        result.ds  # noqa: B018 - the dataset's kernels
    qp = strategy_config(paper, "qp")
    flexarm.run(dataclasses.replace(qp, simulation=dataclasses.replace(qp.simulation, t_end=0.02)))


def spatial() -> None:
    """The seven-joint example's kernels under both schemes."""
    import numpy as np

    from flexarm.spatial.run import nominal, simulate
    from flexarm.spatial.tasks import SpatialLine
    from flexarm.spatial.urdf import import_spatial_urdf

    arm = import_spatial_urdf(ROOT / "examples" / "seven_dof.urdf", flexible={"link3": 1})
    q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
    line = SpatialLine(nominal(arm, q0, np.zeros(7))[0] + 0.05, 1.0, 0.2)
    for scheme in ("rk4", "paper"):
        simulate(arm, line, "vibration", q0=q0, t_end=0.01, scheme=scheme)


if __name__ == "__main__":
    warnings.simplefilter("ignore")
    {"planar": planar, "spatial": spatial}[sys.argv[1]]()
