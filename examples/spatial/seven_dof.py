"""A spatial run: the flexible 7-DoF arm of seven_dof.urdf follows a 3-D straight line.

The nominal tip moves 0.21 m along (0.15, 0.1, -0.1) m in 1 s (minimum-jerk timing), then
rests 0.4 s; the redundancy (7 joints, a 3-D position task: 4 redundant joints) is resolved
by eq. (3) with the paper's Case 1 (``pseudoinverse``) and Case 2 (``vibration``).  The first
tube (link3) is flexible with one bending mode per plane (33 and 41 Hz), the rest rigid; the
arm is in zero gravity, so that the tip deflection is the link's vibration only.  Prints both
summaries side by side and writes the vibration run's joint trajectory (positions,
velocities, accelerations and the feed-forward torques of eq. (10)) at 100 Hz as a CSV file.
docs/spatial-runs.md gives the numbers.

Usage::

    python examples/spatial/seven_dof.py [OUTPUT_DIR]
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np

from flexarm.spatial.run import nominal, simulate, spatial_trajectory
from flexarm.spatial.tasks import SpatialLine
from flexarm.spatial.urdf import import_spatial_urdf

HERE = Path(__file__).resolve().parents[1]  # examples/


def main(out_dir: str | None = None) -> Path:
    """Run both strategies, print their summaries, export the vibration run; return the CSV."""
    arm = import_spatial_urdf(
        HERE / "seven_dof.urdf", flexible={"link3": 1}, gravity=(0.0, 0.0, 0.0)
    )
    q0 = np.array([0.0, 0.6, 0.0, -1.2, 0.0, 0.8, 0.0])
    x0 = nominal(arm, q0, np.zeros(arm.n_q))[0]
    task = SpatialLine(x0 + np.array([0.15, 0.1, -0.1]), duration=1.0, hold=0.4)
    runs = {
        name: simulate(arm, task, name, q0=q0, dt=1e-3) for name in ("pseudoinverse", "vibration")
    }
    rows = {name: r.summary() for name, r in runs.items()}
    keys = [k for k in rows["pseudoinverse"] if k != "strategy"]
    print(f"{'':24s}" + "".join(f"{name:>16s}" for name in rows))
    for k in keys:
        cells = [rows[name][k] for name in rows]
        text = [f"{c:16.4e}" if isinstance(c, float) else f"{c!s:>16s}" for c in cells]
        print(f"{k:24s}" + "".join(text))
    target = Path(out_dir) if out_dir else Path(tempfile.mkdtemp(prefix="flexarm-spatial-"))
    target.mkdir(parents=True, exist_ok=True)
    traj = spatial_trajectory(runs["vibration"], 100.0, [f"joint{i + 1}" for i in range(7)])
    path = traj.save(target / "seven_dof_vibration.csv")
    print(f"trajectory ({traj.time.shape[0]} points at {traj.rate_hz:.0f} Hz): {path}")
    return path


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
