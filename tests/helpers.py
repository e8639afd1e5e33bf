"""Small arm builders shared by the physics tests, and a fresh Python process."""

from __future__ import annotations

import os
import subprocess
import sys

import numpy as np

from flexarm import build
from flexarm.spec import Arm, Link, Payload, Section


def rod(
    length: float,
    rhoA: float,
    flexible: bool = False,
    modes: int = 0,
    EI: float = 50.0,
    hub_mass: float = 0.0,
    hub_inertia: float = 0.0,
    damping: float = 0.0,
    mode_shape: str = "auto",
) -> Link:
    """A uniform link given by EI and rhoA directly."""
    return Link(
        length=length,
        section=Section(shape="direct", EI=EI, rhoA=rhoA),
        flexible=flexible,
        modes=modes,
        damping_ratio=damping,
        hub_mass=hub_mass,
        hub_inertia=hub_inertia,
        mode_shape=mode_shape,
    )


def built_arm(
    links: list[Link],
    payload: tuple[float, float] = (0.0, 0.0),
    gravity: tuple[float, float] = (0.0, 0.0),
    stiffening: bool = True,
    truncation: str = "quadratic",
):
    """Build an arm from links."""
    arm = Arm(
        links=tuple(links),
        payload=Payload(mass=payload[0], inertia=payload[1]),
        gravity=gravity,
        stiffening=stiffening,
        truncation=truncation,
    )
    return build(arm)


def mixed_arm(stiffening: bool = True, gravity=(0.0, 0.0)):
    """Three links, the first and last flexible, hubs and a payload: every coupling present."""
    return built_arm(
        [
            rod(0.8, 1.5, True, 2, EI=40.0, hub_inertia=0.01),
            rod(0.6, 1.0, hub_mass=0.4, hub_inertia=0.02),
            rod(0.5, 0.7, True, 2, EI=20.0, hub_mass=0.3, hub_inertia=0.01),
        ],
        payload=(0.2, 0.002),
        gravity=gravity,
        stiffening=stiffening,
    )


def random_state(
    rng: np.random.Generator, nq: int, nf: int, defl: float = 0.02, rate: float = 1.0
) -> tuple[np.ndarray, np.ndarray]:
    """A random state with small deflections [m] and moderate rates."""
    psi = np.concatenate((rng.uniform(-np.pi, np.pi, nq), rng.uniform(-defl, defl, nf)))
    psid = np.concatenate((rng.uniform(-rate, rate, nq), rng.uniform(-rate, rate, nf) * 0.2))
    return psi, psid


def python_stdout(code: str) -> str:
    """What ``python -c code`` prints in a fresh process that imports this flexarm."""
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    out = subprocess.run(
        [sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True
    )
    return out.stdout
