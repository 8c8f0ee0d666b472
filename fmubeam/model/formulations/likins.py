"""Likins, Barbera & Baddeley's steady axial load (Sharf §3.1, DF-1 / SE-1 simplified).

The axial coordinate is dropped (assumption II) and of the nonlinear strain energy only the
term ½∫P(v'² + w'²) survives (Eqs. 24-26), with the axial load frozen at its steady value
for a nominal constant spin Ω (Eq. 27, here with the hub radius):
P(x) = ρΩ² ∫ₓᴸ (R + ζ) dζ. Linear, with constant coefficients: exact only once the spin
is steady at the nominal rate, too stiff before. The nominal rate is the parameter
``likins.Omega``: it takes the value of the prescribed profile's final rate
(``spinup.Omega_s``, or ``hub.Omega`` of a constant spin), also when that is set at run
time, unless it is set itself (a free or input hub has no profile: its start value, the
scene's Ω_s, holds).
A body of mass M at the tip adds its steady tension MΩ²(R + L + e₁) along the whole beam.

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies`, the tip body kept to second order; the
nominal axial load does not act on the twist (no twist–bending coupling but the body's).
"""

from __future__ import annotations

import casadi as ca

from .base import Formulation, register


def steady_load_energy(ctx) -> ca.SX:
    """½∫P(x)(v'² + w'²) dx with P from the nominal spin ``likins.Omega``."""
    omega = ctx.parameter("likins.Omega")
    g_r, g_l = ctx.load_shapes
    factor = ctx.rhoA * omega**2 * ctx.L
    terms = [(factor * ctx.R, g_r), (factor * ctx.L, g_l)]
    return ctx.slope_energy(terms + ctx.tip_load(lambda position: omega**2 * position))


LIKINS = register(
    Formulation(
        key="likins",
        school="Likins, Barbera & Baddeley",
        reference="Likins, Barbera & Baddeley 1973; Sharf Eqs. 24-27",
        classification="DF-1 / SE-1 simplified",
        axial="rigid",
        axial_coordinate=None,
        axial_strain=None,
        stiffening=steady_load_energy,
        stiffening_enters="½∫P(x)(v'² + w'²), P from a nominal constant spin Ω (Eq. 27)",
        character="linear; exact only at steady spin",
    )
)
