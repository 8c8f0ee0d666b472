"""Meirovitch's and Banerjee & Dickens' motion-induced stiffness (Sharf §4.2-4.3, SE-2).

DF-1 with the axial displacement dropped a priori (u = 0). The strain energy is split into
the linear part and the "nonlinear" part U_NL = ∫ε_NL σ dV (Eq. 45), the stress being the
one caused by the inertia loading of the rigid motion: with the axial force density
p = ρ[−v̇₁ − ω₂v₃ + ω₃v₂ + (R + x)(ω₂² + ω₃²)] (Eqs. 44, 46; −v̇₁ − ω₂v₃ + ω₃v₂ is minus
the hub-frame component a₁ of the origin's inertial acceleration) this is
U_NL = ½∫[∫ₓᴸ p dζ](v'² + w'²) dx (Eqs. 43, 50). Linear in the coordinates, depending on
the hub velocities and accelerations; the hub does not feel it. A body of mass M at the
tip adds M p/ρ at its axial position R + L + e₁ to the load along the whole beam.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies`, the tip body kept to second order; the
axial load from the hub motion does not act on the twist.
"""

from __future__ import annotations

import casadi as ca

from .base import Formulation, register


def motion_stiffness_energy(ctx) -> ca.SX:
    """½∫[∫ₓᴸ p dζ](v'² + w'²) dx with Meirovitch's force density p."""
    spin_squared = ctx.omega[1] ** 2 + ctx.omega[2] ** 2
    g_r, g_l = ctx.load_shapes
    root_term = ctx.rhoA * ctx.L * (-ctx.accel[0] + ctx.R * spin_squared)
    span_term = ctx.rhoA * ctx.L**2 * spin_squared
    tip = ctx.tip_load(lambda position: -ctx.accel[0] + position * spin_squared)
    return ctx.slope_energy([(root_term, g_r), (span_term, g_l), *tip])


BANERJEE = register(
    Formulation(
        key="banerjee",
        school="Meirovitch; Banerjee & Dickens; Banerjee & Lemak",
        reference="Meirovitch 1967, 1991; Banerjee & Dickens 1990; Sharf Eqs. 43-50",
        classification="DF-1 with u = 0 / SE-2",
        axial="rigid",
        axial_coordinate=None,
        axial_strain=None,
        stiffening=motion_stiffness_energy,
        stiffening_enters="½∫[∫ₓᴸ p dζ](v'² + w'²), p from hub velocities and accelerations",
        character="linear, depends on hub velocities and accelerations",
        energy_conserving=False,
    )
)
