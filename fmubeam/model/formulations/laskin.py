"""Laskin, Likins & Longman's quasi-steady axial field (Sharf §4.1, DF-2 / displacement).

u = u_qs + u_t (Eq. 36): the transient u_t is a modal coordinate and the quasi-steady
stretch u_qs is given, the solution of EA u_qs'' = −p with the centripetal load density
p = ρ(R + x + u_qs)(ω₂² + ω₃²) of the *current* hub rates (Eqs. 38-39), solved here as a
convergent series in ρΩ²L²/EA. Its load P_qs = EA u_qs' enters the elastic forces through
∫P_qs[u_t' + ½(v'² + w'²)]: the first part balances the centrifugal load on u_t (so u_t is
transient only), the second is the geometric stiffness G_ij of Laskin's Eqs. 23-25.
Linear in the coordinates, with coefficients that follow the hub rates; the hub itself
never feels these forces, so a free hub conserves angular momentum but not energy.

A body of mass M at the tip, its centre of mass e₁ beyond it along the beam, adds its
centripetal load to the quasi-steady field: EA u_qs'(L) = MΩ²(R + L + e₁ + u_qs(L)), the
load density p of a point at the body's axial position (the series then gains powers of
M/(ρA L)).

The output ``tip.u`` is the axial displacement of the tip, u_t(L) + u_qs(L) − u_f(L): the
coordinates are the stretch of the axis, and the foreshortening u_f = ½∫(v'² + w'²) dx of
the bent axis is subtracted (:func:`quasi_steady_tip_offset`).

Torsion (opt-in, ``Modes.torsion``) is the shared linear twist of
:func:`fmubeam.model.energies.twist_energies`, the tip body kept to second order; the
quasi-steady axial load does not act on the twist.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from .base import Formulation, register


def _load_ratio(ctx) -> ca.SX:
    """λ̂ = ρΩ²L²/EA with Ω² = ω₂² + ω₃², the small parameter of the quasi-steady series."""
    return ctx.rhoA * (ctx.omega[1] ** 2 + ctx.omega[2] ** 2) * ctx.L**2 / ctx.EA


def _weight(ctx, source: str, power: int) -> ca.SX:
    """The factor source · μᵏ of a term of the series (μ = M/(ρA L), the tip body's mass)."""
    value = {"R": ctx.R, "L": ctx.L}.get(source)
    if power == 0:
        return value
    if value is None:  # "e": the tip body's axial offset
        value = ctx.tip.offset[0]
    return value * (ctx.tip.mass / (ctx.rhoA * ctx.L)) ** power


def _load_terms(ctx) -> list[tuple[ca.SX, object]]:
    load_ratio = _load_ratio(ctx)
    terms = []
    for n, order in enumerate(ctx.quasi_steady_series, start=1):
        factor = ctx.EA / ctx.L * load_ratio**n
        terms += [(factor * _weight(ctx, *key), g) for key, (g, _) in order.items()]
    return terms


def quasi_steady_energy(ctx) -> ca.SX:
    """∫P_qs [u_t' + ½(v'² + w'²)] dx."""
    terms = _load_terms(ctx)
    return ctx.axial_work(terms) + ctx.slope_energy(terms)


def quasi_steady_tip_offset(ctx) -> ca.SX:
    """u_qs(L) − u_f(L), added to the transient tip displacement u_t(L).

    u_t + u_qs is the stretch of the axis (its strain is linear, and the load P_qs works on
    the foreshortening through the stiffening potential, not through u), so the axial tip
    displacement also subtracts the foreshortening u_f(L) = ½∫(v'² + w'²) dx, as in
    every other formulation with an axial field."""
    load_ratio = _load_ratio(ctx)
    total = ca.SX(0)
    for n, order in enumerate(ctx.quasi_steady_series, start=1):
        total += load_ratio**n * sum(_weight(ctx, *key) * a for key, (_, a) in order.items())
    foreshortening = ctx.slope_energy([(ca.SX(1), np.ones_like(ctx.quadrature.xi))])
    return total - foreshortening


LASKIN = register(
    Formulation(
        key="laskin",
        school="Laskin, Likins & Longman",
        reference="Laskin, Likins & Longman 1983; Sharf Eqs. 36-39",
        classification="DF-2 / displacement",
        axial="displacement",
        axial_coordinate="ut",
        axial_strain="linear",
        stiffening=quasi_steady_energy,
        tip_axial_offset=quasi_steady_tip_offset,
        stiffening_enters="u_qs' from the quasi-steady solution of EA u_qs'' = −p (Eqs. 38-39)",
        character="linear, depends on rates",
        energy_conserving=False,
    )
)
