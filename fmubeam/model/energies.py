"""The energies stage by modal tensors: every formulation of Sharf's list.

The kinetic energy T = ½∫ρ|ṗ + ω × p|² dx, the strain energy U of the formulation's strain
measure and its stiffening potential, written from the fields of
:class:`~fmubeam.model.kinematics.BeamFields` as sums over tabulated shapes times symbolic
monomials, truncated at the formulation's order where it asks. The origin acceleration
a_O enters as the potential ∫ρ a_O·p dx, which is exactly what the translating origin
contributes to Lagrange's equations. The tip angles are those of the tangent
(1 + u', v', w') at the tip, the dissipation function that of the bending curvatures
v'' and w'' (the curvatures of the bending energy).

Torsion (``Modes.torsion`` = N, a beam with GJ and ρI_p; :func:`twist_energies`) is the
same for every formulation here: a linear twist field φ = Σ φᵢ(ξ) q_φᵢ in the functions of
``exact`` (:func:`fmubeam.model.twist.twist_field`: the clamped-free shaft modes, the last
two the static twists ξ − ξ²/2 and ξ with a body at the tip), the strain energy ½∫GJ φ'² dx,
the section's rotary inertia ½∫ρI_p (ω₁ + φ̇)² dx about the undeformed axis (ω₁ the hub
rate about it), and the tip body turned about the tip tangent by χ(L) + φ(L) (its third
tip angle, and ``tip.twist``): the elastic twist and χ(L) = −∫₀ᴸ v'' w' dx, the turn of a
torsionally rigid section from the tangent's twist-free frame Rz(ψ)Ry(−θ) (:func:`rigid_turn`,
``exact``'s −∫ψ' sin θ dX to second order), so the body's offset and inertia couple bending
and twist, and a moment about the tangent reaches the bending through the bent axis.
Left out: every other geometric coupling of twist and bending in the beam itself (the
curvatures of a twisted section, the turn χ along the span, the section's spin about its
bent tangent), all of second order; ``exact`` has them. Without torsion the modal models
are unchanged (no χ).
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from fmubeam.model.axial import ROD
from fmubeam.model.formulations.base import Formulation
from fmubeam.model.formulations.context import BeamEnergies, BeamSymbols, StiffeningContext
from fmubeam.model.kinematics import (
    BeamFields,
    Field,
    foreshortening_tables,
    integrate,
    integrate_product,
    polynomial_shape,
    rate,
    tip_value,
)
from fmubeam.model.modes import axial_shapes, bending_shapes
from fmubeam.model.tip import tangent_angles
from fmubeam.model.twist import carries_a_body, twist_field


def beam_fields(spec: Formulation, symbols: BeamSymbols) -> BeamFields:
    """The displacement fields of the formulation's kinematics at the quadrature points."""
    quad = symbols.quadrature
    na, nb = symbols.qa.numel(), max(symbols.qv.numel(), symbols.qw.numel())
    basis = symbols.axial_basis or ROD.name
    psi = axial_shapes(max(na, 1), quad.xi, basis)[:, :na]
    psi_tip = axial_shapes(max(na, 1), np.array([1.0]), basis)[:, :na, 0]
    phi = bending_shapes(nb, quad.xi)
    phi_tip = bending_shapes(nb, np.array([1.0]))[:, :, 0]
    needs_foreshortening = spec.axial in ("stretch", "inextensible")
    fore = (
        foreshortening_tables(bending_shapes, nb, quad)
        if needs_foreshortening
        else (np.zeros((nb, nb, quad.xi.size)), np.zeros((nb, nb)))
    )
    p = symbols.parameters
    return BeamFields(
        spec.axial,
        symbols.qa,
        symbols.qv,
        symbols.qw,
        symbols.qda,
        symbols.qdv,
        symbols.qdw,
        p["L"],
        p["R"],
        quad,
        psi,
        psi_tip,
        phi,
        phi_tip,
        fore,
    )


def _mass_integrals(position: tuple[Field, Field, Field], rates, quad, weight, order):
    """S_cd = ∫r p_c p_d, A_cd = ∫r p_c ṗ_d and D_cc = ∫r ṗ_c² (dimensionless ∫dξ)."""

    def s(a, b):
        return integrate_product(a, b, quad, weight, order)

    S = [[s(position[c], position[d]) for d in range(3)] for c in range(3)]
    A = [[s(position[c], rates[d]) for d in range(3)] for c in range(3)]
    D = [s(rates[c], rates[c]) for c in range(3)]
    return S, A, D


def kinetic_energy(
    spec: Formulation, symbols: BeamSymbols, position: tuple[Field, Field, Field]
) -> ca.SX:
    """T = ½∫ρ|ṗ + ω × p|² dx, to the formulation's order (``position``: the fields of
    :meth:`BeamFields.position`, the same nodes as the other energies use)."""
    rates = tuple(rate(component) for component in position)
    S, A, D = _mass_integrals(
        position, rates, symbols.quadrature, symbols.rho_shape, spec.kinetic_order
    )
    mass_scale = symbols.mass_scale
    S_mat = ca.vertcat(*[ca.horzcat(*row) for row in S])
    a_vec = ca.vertcat(A[1][2] - A[2][1], A[2][0] - A[0][2], A[0][1] - A[1][0])
    w = symbols.omega
    return mass_scale * (
        0.5 * (D[0] + D[1] + D[2])
        + ca.dot(w, a_vec)
        + 0.5 * (ca.dot(w, w) * ca.trace(S_mat) - ca.mtimes([w.T, S_mat, w]))
    )


def bending_energy(symbols: BeamSymbols, fields: BeamFields, rates: bool = False) -> ca.SX:
    """½∫(EI_z v''² + EI_y w''²) dx, or with ``rates`` the same of the curvature rates
    (Kelvin–Voigt's dissipation function per unit retardation time)."""
    p, quad = symbols.parameters, symbols.quadrature
    ei_shape = polynomial_shape(symbols.beam.EI_shape, quad.xi)
    v_curv, w_curv = fields.curvatures()
    if rates:
        v_curv, w_curv = rate(v_curv), rate(w_curv)
    energy = 0.5 * p["EI"] * p["L"] * integrate_product(v_curv, v_curv, quad, ei_shape)
    if symbols.qw.numel():
        energy += 0.5 * p["EI_w"] * p["L"] * integrate_product(w_curv, w_curv, quad, ei_shape)
    return energy


def strain_energy(spec: Formulation, symbols: BeamSymbols, fields: BeamFields) -> ca.SX:
    """U: bending in both planes, and the axial strain measure where there is an axial field."""
    p, quad = symbols.parameters, symbols.quadrature
    ea_shape = polynomial_shape(symbols.beam.EA_shape, quad.xi)
    U = bending_energy(symbols, fields)
    if spec.has_axial_field:
        strain = fields.axial_slope()
        if spec.axial_strain in ("green", "stretch_green"):
            strain = strain + fields.half_square(fields.axial_slope())
        if spec.axial_strain in ("moderate", "green"):
            v_slope, w_slope = fields.transverse_slopes()
            strain = strain + fields.half_square(v_slope) + fields.half_square(w_slope)
        axial = integrate_product(strain, strain, quad, ea_shape, spec.strain_order)
        U += 0.5 * p["EA"] * p["L"] * axial
    return U


def twist_energies(symbols: BeamSymbols) -> tuple[ca.SX, ca.SX, ca.SX]:
    """(T, U, φ(L)) of the linear twist field: ½∫ρI_p (ω₁ + φ̇)² dx, ½∫GJ φ'² dx and the
    tip twist, for the twist coordinates ``symbols.qt``."""
    count = symbols.qt.numel()
    p, quad = symbols.parameters, symbols.quadrature
    field = twist_field(count, quad.xi, carries_a_body(symbols.beam.tip))
    inertia = ca.DM(field.table.T @ (quad.w[:, None] * field.table))
    stiffness = ca.DM(field.slope.T @ (quad.w[:, None] * field.slope))
    mean = ca.DM(field.table.T @ quad.w)
    qt, qdt, spin = symbols.qt, symbols.qdt, symbols.omega[0]
    rate_square = spin**2 + 2 * spin * ca.dot(mean, qdt) + ca.bilin(inertia, qdt, qdt)
    kinetic = 0.5 * p["rhoIp"] * p["L"] * rate_square
    strain = 0.5 * p["GJ"] / p["L"] * ca.bilin(stiffness, qt, qt)
    return kinetic, strain, ca.dot(ca.DM(field.tip), qt)


def rigid_turn(fields: BeamFields, quad, L: ca.SX) -> ca.SX:
    """χ(L) = −∫₀ᴸ v'' w' dx: the turn about the tangent of a torsionally rigid tip section
    from the tangent's twist-free frame (−∫ψ' sin θ dX of ``exact`` to second order)."""
    v_curvature, _ = fields.curvatures()
    _, w_slope = fields.transverse_slopes()
    return -L * integrate_product(v_curvature, w_slope, quad)


def modal_energies(spec: Formulation, symbols: BeamSymbols) -> BeamEnergies:
    """The energies stage of every formulation built from modal tensors."""
    fields = beam_fields(spec, symbols)
    p, quad = symbols.parameters, symbols.quadrature
    position = fields.position()
    mass_scale = symbols.mass_scale
    first_moment = mass_scale * ca.vertcat(
        *[integrate(component, quad, symbols.rho_shape) for component in position]
    )
    translation = mass_scale * ca.dot(
        symbols.accel,
        ca.vertcat(*[integrate(c, quad, symbols.rho_shape, spec.kinetic_order) for c in position]),
    )
    context = StiffeningContext(
        fields,
        symbols.rho_shape,
        symbols.beam.EA_shape,
        symbols.beam.rhoA_shape,
        p["rhoA"],
        p["EA"],
        p["L"],
        p["R"],
        symbols.omega,
        symbols.accel,
        symbols.declare,
        symbols.tip,
    )
    in_plane, out_of_plane = symbols.qv.numel() > 0, symbols.qw.numel() > 0
    kinetic = kinetic_energy(spec, symbols, position)
    strain = strain_energy(spec, symbols, fields)
    angles = tangent_angles(fields.tip_tangent(), in_plane, out_of_plane)
    if symbols.qt.numel():  # and the tip section turned by the twist about the tangent
        twist_kinetic, twist_strain, tip_twist = twist_energies(symbols)
        kinetic, strain = kinetic + twist_kinetic, strain + twist_strain
        angles = ca.vertcat(angles, rigid_turn(fields, quad, p["L"]) + tip_twist)
    return BeamEnergies(
        kinetic=kinetic,
        strain=strain,
        stiffening=spec.stiffening(context) if spec.stiffening else ca.SX(0),
        translation=translation,
        first_moment=first_moment,
        tip=ca.vertcat(*[tip_value(c) for c in position]),
        tip_axial_offset=(spec.tip_axial_offset(context) if spec.tip_axial_offset else ca.SX(0)),
        tip_angles=angles,
        dissipation=bending_energy(symbols, fields, rates=True),
    )
