"""flexarm from Python: load the paper's arm, look at its modes, run two strategies, compare.

Run from any directory:  python path/to/examples/python_api.py  (writes into ./api-out/ of the
current directory).  The model file is the paper.toml beside this script; `flexarm example
paper > paper.toml` prints the copy shipped with flexarm.
"""

from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np

import flexarm
from flexarm.dynamics import blocks
from flexarm.modal import locked_joint_frequencies
from flexarm.plotting import plot_ee_vibration, save_figure

# the model file next to this script, wherever it is run from; validated specs, errors name
# the field
cfg = flexarm.load(Path(__file__).resolve().with_name("paper.toml"))
built = flexarm.build(cfg.arm)  # arrays for the kernels, beam integrals computed once
q0 = np.asarray(cfg.initial.q)

# natural frequencies: link 3 clamped, and the whole arm with its joints locked at q0
print("link 3 clamped [Hz]:", built.modesets[2].frequency_hz)
print("arm, joints locked [Hz]:", locked_joint_frequencies(built.model, q0)[0] / (2 * np.pi))

# the paper's blocks (5)-(8) at the start state
psi = np.concatenate((q0, np.zeros(built.n_f)))
b = blocks(built.model, psi, np.zeros_like(psi))
print("G (coupling of joint accelerations into the modes):\n", b.G)

# two strategies on the same task; swap the strategy with flexarm.config helpers
results = {}
for name in ("pseudoinverse", "vibration"):
    d = flexarm.to_dict(cfg)
    d["strategy"] = {"name": name, **({"xi_c": 0.7} if name != "pseudoinverse" else {})}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", flexarm.FlexarmWarning)
        results[name] = flexarm.run(flexarm.from_dict(d))

for name, r in results.items():
    s = flexarm.summarize(r)
    print(
        f"{name:14s} status={s['run']['status']:9s} "
        f"max EE vibration={1e3 * s['vibration']['max_ee_deflection_m']:.3f} mm  "
        f"peak joint speed={s['mobility']['peak_qd_deg_s']:.1f} deg/s"
    )
    r.save("api-out", name)  # NetCDF + CSV, written atomically

save_figure(plot_ee_vibration(results), "api-out/ee_vibration.png")
print("wrote api-out/")
