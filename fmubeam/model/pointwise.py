"""Beams whose kinematics are evaluated at quadrature points: the axis integrated from its
tangent.

Some kinematics are not polynomial in the coordinates, so the energies cannot be written
from modal tensors (:mod:`fmubeam.model.kinematics`). Here every field is evaluated at the points
ξₙ of one Gauss-Legendre rule on the whole beam, and the axis position is the running
integral of its tangent,

    p(ξₙ) = (R, 0, 0) + L Σₘ Wₙₘ r'(ξₘ),     Wₙₘ = ∫₀^ξₙ ℓₘ(η) dη

(ℓₘ the Lagrange polynomials of the points: W integrates the interpolant of r' exactly, so
it converges spectrally). The beam is then a set of mass points mₙ = ρ(ξₙ) A L wₙ with

    T = ½ Σₙ mₙ |ṗₙ + ω × pₙ|²,     U = L Σₙ wₙ e(ξₙ),

e the strain energy per unit length, ½EA ε² + ½EI κ² (+ ½EI_w κ_w²).

The axial field is carried by its *strain*: ε(ξ) = Σᵢ χᵢ(ξ) aᵢ / L with χᵢ the slopes of the
fixed-free rod modes sin((2i − 1)πξ/2), so aᵢ are the coefficients of the stretch
s(x) = ∫₀ˣ ε in metres, ε vanishes at the free tip and U is exactly quadratic in a. The
kinematics (:data:`KINEMATICS`):

- ``"exact"``: the section angle ψ (in the plane of spin) and the out-of-plane angle θ are
  the bending fields, ψ = Σ φⱼ'(ξ) q_vⱼ / L, θ = Σ φⱼ'(ξ) q_wⱼ / L (φⱼ from
  :func:`fmubeam.model.modes.corrected_bending_shapes`), r' = (1 + ε)(cos θ cos ψ, cos θ sin ψ,
  sin θ): |r'| − 1 = ε exactly; curvatures κ = cos θ · dψ/dx, κ_w = dθ/dx;
- ``"moderate"``: DF-1 with Hanagud & Sarkar's strain ε = u' + ½(v'² + w'²): v, w modal and
  u' = ε − ½(v'² + w'²); curvatures v'', w'';
- ``"green"``: DF-1 with the exact Green strain ε = u' + ½(u'² + v'² + w'²):
  u' = √(1 + 2ε − v'² − w'²) − 1; curvatures v'', w''.

In the two DF-1 kinematics u is not a modal sum but follows pointwise from the strain and
the bending slopes: the same displacement field and energies, discretised so that the
strain can vanish where the slopes do not (no membrane locking).

Two evaluations share one description of the kinematics (:class:`PointKinematics`):
:func:`pointwise_energies` gives T, U, the first moment and the tip as SX expressions for
the outputs, and :func:`point_mechanics` gives Lagrange's equations M Q̈ = f as an MX
expression graph. Those are written in d'Alembert's form, Σₙ mₙ Gₙᵀ aₙ + ∂U/∂q = 0 with
Gₙ = ∂pₙ/∂q and the inertial acceleration aₙ of the point, which is exactly what Lagrange's
equations of T are (``tests/test_pointwise.py`` checks them against CasADi's
differentiation of T to round-off), but costs a few matrix products instead of several
differentiations of T through W; as MX the generated code keeps those products as loops,
so it stays small and compiles in seconds.

A body at the tip and Kelvin–Voigt damping enter both evaluations with the exact
kinematics, whose tip angles are fields of their own (the DF-1 kinematics have none): the
body by its Lagrange equations in the tip's coordinates (P, ψ, θ)
(:func:`fmubeam.model.tip.body_equations`) times the Jacobian of those coordinates, the
damping by the gradient of the dissipation function of the curvatures of U.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from functools import cache
from typing import TYPE_CHECKING, Protocol

import casadi as ca
import numpy as np

from fmubeam.model.axial import AUTO, axial_basis, axial_field
from fmubeam.model.formulations.context import BeamEnergies, BeamSymbols
from fmubeam.model.kinematics import polynomial_shape
from fmubeam.model.modes import axial_shapes, bending_shapes, corrected_bending_shapes
from fmubeam.model.points import (
    AXIAL,
    INPLANE,
    OUTOFPLANE,
    PointField,
    PointKinematics,
    point_rule,
)
from fmubeam.model.tip import TipSymbols, body_equations, body_kinetics

if TYPE_CHECKING:
    from fmubeam.model.twist import TwistTerms

KINEMATICS = ("exact", "moderate", "green")
MIN_POINTS = 8
EXTRA_POINTS = 4
DF1_MIN_POINTS = 8
DF1_EXTRA_POINTS = 2


def points_for(bending_functions: int, kinematics: str = "exact") -> int:
    """Points used for a number of bending functions: for ``exact`` four more than the
    functions, at least 8 (measured on the four spin-up cases of ``benchmarks/peers.py``:
    4, 6 and 8 functions with 8, 10 and 12 points give the same largest tip error to two
    or three digits as with 12, 12 and 16, at 0.45–0.75 of the run cost); for the DF-1
    kinematics, whose only non-polynomial term is u' of the Green strain, two more than the
    functions, at least 8 (with 6 modes 8 points leave the largest tip error of the five
    benchmark cases at 3.40e-2 m against 3.41e-2 m with 12, and halve the run cost:
    benchmarks/cured_cost.py)."""
    if kinematics == "exact":
        return max(MIN_POINTS, bending_functions + EXTRA_POINTS)
    return max(DF1_MIN_POINTS, bending_functions + DF1_EXTRA_POINTS)


def _ratio_minus_one(x):
    """√(1 + x) − 1 without cancellation for small x."""
    return x / (ca.sqrt(1.0 + x) + 1.0)


@cache
def point_kinematics(
    kinematics: str, na: int, nv: int, nw: int, tip_loaded: bool = False
) -> PointKinematics:
    """The description of one of :data:`KINEMATICS` with na axial, nv in-plane and nw
    out-of-plane functions. ``tip_loaded``: the beam carries a body at its tip, which pulls
    on it and bends it there; then the exact kinematics take the tip loads' deflections into
    their bending basis (``corrected_bending_shapes(..., tip_loads=True)``) and the slopes of
    the complete axial shapes sin(iπξ/2) as strain functions, some of which do not vanish at
    the tip, so the tip's tension has a strain to stretch."""
    if kinematics not in KINEMATICS:
        raise ValueError(f"unknown kinematics {kinematics!r}; allowed: {', '.join(KINEMATICS)}")
    nb = max(nv, nw)
    rule = point_rule(points_for(nb, kinematics))
    one = np.array([1.0])
    loaded = tip_loaded and kinematics == "exact"

    def family(count: int, xi: np.ndarray) -> np.ndarray:
        if kinematics != "exact":
            return bending_shapes(count, xi)
        return corrected_bending_shapes(count, xi, tip_loads=loaded)

    phi, phi_tip = family(max(nb, 1), rule.xi), family(max(nb, 1), one)[:, :, 0]
    axial = "complete" if loaded else "rod"
    chi = axial_shapes(max(na, 1), rule.xi, axial)[1]
    chi_tip = axial_shapes(max(na, 1), one, axial)[1][:, 0]

    def bending(group: int, derivative: int, power: int) -> PointField:
        n = nv if group == INPLANE else nw
        return PointField(group, phi[derivative, :n].T, power, phi_tip[derivative, :n])

    strain_field = PointField(AXIAL, chi[:na].T, -1, chi_tip[:na])
    kinematic = [strain_field]
    if kinematics == "exact":
        if nv:
            kinematic.append(bending(INPLANE, 1, -1))  # ψ
        if nw:
            kinematic.append(bending(OUTOFPLANE, 1, -1))  # θ
    else:
        kinematic += [bending(g, 1, -1) for g, n in ((INPLANE, nv), (OUTOFPLANE, nw)) if n]
    z = ca.SX.sym("z", len(kinematic))
    zd = ca.SX.sym("zd", len(kinematic))
    eps = z[0]
    first = z[1] if len(kinematic) > 1 and kinematic[1].group == INPLANE else ca.SX(0)
    second = z[len(kinematic) - 1] if kinematic[-1].group == OUTOFPLANE else ca.SX(0)
    if kinematics == "exact":
        psi, theta = first, second
        stretch = 1.0 + eps
        part = ca.vertcat(
            stretch * ca.cos(theta) * ca.cos(psi),
            stretch * ca.cos(theta) * ca.sin(psi),
            stretch * ca.sin(theta),
        )
        integrated = (True, True, nw > 0)
        direct: tuple = (None, None, None)
    else:
        slopes = first**2 + second**2
        du = eps - 0.5 * slopes if kinematics == "moderate" else _ratio_minus_one(2 * eps - slopes)
        part = ca.vertcat(du, 0, 0)
        integrated = (True, False, False)
        direct = (
            None,
            bending(INPLANE, 0, 0) if nv else None,
            bending(OUTOFPLANE, 0, 0) if nw else None,
        )
    jacobian = ca.jacobian(part, z)
    second_derivative = ca.jtimes(ca.jtimes(part, z, zd), z, zd)
    point = ca.Function("point", [z, zd], [part, ca.vec(jacobian), second_derivative])

    strain = [strain_field]
    if kinematics == "exact":
        strain += [bending(g, d, p) for g, n in ((INPLANE, nv), (OUTOFPLANE, nw)) if n
                   for d, p in ((1, -1), (2, -2))]  # fmt: skip
    else:
        strain += [bending(g, 2, -2) for g, n in ((INPLANE, nv), (OUTOFPLANE, nw)) if n]
    s = ca.SX.sym("s", len(strain))
    stiffness = ca.SX.sym("k", 3)  # EA, EI, EI_w at the point
    if kinematics == "exact":
        rest = {(f.group, f.power): s[i] for i, f in enumerate(strain)}
        theta = rest.get((OUTOFPLANE, -1), ca.SX(0))
        bends = [(1, ca.cos(theta) * rest[(INPLANE, -2)])] if nv else []
        bends += [(2, rest[(OUTOFPLANE, -2)])] if nw else []
    else:
        bends = [(1 if f.group == INPLANE else 2, s[i]) for i, f in enumerate(strain[1:], 1)]
    energy = 0.5 * stiffness[0] * s[0] ** 2
    sd = ca.SX.sym("sd", len(strain))
    dissipation = ca.SX(0)
    for k, curvature in bends:  # (stiffness, κ)
        energy += 0.5 * stiffness[k] * curvature**2
        dissipation += 0.5 * stiffness[k] * ca.jtimes(curvature, s, sd) ** 2
    density = ca.Function("density", [s, stiffness], [energy, ca.gradient(energy, s)])
    rates = ca.Function(
        "dissipation", [s, sd, stiffness], [dissipation, ca.gradient(dissipation, sd)]
    )
    angles = (
        bending(INPLANE, 1, -1) if nv else None,
        bending(OUTOFPLANE, 1, -1) if nw else None,
    )
    return PointKinematics(
        rule,
        tuple(kinematic),
        point,
        integrated,
        direct,
        kinematics != "exact",
        tuple(strain),
        density,
        (na, nv, nw),
        rates,
        angles if kinematics == "exact" else None,
    )


@dataclass
class _Axis:
    """Positions, velocities, velocity-product accelerations hₙ = (d/dt ∂pₙ/∂q) q̇, Jacobians
    ∂pₙ/∂q (the columns of the groups asked for) and, if accelerations q̈ were given,
    (∂pₙ/∂q) q̈ of the points (per component x, y, z; columns over the points)."""

    positions: list
    velocities: list
    loads: list
    jacobians: list
    accelerations: list


def _field_values(f: PointField, groups: list, L, at_tip: bool = False):
    return L**f.power * ca.mtimes(ca.DM(f.tip[None, :] if at_tip else f.table), groups[f.group])


def _axis(
    kin: PointKinematics,
    q: list,
    qd: list,
    L,
    R,
    jacobian_groups: tuple[int, ...] = (),
    qdd: list | None = None,
    at_tip: bool = False,
) -> _Axis:
    """The points' kinematics for coordinate groups ``q`` = (qa, qv, qw), SX or MX;
    ``at_tip``: those of the free end ξ = 1 alone (one row: the integral over the whole
    beam)."""
    cls = ca.MX if isinstance(L, ca.MX) else ca.SX
    N = kin.size
    rows = 1 if at_tip else N
    running = ca.DM(kin.rule.w).T if at_tip else ca.DM(kin.rule.running)
    z = ca.horzcat(*[_field_values(f, q, L) for f in kin.kinematic]).T
    zd = ca.horzcat(*[_field_values(f, qd, L) for f in kin.kinematic]).T
    part, jacobian, second = kin.point.map(N)(z, zd)
    zdd = None if qdd is None else ca.horzcat(*[_field_values(f, qdd, L) for f in kin.kinematic]).T
    k = len(kin.kinematic)
    along_x = L * (1.0 if at_tip else ca.DM(kin.rule.xi))
    offsets = [R + (along_x if kin.offset_x_along else 0), 0, 0]
    axis = _Axis([], [], [], [], [])
    columns = [kin.counts[g] for g in jacobian_groups]
    for c in range(3):
        if kin.integrated[c]:

            def along(values, c=c):  # ∂F_c/∂z · values, pointwise
                return sum(jacobian[c + 3 * b, :].T * values[b, :].T for b in range(k))

            axis.positions.append(offsets[c] + L * ca.mtimes(running, part[c, :].T))
            axis.velocities.append(L * ca.mtimes(running, along(zd)))
            axis.loads.append(L * ca.mtimes(running, second[c, :].T))
            if zdd is not None:
                axis.accelerations.append(L * ca.mtimes(running, along(zdd)))
            blocks = [cls(N, count) for count in columns]
            for b, f in enumerate(kin.kinematic):
                if f.group in jacobian_groups:
                    i = jacobian_groups.index(f.group)
                    factor = ca.repmat(jacobian[c + 3 * b, :].T, 1, f.table.shape[1])
                    blocks[i] = blocks[i] + factor * (L**f.power * ca.DM(f.table))
            if blocks:
                axis.jacobians.append(L * ca.mtimes(running, ca.horzcat(*blocks)))
        elif kin.direct[c] is not None:
            f = kin.direct[c]
            axis.positions.append(_field_values(f, q, L, at_tip) + offsets[c])
            axis.velocities.append(_field_values(f, qd, L, at_tip))
            axis.loads.append(cls(rows, 1))
            if zdd is not None:
                axis.accelerations.append(_field_values(f, qdd, L, at_tip))
            table = ca.DM(f.tip[None, :] if at_tip else f.table)
            blocks = [
                L**f.power * table if g == f.group else cls(rows, count)
                for g, count in zip(jacobian_groups, columns, strict=True)
            ]
            if blocks:
                axis.jacobians.append(ca.horzcat(*blocks))
        else:
            axis.positions.append(cls(rows, 1) + offsets[c])
            axis.velocities.append(cls(rows, 1))
            axis.loads.append(cls(rows, 1))
            if zdd is not None:
                axis.accelerations.append(cls(rows, 1))
            if columns:
                axis.jacobians.append(cls(rows, sum(columns)))
    return axis


def _stiffness_at_points(kin: PointKinematics, parameters: dict, shapes) -> tuple:
    rho, ei, ea = (polynomial_shape(s, kin.rule.xi) for s in shapes)
    ei_w = parameters.get("EI_w", parameters["EI"])
    stiffness = ca.vertcat(
        parameters["EA"] * ca.DM(ea).T, parameters["EI"] * ca.DM(ei).T, ei_w * ca.DM(ei).T
    )
    masses = parameters["rhoA"] * parameters["L"] * ca.DM(kin.rule.w * rho)
    return stiffness, masses


def _integral(kin: PointKinematics, density: ca.Function, groups: list, L, stiffness) -> tuple:
    """L Σₙ wₙ g(ξₙ) of a ``density`` g (:class:`PointKinematics`' ``density`` of the strain
    fields of q, or ``dissipation`` of those of q and q̇: ``groups`` = [q] or [q, q̇]) and
    its gradient in the coordinates of the last of ``groups`` (per group, concatenated)."""
    fields = [ca.horzcat(*[_field_values(f, g, L) for f in kin.strain]).T for g in groups]
    values, gradient = density.map(kin.size)(*fields, stiffness)
    weights = ca.DM(kin.rule.w)
    parts = [ca.DM.zeros(count, 1) for count in kin.counts]
    for i, f in enumerate(kin.strain):
        parts[f.group] = parts[f.group] + L ** (f.power + 1) * ca.mtimes(
            ca.DM(f.table).T, weights * gradient[i, :].T
        )
    return L * ca.mtimes(values, weights), ca.vertcat(*parts)


def _strain_energy(kin: PointKinematics, q: list, L, stiffness) -> tuple:
    """U and ∂U/∂q (per group, concatenated) from the strain fields at the points."""
    return _integral(kin, kin.density, [q], L, stiffness)


def _tip(kin: PointKinematics, q: list, L, R) -> list:
    """The hub-frame position of the free end, SX or MX."""
    return _axis(kin, q, q, L, R, at_tip=True).positions


def _tip_angles(kin: PointKinematics, q: list, L):
    """(ψ, θ) at the free end from the fields :class:`PointKinematics` names for them (an
    angle the model does not have is an exact zero), and χ when the model has both, SX or
    MX (:func:`_rigid_twist`)."""
    assert kin.tip_angles is not None
    angles = [0 if f is None else _field_values(f, q, L, at_tip=True) for f in kin.tip_angles]
    twist = _rigid_twist(kin, q, q, L)
    return ca.vertcat(*angles, *([] if twist is None else [twist.angle]))


@dataclass
class _Twist:
    """χ(L) = −∫ψ' sin θ dX, its rate, its row of ∂χ/∂q, (d/dt ∂χ/∂q) q̇ and, if q̈ was
    given, χ̈."""

    angle: object
    rate: object
    jacobian: object
    load: object
    acceleration: object


def _rigid_twist(kin: PointKinematics, q: list, qd: list, L, qdd: list | None = None):
    """The turn χ of the torsionally rigid section about the tangent at the tip, from the
    twist-free frame Rz(ψ)Ry(−θ) of the tangent: that frame turns about the tangent at
    the rate ψ' sin θ along the axis, a section that cannot twist (κ₁ = 0) does not, so
    χ = −∫₀ᴸ ψ' sin θ dX. None when the model lacks ψ or θ (then χ = 0)."""
    if kin.tip_angles is None or None in kin.tip_angles:
        return None
    fields = {(f.group, f.power): f for f in kin.strain}
    curvature, angle = fields[(INPLANE, -2)], fields[(OUTOFPLANE, -1)]
    weights = -L * ca.DM(kin.rule.w)
    kappa, theta = _field_values(curvature, q, L), _field_values(angle, q, L)
    kappa_rate, theta_rate = _field_values(curvature, qd, L), _field_values(angle, qd, L)
    sin, cos = ca.sin(theta), ca.cos(theta)
    rate = ca.dot(weights, kappa_rate * sin + kappa * cos * theta_rate)
    load = ca.dot(weights, 2 * kappa_rate * cos * theta_rate - kappa * sin * theta_rate**2)
    cls = ca.MX if isinstance(L, ca.MX) else ca.SX
    jacobian = ca.horzcat(
        cls(1, kin.counts[AXIAL]),
        ca.mtimes((weights * sin).T, L**curvature.power * ca.DM(curvature.table)),
        ca.mtimes((weights * kappa * cos).T, L**angle.power * ca.DM(angle.table)),
    )
    acceleration = None
    if qdd is not None:
        kappa_acc, theta_acc = _field_values(curvature, qdd, L), _field_values(angle, qdd, L)
        acceleration = ca.dot(weights, kappa_acc * sin + kappa * cos * theta_acc) + load
    return _Twist(ca.dot(weights, kappa * sin), rate, jacobian, load, acceleration)


@dataclass
class _TipMotion:
    """The free end's coordinates y = (P, ψ, θ) (5, MX), or (P, ψ, θ, χ) (6) when the model
    has both angles, ẏ, ∂y/∂q, (d/dt ∂y/∂q) q̇ and, if q̈ was given, ÿ."""

    y: ca.MX
    rate: ca.MX
    jacobian: ca.MX
    load: ca.MX
    acceleration: ca.MX | None

    @property
    def angles(self) -> int:
        return self.y.numel() - 3


def _tip_motion(kin: PointKinematics, q: list, qd: list, L, R, qdd: list | None = None):
    """:class:`_TipMotion` of the free end (ψ and θ are linear in q, χ is not)."""
    groups = (AXIAL, INPLANE, OUTOFPLANE)
    tip = _axis(kin, q, qd, L, R, groups, qdd, at_tip=True)
    assert kin.tip_angles is not None
    rows = [
        ca.horzcat(*[
            L**f.power * ca.DM(f.tip[None, :]) if f is not None and g == f.group
            else ca.MX(1, count) for g, count in zip(groups, kin.counts, strict=True)
        ])
        for f in kin.tip_angles
    ]  # fmt: skip
    angles = [0 if f is None else _field_values(f, q, L, at_tip=True) for f in kin.tip_angles]
    angle_rates = [0 if f is None else _field_values(f, qd, L, at_tip=True) for f in kin.tip_angles]
    loads = [*tip.loads, 0, 0]
    acceleration = None
    if qdd is not None:
        angle_accelerations = [
            0 if f is None else _field_values(f, qdd, L, at_tip=True) for f in kin.tip_angles
        ]
        acceleration = [*[tip.accelerations[k] + tip.loads[k] for k in range(3)]]
        acceleration += angle_accelerations
    twist = _rigid_twist(kin, q, qd, L, qdd)
    if twist is not None:
        angles.append(twist.angle)
        angle_rates.append(twist.rate)
        rows.append(twist.jacobian)
        loads.append(twist.load)
        if acceleration is not None:
            acceleration.append(twist.acceleration)
    return _TipMotion(
        ca.vertcat(*tip.positions, *angles),
        ca.vertcat(*tip.velocities, *angle_rates),
        ca.vertcat(*tip.jacobians, *rows),
        ca.vertcat(*loads),
        None if acceleration is None else ca.vertcat(*acceleration),
    )


def _twisted(tip: _TipMotion, twist: TwistTerms | None) -> _TipMotion:
    """The tip motion with the elastic twist φ(L) added to the section's turn χ (the
    twist coordinates' columns appended to ∂y/∂q); ``tip`` itself without torsion."""
    if twist is None:
        return tip
    row, nt = ca.DM(twist.tip[None, :]), twist.tip.size
    jacobian = ca.vertcat(
        ca.horzcat(tip.jacobian[:5, :], ca.MX(5, nt)), ca.horzcat(tip.jacobian[5, :], row)
    )
    acceleration = tip.acceleration
    if acceleration is not None:
        acceleration = ca.vertcat(acceleration[:5], acceleration[5] + ca.mtimes(row, twist.qdd))
    return _TipMotion(
        ca.vertcat(tip.y[:5], tip.y[5] + ca.mtimes(row, twist.q)),
        ca.vertcat(tip.rate[:5], tip.rate[5] + ca.mtimes(row, twist.qd)),
        jacobian,
        tip.load,
        acceleration,
    )


def _cross(a: list, b: list) -> list:
    """a × b for 3-vectors given as lists of (scalar or column) expressions."""
    return [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]]


class ElasticSymbols(Protocol):
    """What :func:`pointwise_energies` needs of the symbols (a
    :class:`~fmubeam.model.formulations.context.BeamSymbols` has it): the axial, in-plane
    and out-of-plane coordinates and their rates."""

    qa: ca.SX
    qv: ca.SX
    qw: ca.SX
    qda: ca.SX
    qdv: ca.SX
    qdw: ca.SX


def pointwise_energies(
    kinematics: str,
    coordinates: ElasticSymbols,
    parameters: dict[str, ca.SX],
    shapes: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]],
    omega: ca.SX,
    accel: ca.SX,
    tip_loaded: bool = False,
) -> BeamEnergies:
    """Energies, first moment and tip of the beam for one of :data:`KINEMATICS`, as SX.

    ``parameters`` maps ``L``, ``R``, ``rhoA``, ``EA``, ``EI`` and (with out-of-plane
    bending) ``EI_w`` to their symbols; ``shapes`` are the polynomial coefficients of
    ρA, EI and EA along ξ; ``omega`` and ``accel`` the hub rates and origin acceleration;
    ``tip_loaded`` as for :func:`point_kinematics`.
    """
    c = coordinates
    kin = point_kinematics(kinematics, c.qa.numel(), c.qv.numel(), c.qw.numel(), tip_loaded)
    L, R = parameters["L"], parameters["R"]
    q, qd = [c.qa, c.qv, c.qw], [c.qda, c.qdv, c.qdw]
    axis = _axis(kin, q, qd, L, R)
    stiffness, masses = _stiffness_at_points(kin, parameters, shapes)
    w = [omega[k] for k in range(3)]
    spin = _cross(w, axis.positions)
    velocity = [axis.velocities[k] + spin[k] for k in range(3)]
    kinetic = 0.5 * ca.dot(masses, sum(vk * vk for vk in velocity))
    first_moment = ca.vertcat(*[ca.dot(masses, pk) for pk in axis.positions])
    strain_energy, _ = _strain_energy(kin, q, L, stiffness)
    dissipation, _ = _integral(kin, kin.dissipation, [q, qd], L, stiffness)
    return BeamEnergies(
        kinetic=kinetic,
        strain=strain_energy,
        stiffening=ca.SX(0),
        translation=ca.dot(accel, first_moment),
        first_moment=first_moment,
        tip=ca.vertcat(*_tip(kin, q, L, R)),
        points=kin,
        tip_angles=None if kin.tip_angles is None else _tip_angles(kin, q, L),
        dissipation=dissipation,
    )


def strain_basis_energies(kinematics: str) -> Callable[[BeamSymbols], BeamEnergies]:
    """The energies stage of a formulation whose axial strain is the discretised field
    (``Formulation.energies``): the beam as mass points with the given kinematics."""

    def energies(symbols: BeamSymbols) -> BeamEnergies:
        beam = symbols.beam
        return pointwise_energies(
            kinematics,
            symbols,
            symbols.parameters,
            (beam.rhoA_shape, beam.EI_shape, beam.EA_shape),
            symbols.omega,
            symbols.accel,
            beam.tip is not None and (beam.tip.mass > 0 or any(beam.tip.inertia)),
        )

    return energies


def point_mechanics(
    kin: PointKinematics,
    parameters: dict[str, ca.MX],
    shapes: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]],
    q: ca.MX,
    qd: ca.MX,
    omega: list,
    alpha: list,
    accel: list,
    free_hub: ca.MX | None = None,
    body: TipSymbols | None = None,
    eta: ca.MX | None = None,
    twist: TwistTerms | None = None,
) -> tuple[ca.MX, ca.MX]:
    """Lagrange's equations M Q̈ = f of the mass points, as MX.

    With T = ½ Σₙ mₙ |ṗₙ + ω × pₙ|² and the potential Σₙ mₙ a_O·pₙ + U(q), Lagrange's
    equations are d'Alembert's: Σₙ mₙ Gₙᵀ aₙ + ∂U/∂q = 0 with Gₙ = ∂pₙ/∂q and
    aₙ = Gₙ q̈ + hₙ + 2ω × ṗₙ + ω̇ × pₙ + ω × (ω × pₙ) + a_O. ``omega``, ``alpha``,
    ``accel`` are 3-lists of the given hub motion. ``free_hub = J``: the spin is a
    coordinate (Q = (θ, q), ω = (0, 0, θ̇) given in ``omega``, planar), whose row is the
    balance of angular momentum of beam and hub without the applied torque.

    ``body``: a rigid body at the tip (its parameters as MX), whose equations in the tip's
    coordinates (:func:`fmubeam.model.tip.body_equations`) reach Q through the Jacobian of
    y = (P, ψ, θ); ``eta``: Kelvin–Voigt damping, the force −η ∂D/∂q̇ of the dissipation
    D = ½ Σₙ L wₙ (EI κ̇² + EI_w κ̇_w²) of the curvatures of U; ``twist``: torsion's terms
    (:mod:`fmubeam.model.twist`; q then ends with the twist coordinates, the body sits on
    the section turned by χ + φ).
    """
    counts = np.cumsum([0, *kin.counts])
    groups = [q[counts[g] : counts[g + 1]] for g in range(3)]
    rates = [qd[counts[g] : counts[g + 1]] for g in range(3)]
    L, R = parameters["L"], parameters["R"]
    axis = _axis(kin, groups, rates, L, R, (AXIAL, INPLANE, OUTOFPLANE))
    stiffness, masses = _stiffness_at_points(kin, parameters, shapes)
    coriolis = _cross(omega, axis.velocities)
    centripetal = _cross(omega, _cross(omega, axis.positions))
    euler = _cross(alpha, axis.positions)
    loads = [
        axis.loads[k] + 2 * coriolis[k] + centripetal[k] + euler[k] + accel[k] for k in range(3)
    ]
    n = int(counts[-1])
    mass = ca.MX(n, n)
    _, gradient = _strain_energy(kin, groups, L, stiffness)
    force = -gradient
    weights = ca.repmat(masses, 1, n)
    for g, load in zip(axis.jacobians, loads, strict=True):
        mass += ca.mtimes(g.T, weights * g)
        force -= ca.mtimes(g.T, masses * load)
    if eta is not None:
        force -= eta * _integral(kin, kin.dissipation, [groups, rates], L, stiffness)[1]
    if free_hub is not None:
        arm = [-axis.positions[1], axis.positions[0]]  # ∂p/∂θ = e_z × p (planar)
        coupling = sum(
            ca.mtimes(g.T, masses * a) for g, a in zip(axis.jacobians[:2], arm, strict=True)
        )
        hub_mass = free_hub + ca.dot(masses, arm[0] ** 2 + arm[1] ** 2)
        hub_force = -ca.dot(masses, arm[0] * loads[0] + arm[1] * loads[1])
        mass = ca.vertcat(ca.horzcat(hub_mass, coupling.T), ca.horzcat(coupling, mass))
        force = ca.vertcat(hub_force, force)
    if twist is not None:
        nt = twist.tip.size
        mass = ca.diagcat(mass, ca.MX(nt, nt)) + twist.mass
        force = ca.vertcat(force, ca.MX(nt, 1)) + twist.force
        n += nt
    if body is None:
        return mass, force
    tip = _twisted(_tip_motion(kin, groups, rates, L, R), twist)
    body_mass, b = body_equations(tip.angles)(
        tip.y, tip.rate, ca.vertcat(*omega), ca.vertcat(*accel), body.mass, body.offset,
        body.inertia,
    )  # fmt: skip
    if free_hub is None:  # ṙ = (ÿ, α) = Z q̈ + (h, α)
        Z, offset = ca.vertcat(tip.jacobian, ca.MX(3, n)), ca.vertcat(tip.load, *alpha)
    else:  # ṙ = (ÿ, 0, 0, θ̈) = Z Q̈ + (h, 0)
        spin = ca.MX(tip.y.numel() + 3, 1)
        spin[tip.y.numel() + 2] = 1
        Z = ca.horzcat(spin, ca.vertcat(tip.jacobian, ca.MX(3, n)))
        offset = ca.vertcat(tip.load, ca.MX(3, 1))
    return mass + ca.mtimes(Z.T, ca.mtimes(body_mass, Z)), force - ca.mtimes(
        Z.T, ca.mtimes(body_mass, offset) + b
    )


def point_outputs(
    kin: PointKinematics,
    parameters: dict[str, ca.MX],
    shapes: tuple[tuple[float, ...], tuple[float, ...], tuple[float, ...]],
    q: ca.MX,
    qd: ca.MX,
    qdd: ca.MX,
    omega: list,
    alpha: list,
    accel: list,
    body: TipSymbols | None = None,
    twist: tuple[TwistTerms, list] | None = None,
) -> dict[str, list | ca.MX]:
    """What the outputs are made of, as MX: the tip position, T and U of the beam, its
    angular momentum H = Σ m p × (ṗ + ω × p) and the force Σ m a and moment Σ m p × a
    of the points' inertial accelerations a (the load the beam needs, about the origin),
    its mass, first moment Σ m p and linear momentum Σ m (ṗ + ω × p) (3-vectors); with a
    ``body`` at the tip its shares of all but the tip and U added
    (:func:`fmubeam.model.tip.body_kinetics`); ``twist``: torsion's terms and its (T, ΔU,
    h, ḣ) (:func:`fmubeam.model.twist.twist_terms`), added, and the tip twist χ + φ;
    ``angles``: the tip angles the body sits on (ψ, θ and the turn χ, or χ + φ), or None."""
    counts = np.cumsum([0, *kin.counts])
    groups = [q[counts[g] : counts[g + 1]] for g in range(3)]
    rates = [qd[counts[g] : counts[g + 1]] for g in range(3)]
    L, R = parameters["L"], parameters["R"]
    accelerations = [qdd[counts[g] : counts[g + 1]] for g in range(3)]
    axis = _axis(kin, groups, rates, L, R, qdd=accelerations)
    stiffness, masses = _stiffness_at_points(kin, parameters, shapes)
    p = axis.positions
    spin = _cross(omega, p)
    velocity = [axis.velocities[k] + spin[k] for k in range(3)]
    coriolis = _cross(omega, axis.velocities)
    centripetal = _cross(omega, spin)
    euler = _cross(alpha, p)
    acceleration = [
        axis.accelerations[k] + axis.loads[k] + 2 * coriolis[k] + centripetal[k]
        + euler[k] + accel[k]
        for k in range(3)
    ]  # fmt: skip
    moment = _cross(p, acceleration)
    momentum = _cross(p, velocity)
    strain, _ = _strain_energy(kin, groups, L, stiffness)

    def total(values: list) -> ca.MX:
        return ca.vertcat(*[ca.dot(masses, v) for v in values])

    made = {
        "kinetic": 0.5 * ca.dot(masses, sum(v * v for v in velocity)),
        "H": total(momentum),
        "first_moment": total(p),
        "linear_momentum": total(velocity),
        "force": total(acceleration),
        "moment": total(moment),
    }
    mass = ca.sum1(masses)
    terms, turn = None, None
    if twist is not None:
        terms, (rotary, added, h, h_rate) = twist
        made["kinetic"] += rotary
        strain = strain + added
        made["H"] += h
        made["moment"] += h_rate + ca.vertcat(*_cross(omega, [h[k] for k in range(3)]))
        turn = _tip_angles(kin, groups, L)[2] + ca.mtimes(ca.DM(terms.tip[None, :]), terms.q)
    if body is not None:
        tip = _twisted(_tip_motion(kin, groups, rates, L, R, accelerations), terms)
        shares = body_kinetics(tip.angles)(
            tip.y, tip.rate, tip.acceleration, *(ca.vertcat(*v) for v in (omega, alpha, accel)),
            body.mass, body.offset, body.inertia,
        )  # fmt: skip
        for name, share in zip(made, shares, strict=True):
            made[name] = made[name] + share
        mass = mass + body.mass
    angles = None  # the tip angles the body sits on: (ψ, θ, χ), with torsion χ + φ
    if kin.tip_angles is not None:
        angles = _tip_angles(kin, groups, L)
        if turn is not None:
            angles = ca.vertcat(angles[:2], turn)
    tip_position = _tip(kin, groups, L, R)
    made = {"tip": tip_position, "strain": strain, "mass": mass, "twist": turn, **made}
    return {**made, "angles": angles}


def axial_stiffness(kin: PointKinematics, EA, L, ea_shape: tuple[float, ...]):
    """K = −∂f_a/∂a at rest: (EA/L) Σₙ wₙ ea(ξₙ) χ(ξₙ) χ(ξₙ)ᵀ, from U's exactly quadratic
    axial part."""
    table = kin.strain[0].table
    weights = kin.rule.w * polynomial_shape(ea_shape, kin.rule.xi)
    return EA / L * ca.DM((table * weights[:, None]).T @ table)


# The strain coordinates are states unless asked otherwise (``axial_field =
# "quasi_static"`` condenses them): with Radau IIA the stiff axial states cost less than the
# condensation, whose right-hand side needs two evaluations of the mechanics and the
# derivative of one. Wu & Haug's beam at 10 rad/s, solver error <= 1e-6 m
# (benchmarks/cured_cost.py): hanagud_sarkar 6 modes 0.019 s of CPU for 30 s condensed
# 0.164 s; exact 4 + 3 functions 0.034 s against 0.197 s, the tip error against the
# converged reference the same to 1e-4 relative (the states keep the stretch's inertia,
# which the condensation drops).
@dataclass(frozen=True)
class AxialTreatment:
    """How a model's axial field is discretised and moves.

    ``basis``: "rod" or "complete" (modal axial displacement, :mod:`fmubeam.model.kinematics`),
    "strain" (the strain is the field, energies from :func:`pointwise_energies`) or None
    (no axial field); ``kinematics``: the pointwise kinematics for the strain basis;
    ``quasi_static``: the axial coordinates are algebraic (:mod:`fmubeam.model.condensation`).
    """

    basis: str | None
    kinematics: str | None
    quasi_static: bool


def axial_treatment(formulation, modes) -> AxialTreatment:
    """Resolve ``modes.axial_basis`` and ``modes.axial_field`` for ``formulation``.

    "auto" basis: the strain basis for the strains that can carry it (``exact``,
    ``moderate``, ``green``: no membrane locking), the rod modes otherwise. "auto" field:
    states (the comment above). The geometrically exact kinematics exist only with the
    strain basis.
    """
    strain = formulation.axial_strain
    if not formulation.has_axial_field:
        return AxialTreatment(None, None, False)
    basis = modes.axial_basis
    if axial_basis(basis).automatic:
        basis = AUTO.choose(strain, strain in KINEMATICS, False, False)[0].name
    if axial_basis(basis).pointwise and strain not in KINEMATICS:
        raise ValueError(
            f"formulation {formulation.key!r} (axial strain {strain!r}) cannot take "
            f'axial_basis = "strain"; allowed: auto, rod, complete (the strain basis exists '
            f"for the strains {', '.join(KINEMATICS)})"
        )
    if strain == "exact" and not axial_basis(basis).pointwise:
        raise ValueError(
            f"formulation {formulation.key!r} discretises the axial strain: axial_basis must "
            f'be "auto" or "strain", got {modes.axial_basis!r}'
        )
    quasi_static = axial_field(modes.axial_field).quasi_static
    return AxialTreatment(basis, strain if axial_basis(basis).pointwise else None, quasi_static)
