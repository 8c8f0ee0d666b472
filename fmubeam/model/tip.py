"""A rigid body at the free end of the beam (a solar panel, an antenna, a boom's end mass).

The body is clamped to the tip section. Its pose follows from two things every
formulation's energies stage gives (:class:`~fmubeam.model.formulations.context.BeamEnergies`):
the tip position P (hub frame) and the tip angles (ψ, θ) of the deformed axis' tangent,
ψ about the hub z axis (in the plane of spin) and θ the elevation above that plane. The
tip section's axes are the columns of

    C(ψ, θ) = Rz(ψ) · Ry(−θ),    C e_x = (cos θ cos ψ, cos θ sin ψ, sin θ) = the tangent,

the beam torsionally rigid (torsion is opt-in: then the third angle below is χ + φ with
the elastic twist φ, :mod:`fmubeam.model.twist` for ``exact``, the linear twist of
:func:`fmubeam.model.energies.twist_energies` for the modal formulations). The twist-free frame C
turns about the tangent at the rate ψ' sin θ along a bent axis, a torsionally rigid section
does not: a formulation whose tip angles hold a third one, χ = −∫ψ' sin θ dX (``exact``),
carries the body in the section C·Rx(χ), its angular velocity gaining χ̇ about the tangent.
With the offset e of the body's centre of mass in the section axes (e₁ along the beam, e₂
across it in the plane of spin, e₃ out of it) and its principal moments of inertia J₁, J₂,
J₃ about those axes:

    p_c = P + C e,    T_body = ½ m |ṗ_c + ω × p_c|² + ½ Ωᵀ diag(J) Ω,
    Ω = Cᵀ (ω + ψ̇ e_z + θ̇ (sin ψ, −cos ψ, 0)),

the angular velocity of the body in its own axes. The origin's acceleration a_O adds the
potential m a_O·p_c, exactly as ∫ρ a_O·p dx does for the beam. Both are truncated at the
formulation's kinetic order (``Formulation.body_kinetic_order``), by a Taylor
expansion in a scale ε of all elastic coordinates and rates, so that a formulation
linearised at second order stays linear with a body at its tip.

The outputs ``tip.attitude[1..3]`` are these same angles read as the section's z-y'-x''
attitude from the hub frame (:func:`fmubeam.model.outputs.attitude`).

A formulation whose stiffening is a potential of a given axial load (Likins, Laskin,
Banerjee) adds the body's tension to that load itself (see
:meth:`~fmubeam.model.formulations.context.StiffeningContext.tip_load`); in the others
the body's centrifugal pull reaches the bending through the kinematics (foreshortening)
or the strain, like the beam's own.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cache

import casadi as ca


def _triple(name: str, values: Sequence[float], nonnegative: bool) -> tuple[float, float, float]:
    if isinstance(values, str) or not isinstance(values, Sequence) or len(values) != 3:
        raise ValueError(f"{name} must be three numbers, got {values!r}")
    checked = []
    for value in values:
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise ValueError(f"{name} must be three numbers, got {values!r}")
        if not math.isfinite(value) or (nonnegative and value < 0):
            allowed = "finite and >= 0" if nonnegative else "finite"
            raise ValueError(f"{name} must be {allowed}, got {values!r}")
        checked.append(float(value))
    return tuple(checked)  # type: ignore[return-value]


@dataclass(frozen=True)
class TipBody:
    """A rigid body clamped to the beam's tip section: the start values of its parameters.

    ``mass`` [kg]; ``offset`` [m] of its centre of mass from the tip in the section axes
    (along the beam, across it in the plane of spin, out of that plane); ``inertia``
    [kg·m²] its principal moments about its centre of mass, about those same axes (about
    the beam axis, the out-of-plane bending axis, the in-plane bending axis).
    """

    mass: float = 0.0
    offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    inertia: tuple[float, float, float] = (0.0, 0.0, 0.0)

    def __post_init__(self) -> None:
        mass = self.mass
        if isinstance(mass, bool) or not isinstance(mass, numbers.Real):
            raise ValueError(f"tip body mass must be a number, got {mass!r}")
        if not math.isfinite(mass) or mass < 0:
            raise ValueError(f"tip body mass must be finite and >= 0, got {mass!r}")
        object.__setattr__(self, "mass", float(mass))
        object.__setattr__(self, "offset", _triple("tip body offset", self.offset, False))
        object.__setattr__(self, "inertia", _triple("tip body inertia", self.inertia, True))


@dataclass(frozen=True)
class TipSymbols:
    """The tip body's parameters in the equations (numbers where a model lacks one): SX, or
    MX in the mass-point mechanics of :mod:`fmubeam.model.pointwise`."""

    mass: ca.SX | ca.MX
    offset: ca.SX | ca.MX  # 3
    inertia: ca.SX | ca.MX  # 3


@dataclass(frozen=True)
class TipBodyTerms:
    """What the body adds to the beam's energies and first moment."""

    kinetic: ca.SX
    translation: ca.SX
    first_moment: ca.SX  # m p_c, hub frame


def tangent_angles(tangent: ca.SX, in_plane: bool, out_of_plane: bool) -> ca.SX:
    """(ψ, θ) of a tangent vector t (hub frame): ψ = atan2(t₂, t₁), θ = atan2(t₃, |t₁₂|);
    an angle a planar model cannot have is an exact zero."""
    psi = ca.atan2(tangent[1], tangent[0]) if in_plane else ca.SX(0)
    horizontal = ca.sqrt(tangent[0] ** 2 + tangent[1] ** 2)
    theta = ca.atan2(tangent[2], horizontal) if out_of_plane else ca.SX(0)
    return ca.vertcat(psi, theta)


def section_axes(angles: ca.SX) -> ca.SX:
    """C(ψ, θ) = Rz(ψ)·Ry(−θ): the tip section's axes (columns) in the hub frame; with a
    third angle χ, C(ψ, θ)·Rx(χ), the section turned by χ about the tangent."""
    psi, theta = angles[0], angles[1]
    cp, sp, ct, st = ca.cos(psi), ca.sin(psi), ca.cos(theta), ca.sin(theta)
    axes = ca.vertcat(
        ca.horzcat(cp * ct, -sp, -cp * st),
        ca.horzcat(sp * ct, cp, -sp * st),
        ca.horzcat(st, 0, ct),
    )
    if angles.numel() < 3:
        return axes
    cc, sc = ca.cos(angles[2]), ca.sin(angles[2])
    turn = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, cc, -sc), ca.horzcat(0, sc, cc))
    return ca.mtimes(axes, turn)


def truncated(expression: ca.SX, q: ca.SX, qd: ca.SX, order: int | None) -> ca.SX:
    """``expression`` to total order ``order`` in the coordinates q and rates q̇ together
    (a Taylor expansion in ε of q → εq, q̇ → εq̇, at ε = 1); None leaves it whole."""
    if order is None or q.numel() == 0:
        return expression
    scale = ca.SX.sym("scale")
    coordinates = ca.vertcat(q, qd)
    scaled = ca.substitute(expression, coordinates, scale * coordinates)
    return ca.substitute(ca.taylor(scaled, scale, 0, order), scale, ca.SX(1))


def tip_body_terms(
    body: TipSymbols,
    position: ca.SX,
    angles: ca.SX,
    omega: ca.SX,
    accel: ca.SX,
    q: ca.SX,
    qd: ca.SX,
    order: int | None,
) -> TipBodyTerms:
    """T, the potential m a_O·p_c and the first moment m p_c of the body at the tip
    ``position`` with tip ``angles`` (SX in q), under the hub's ω and a_O."""
    axes = section_axes(angles)
    centre = position + ca.mtimes(axes, body.offset)
    velocity = ca.jtimes(centre, q, qd) + ca.cross(omega, centre)
    rates = ca.jtimes(angles, q, qd)  # ψ̇, θ̇ (and χ̇)
    relative = ca.vertcat(rates[1] * ca.sin(angles[0]), -rates[1] * ca.cos(angles[0]), rates[0])
    if angles.numel() == 3:  # χ̇ about the tangent, the first axis
        relative += rates[2] * axes[:, 0]
    spin = ca.mtimes(axes.T, omega + relative)
    kinetic = 0.5 * body.mass * ca.dot(velocity, velocity) + 0.5 * ca.dot(body.inertia, spin * spin)
    return TipBodyTerms(
        kinetic=ca.cse(truncated(kinetic, q, qd, order)),
        translation=ca.cse(truncated(body.mass * ca.dot(accel, centre), q, qd, order)),
        first_moment=body.mass * centre,
    )


# -- the body in the coordinates of the tip (for beams whose equations are not derived by
# differentiating one SX kinetic energy: the mass points of fmubeam.model.pointwise) ------


@cache
def body_equations(angles: int = 2) -> ca.Function:
    """The body's Lagrange equations in the tip's own coordinates y = (P, ψ, θ), untruncated
    (``angles = 3``: y = (P, ψ, θ, χ), the section also turned by χ about the tangent).

    With the rates r = (ẏ, ω), T(y, r) and the potential V = m a_O·p_c of
    :func:`tip_body_terms`, the equations are E = M ṙ + b with M = ∂²T/∂r² (8×8) and
    b = (∂²T/∂r∂y) ẏ − (∂(T − V)/∂y, 0): the rows of ẏ are Lagrange's equations in y, those
    of ω (the spin ω₃ of a free hub, whose T has no angle) d/dt ∂T/∂ω. A beam whose tip
    moves as y = Y(q) gets (∂Y/∂q)ᵀ of the y rows: Lagrange's equations are covariant
    under y = Y(q), so the chain rule through q needs no second derivative of T.
    (y, ẏ, ω, a_O, m, e, J) → (M, b).
    """
    y, yd, omega, accel, mass, offset, inertia = _body_symbols(angles)
    terms = tip_body_terms(
        TipSymbols(mass, offset, inertia), y[:3], y[3:], omega, accel, y, yd, None
    )
    rates = ca.vertcat(yd, omega)
    momentum = ca.gradient(terms.kinetic, rates)
    lagrangian = ca.gradient(terms.kinetic - terms.translation, y)
    b = ca.jtimes(momentum, y, yd) - ca.vertcat(lagrangian, ca.SX.zeros(3))
    return ca.Function(
        "tip_body", [y, yd, omega, accel, mass, offset, inertia],
        [ca.jacobian(momentum, rates), b],
    )  # fmt: skip


@cache
def body_kinetics(angles: int = 2) -> ca.Function:
    """What the body adds to the outputs, untruncated, in the tip's coordinates y = (P, ψ, θ)
    (``angles = 3``: and χ):
    (y, ẏ, ÿ, ω, α, a_O, m, e, J) → (T, H = ∂T/∂ω, first moment S = m p_c, linear momentum
    Ṡ + ω × S, the force m a_c and the moment Ḣ + ω × H + S × a_O the body needs, about
    the origin, hub frame; a_c = p̈_c + 2ω × ṗ_c + α × p_c + ω × (ω × p_c) + a_O)."""
    y, yd, omega, accel, mass, offset, inertia = _body_symbols(angles)
    ydd, alpha = ca.SX.sym("ydd", 3 + angles), ca.SX.sym("alpha", 3)
    terms = tip_body_terms(
        TipSymbols(mass, offset, inertia), y[:3], y[3:], omega, accel, y, yd, None
    )
    momentum = ca.gradient(terms.kinetic, omega)
    first = terms.first_moment
    first_rate = ca.jtimes(first, y, yd)
    first_acceleration = ca.jtimes(first, y, ydd) + ca.jtimes(first_rate, y, yd)
    force = (
        mass * accel + first_acceleration + 2 * ca.cross(omega, first_rate)
        + ca.cross(alpha, first) + ca.cross(omega, ca.cross(omega, first))
    )  # fmt: skip
    rate = ca.jtimes(momentum, y, yd) + ca.jtimes(momentum, yd, ydd)
    rate += ca.jtimes(momentum, omega, alpha)
    moment = rate + ca.cross(omega, momentum) + ca.cross(first, accel)
    return ca.Function(
        "tip_body_kinetics", [y, yd, ydd, omega, alpha, accel, mass, offset, inertia],
        [terms.kinetic, momentum, first, first_rate + ca.cross(omega, first), force, moment],
    )  # fmt: skip


def _body_symbols(angles: int) -> tuple[ca.SX, ...]:
    """y, ẏ, ω, a_O, m, e, J of :func:`body_equations` and :func:`body_kinetics`."""
    size = 3 + angles
    names = (("y", size), ("yd", size), ("omega", 3), ("accel", 3), ("mass", 1),
             ("offset", 3), ("inertia", 3))  # fmt: skip
    return tuple(ca.SX.sym(name, size) for name, size in names)
