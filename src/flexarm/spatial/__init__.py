"""Spatial (3-D) flexible serial arms: the description, the dynamics, a URDF importer.

The first step of flexarm's spatial core (docs/spatial.md): a serial chain of revolute joints
about arbitrary axes whose bodies may carry a uniform Euler-Bernoulli beam bending in two
planes and twisting, with assumed modes; its mass matrix and bias forces by Kane's method with
the beams integrated by Gauss quadrature, in one compiled kernel
(:func:`flexarm.spatial.dynamics.recursion_into`).

* :mod:`flexarm.spatial.chain`: :class:`~flexarm.spatial.chain.SpatialArm`,
  :class:`~flexarm.spatial.chain.Beam`, :func:`~flexarm.spatial.chain.from_planar`;
* :mod:`flexarm.spatial.dynamics`: ``mass_matrix``, ``bias``, ``terms``, the energies,
  ``forward_kinematics``, ``jacobian``;
* :mod:`flexarm.spatial.urdf`: ``import_spatial_urdf``;
* :mod:`flexarm.spatial.spec`: the spatial model file (``flexarm spatial-run arm.toml``).
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from flexarm.spatial.chain import Beam, RigidBody, SpatialArm, from_planar

__all__ = ["Beam", "RigidBody", "SpatialArm", "from_planar"]


def __getattr__(name: str) -> Any:
    """The chain's classes, imported on first use.

    So ``flexarm.spatial.spec``, which the command line reads before any run, does not import
    the compiled model.
    """
    if name in __all__:
        from flexarm.spatial import chain

        return getattr(chain, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
