"""The data of a beam discretised at points: the Gauss-Legendre rule with its running
integral, a field at the points, and what the kinematics make of the fields.

Below both :mod:`fmubeam.model.formulations.context` (whose energies may carry the points)
and :mod:`fmubeam.model.pointwise` (which builds them), so neither imports the other.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import casadi as ca
import numpy as np
from numpy.polynomial import legendre

AXIAL, INPLANE, OUTOFPLANE = 0, 1, 2  # coordinate groups, in the order of q


@dataclass(frozen=True)
class PointRule:
    """Gauss-Legendre points ``xi`` and weights ``w`` on [0, 1], and the running-integral
    matrix ``running``: ∫₀^ξₙ f ≈ Σₘ runningₙₘ f(ξₘ)."""

    xi: np.ndarray
    w: np.ndarray
    running: np.ndarray


@cache
def point_rule(count: int) -> PointRule:
    """The ``count``-point rule; its running integral is exact for polynomials of degree
    < ``count`` (built in the Legendre basis, which stays well conditioned)."""
    if count < 2:
        raise ValueError(f"a point rule needs at least 2 points, got {count}")
    nodes, weights = legendre.leggauss(count)
    to_coefficients = np.linalg.inv(legendre.legvander(nodes, count - 1))
    integrals = np.empty((count, count))
    for k in range(count):
        unit = np.zeros(count)
        unit[k] = 1.0
        integrals[:, k] = legendre.legval(nodes, legendre.legint(unit, lbnd=-1.0))
    running = 0.5 * integrals @ to_coefficients  # ξ = (x + 1)/2
    return PointRule(0.5 * (nodes + 1.0), 0.5 * weights, running)


@dataclass(frozen=True)
class PointField:
    """A field at the points, linear in one coordinate group: L^power · table @ q_group;
    ``tip`` the table at ξ = 1."""

    group: int
    table: np.ndarray
    power: int
    tip: np.ndarray


@dataclass(frozen=True)
class PointKinematics:
    """What the kinematics make of the fields at each point.

    ``kinematic`` fields feed ``point`` (z, ż) -> (r'-part F (3), ∂F/∂z as a column (3k),
    d²F[ż, ż] (3)): the part of the position integrated along the axis; ``integrated`` says
    which of x, y, z it has. ``direct`` gives, per component, a field that *is* the
    position component (DF-1's v and w), else None. ``offset_x_along`` adds L ξ to x (DF-1,
    whose u is a displacement from x); every position has the root offset R in x.
    ``strain`` fields feed ``density`` (s, stiffnesses (EA, EI, EI_w)) -> (e, ∂e/∂s) and
    ``dissipation`` (s, ṡ, stiffnesses) -> (d, ∂d/∂ṡ), d = ½ Σ EI_k κ̇_k² of the bending
    curvatures κ_k of e (Kelvin–Voigt damping). ``tip_angles``: the kinematic fields whose
    values at ξ = 1 are the tip angles (ψ, θ) of the axis' tangent (None for an angle the
    model does not have), or None if the tangent's angles are no such fields.
    """

    rule: PointRule
    kinematic: tuple[PointField, ...]
    point: ca.Function
    integrated: tuple[bool, bool, bool]
    direct: tuple[PointField | None, PointField | None, PointField | None]
    offset_x_along: bool
    strain: tuple[PointField, ...]
    density: ca.Function
    counts: tuple[int, int, int]
    dissipation: ca.Function
    tip_angles: tuple[PointField | None, PointField | None] | None

    @property
    def size(self) -> int:
        return self.rule.xi.size
