"""The arm linearised about a configuration: a state-space model (A, B, C, D) for control design.

State ``x = [q; delta; q'; delta']`` (joint angles [rad], flexural coordinates [m] and their
rates), input ``u = tau`` (joint torques [N m]), output ``y = [x_ee; q]`` (the actual,
deformed end-effector position [m] and the joint angles).  The equilibrium is the arm at rest
at ``q*`` with the links in their static deflection under gravity (none in a horizontal
plane) and the joint torques that hold it: ``K delta* = g_delta(q*, delta*)``,
``tau* = -g_q(q*, delta*)`` from eq. (4) with ``psi' = psi'' = 0``.

The Jacobians are central differences of the full nonlinear dynamics (the compiled kernel of
eq. (4), :func:`flexarm.dynamics.accelerations`) and of the kinematics, so the linear model is
the one flexarm simulates, gravity and stiffening included.  At rest the velocity terms are
quadratic in the rates and drop out, which the tests check against the closed form
``A = [[0, I], [-M^-1 K_s, -M^-1 C_s]]``, ``B = [[0], [M^-1 [I; 0]]]`` in a horizontal plane.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
from numpy.typing import NDArray

from flexarm._types import FloatArray
from flexarm.exceptions import InvalidConfig
from flexarm.modal import static_deflection


@dataclass(frozen=True)
class LinearModel:
    """``x' = A (x - x0) + B (u - u0)``, ``y - y0 = C (x - x0) + D (u - u0)``.

    Attributes:
        A, B, C, D: the state-space matrices (SI units).
        x0: the equilibrium state; u0: the torques that hold it; y0: its output.
        states, inputs, outputs: a name with its unit for each entry.
    """

    A: FloatArray
    B: FloatArray
    C: FloatArray
    D: FloatArray
    x0: FloatArray
    u0: FloatArray
    y0: FloatArray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]

    def poles(self) -> NDArray[np.complex128]:
        """The eigenvalues of A [1/s], sorted by frequency."""
        ev = np.asarray(np.linalg.eigvals(self.A), dtype=np.complex128)
        return ev[np.argsort(np.abs(ev.imag) + 1e-12 * np.abs(ev.real))]

    def frequencies_hz(self) -> FloatArray:
        """The undamped natural frequencies of the oscillatory poles [Hz], ascending."""
        ev = self.poles()
        osc = ev[ev.imag > 1e-9]
        return np.asarray(np.sort(np.abs(osc)) / (2 * math.pi), dtype=float)

    def to_control(self) -> Any:
        """A ``control.StateSpace`` (python-control) with the state, input and output names."""
        try:
            import control
        except ImportError:
            raise InvalidConfig(
                "python-control is not installed: pip install control (or flexarm[control])",
                "control",
                None,
            ) from None
        return control.ss(
            self.A,
            self.B,
            self.C,
            self.D,
            states=[s.split(" ")[0] for s in self.states],
            inputs=[s.split(" ")[0] for s in self.inputs],
            outputs=[s.split(" ")[0] for s in self.outputs],
        )

    def arrays(self) -> dict[str, Any]:
        """Everything as plain arrays and lists (for .npz / .mat files)."""
        return {
            "A": self.A,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "x0": self.x0,
            "u0": self.u0,
            "y0": self.y0,
            "states": np.array(self.states),
            "inputs": np.array(self.inputs),
            "outputs": np.array(self.outputs),
        }


def linearize(built: Any, q: FloatArray, eps: float = 1e-6) -> LinearModel:
    """Linearise the arm about rest at ``q`` in its static deflection (module docstring).

    Args:
        built: the arm (:func:`flexarm.build`).
        q: joint angles of the equilibrium, (n_R,) [rad].
        eps: relative step of the central differences.

    Returns:
        The :class:`LinearModel`.
    """
    from flexarm.dynamics import accelerations
    from flexarm.kinematics import tip_position

    model = built.model
    nq, nf = model.n_q, model.n_f
    n = nq + nf
    q = np.asarray(q, dtype=float)
    if q.shape != (nq,) or not np.all(np.isfinite(q)):
        raise InvalidConfig(
            f"--at q must have {nq} finite joint angles, got {np.asarray(q).tolist()}", "at", q
        )
    delta, tau0 = static_deflection(model, q)
    x0 = np.concatenate((q, delta, np.zeros(n)))

    def f(x: FloatArray, u: FloatArray) -> FloatArray:
        return np.concatenate((x[n:], accelerations(model, x[:n], x[n:], u)))

    def y(x: FloatArray) -> FloatArray:
        return np.concatenate((tip_position(model, x[:n]), x[:nq]))

    def jac(fun: Any, z0: FloatArray, steps: FloatArray) -> FloatArray:
        cols = []
        for k in range(z0.size):
            zp, zm = z0.copy(), z0.copy()
            zp[k] += steps[k]
            zm[k] -= steps[k]
            cols.append((fun(zp) - fun(zm)) / (2 * steps[k]))
        return np.column_stack(cols)

    # steps on each coordinate's own scale: angles and rates ~1, deflections ~1e-3 m
    hx = np.concatenate(
        (
            eps * np.maximum(1.0, np.abs(q)),
            np.full(nf, 1e-3 * eps),
            np.full(nq, eps),
            np.full(nf, 1e-3 * eps),
        )
    )
    hu = eps * np.maximum(1.0, np.abs(tau0))
    A = jac(lambda x: f(x, tau0), x0, hx)
    B = jac(lambda u: f(x0, u), tau0, hu)
    C = jac(y, x0, hx)
    D = np.zeros((2 + nq, nq))
    labels = list(built.flex_labels)
    states = (
        *(f"q{j + 1} [rad]" for j in range(nq)),
        *(f"{s} [m]" for s in labels),
        *(f"qd{j + 1} [rad/s]" for j in range(nq)),
        *(f"{s}_rate [m/s]" for s in labels),
    )
    states = tuple(s.replace(".", "_") for s in states)
    inputs = tuple(f"tau{j + 1} [N m]" for j in range(nq))
    outputs = ("x_ee [m]", "y_ee [m]", *(f"q{j + 1} [rad]" for j in range(nq)))
    return LinearModel(A, B, C, D, x0, tau0, y(x0), states, inputs, outputs)


__all__ = ["LinearModel", "linearize"]
