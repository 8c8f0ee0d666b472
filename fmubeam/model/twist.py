"""Torsion of the geometrically exact beam (``exact`` with ``Modes.torsion`` functions).

The section's material frame is the twist-free frame of the tangent, C = Rz(ψ)Ry(−θ),
turned about the tangent by β = χ + φ: χ(X) = −∫₀ˣ ψ' sin θ dX undoes the twist-free
frame's own turn about the tangent (it turns at the rate ψ' sin θ along a bent axis) and
φ(X) = Σ φᵢ(ξ) q_φᵢ is the elastic twist, φᵢ = sin((2i − 1)πξ/2), the clamped-free shaft
modes; with a body at the tip the last two are ξ − ξ²/2 and ξ, the static twists under a
uniform and a tip torque (the modes alone have no slope at the tip, where the body's
torque acts, and converge like 1/n: 2.6 % on the frequency of Kane's boom with a
2.25 kg·m² panel with four modes against 1e-11 with three modes and ξ; the uniform torque
is what unequal bending stiffnesses spread along a bent, twisted span). The material
curvatures, per unit undeformed length, are exactly (the Darboux vector of C·Rx(β) in its own axes)

    κ₁ = φ',   κ₂ = −θ' cos β + ψ' cos θ sin β,   κ₃ = θ' sin β + ψ' cos θ cos β,

so U = ½∫(EA ε² + GJ κ₁² + EI_y κ₂² + EI_z κ₃²) dX; with β = 0 the bending part is that
of the twist-free frame, ½∫(EI_y θ'² + EI_z cos²θ ψ'²), which the mass points of
:mod:`fmubeam.model.pointwise` carry: this module adds the difference and GJ's share. The
section's rotary inertia about the tangent adds T = ½∫ρI_p ω₁² dX with
ω₁ = Ω·t + ψ̇ sin θ + χ̇ + φ̇ (the bending rotary inertia stays out, as in every
Euler–Bernoulli formulation here). Both are written at the points' Gauss rule, χ by its
running integral, and their Lagrange terms are CasADi's derivatives of these two scalars.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from fmubeam.model.contract import Variable
from fmubeam.model.kinematics import polynomial_shape
from fmubeam.model.points import INPLANE, OUTOFPLANE, PointKinematics

RIGID = {"GJ": None, "rhoIp": None, "torsion": 0}  # the fields of a torsionally rigid request


def without_rigid_torsion(fields: dict) -> dict:
    """A beam's or modes' ``asdict`` without the torsion entries at their rigid values, so
    a request without torsion reads as it did before torsion existed."""
    return {k: v for k, v in fields.items() if k not in RIGID or v != RIGID[k]}


def check_torsion(treatment, modes, beam, free: bool) -> None:
    """Torsion (``modes.torsion`` > 0) exists in ``exact`` and in the modal formulations
    (no pointwise kinematics other than exact's, ``treatment.kinematics``), with both
    bending planes, a beam with GJ and rhoIp, a prescribed hub motion and the axial
    coordinates as states."""
    if not modes.torsion:
        return
    problems = []
    if treatment.kinematics not in (None, "exact"):
        problems.append(
            f'the {treatment.kinematics!r} strain basis (allowed: axial_basis "auto", '
            '"rod" or "complete", or the formulation exact)'
        )
    if not (modes.inplane and modes.outofplane):
        problems.append("a planar model (allowed: inplane >= 1 and outofplane >= 1)")
    if beam.GJ is None:
        problems.append("a beam without GJ and rhoIp (allowed: both given)")
    if free:
        problems.append("a free hub (allowed: a prescribed hub motion)")
    if treatment.quasi_static:
        problems.append('axial_field "quasi_static" (allowed: "auto" or "dynamic")')
    if problems:
        raise ValueError(f"torsion = {modes.torsion} cannot be had with " + "; ".join(problems))


def carries_a_body(tip) -> bool:
    """Whether the twist basis takes the static twists of :func:`twist_field`: a body of
    some mass or inertia at the tip (``tip``, a TipBody or None)."""
    return tip is not None and (tip.mass > 0 or any(tip.inertia))


def with_twist_states(
    beam, count: int, positions: list[Variable], rates: list[Variable]
) -> list[Variable]:
    """The states: ``positions``, the ``count`` twist coordinates, ``rates``, their rates;
    nominals from a 0.01 rad twist and the shaft frequencies (2i − 1)(π/2)√(GJ/ρI_p)/L."""
    positions, rates = list(positions), list(rates)
    for i in range(count):
        frequency = (2 * i + 1) * np.pi / 2 * np.sqrt(beam.GJ / beam.rhoIp) / beam.L
        name, nominal = f"q.phi[{i + 1}]", 0.01 / (i + 1)
        positions.append(Variable(name, 0.0, "rad", f"twist coordinate {i + 1}", nominal=nominal))
        rates.append(Variable("d" + name, 0.0, "rad/s", f"rate of twist coordinate {i + 1}",
                              nominal=nominal * frequency))  # fmt: skip
    return positions + rates


@dataclass(frozen=True)
class TwistField:
    """The twist functions at the points (``table``, N × n), their slopes in ξ
    (``slope``) and their values at the tip (``tip``, n)."""

    table: np.ndarray
    slope: np.ndarray
    tip: np.ndarray

    @property
    def count(self) -> int:
        return self.tip.size


def twist_field(count: int, xi: np.ndarray, tip_loaded: bool) -> TwistField:
    """``count`` clamped-free twist functions at ``xi``; ``tip_loaded``: the last two are
    the static twists under a uniform torque, ξ − ξ²/2, and under a tip torque, ξ (the last
    alone with one function)."""
    if count < 1:
        raise ValueError(f"a twist field needs at least one function, got {count}")
    k = (2 * np.arange(1, count + 1) - 1) * np.pi / 2

    def shapes(x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        values, slopes = np.sin(np.outer(x, k)), np.cos(np.outer(x, k)) * k
        if tip_loaded:
            values[:, -1], slopes[:, -1] = x, 1.0
            if count > 1:
                values[:, -2], slopes[:, -2] = x - x**2 / 2, 1.0 - x
        return values, slopes

    table, slope = shapes(np.asarray(xi, dtype=float))
    return TwistField(table, slope, shapes(np.array([1.0]))[0][0])


@dataclass(frozen=True)
class TwistTerms:
    """What torsion adds to the mass-point mechanics, MX: the mass matrix and force of its
    Lagrange terms (all coordinates), the twist functions' tip values and the twist
    coordinates with their rates (and accelerations for the outputs)."""

    mass: ca.MX
    force: ca.MX
    tip: np.ndarray
    q: ca.MX
    qd: ca.MX
    qdd: ca.MX | None = None


def _section(kin: PointKinematics, twist: TwistField, counts: tuple[int, ...], q, L):
    """ψ, ψ', θ, θ', β, φ' at the points and the tangents t (3 columns) for coordinates q."""
    starts = np.cumsum([0, *counts])
    fields = {(f.group, f.power): f for f in kin.strain}

    def value(group: int, power: int):
        f = fields[(group, power)]
        return L**f.power * ca.mtimes(ca.DM(f.table), q[starts[group] : starts[group + 1]])

    psi, kappa = value(INPLANE, -1), value(INPLANE, -2)
    theta, bend = value(OUTOFPLANE, -1), value(OUTOFPLANE, -2)
    qt = q[starts[3] : starts[4]]
    chi = -L * ca.mtimes(ca.DM(kin.rule.running), kappa * ca.sin(theta))
    beta = chi + ca.mtimes(ca.DM(twist.table), qt)
    twist_rate = ca.mtimes(ca.DM(twist.slope), qt) / L
    tangent = [ca.cos(theta) * ca.cos(psi), ca.cos(theta) * ca.sin(psi), ca.sin(theta)]
    return psi, kappa, theta, bend, beta, twist_rate, tangent


def twist_functions(
    kin: PointKinematics, twist: TwistField, ei_shape: tuple[float, ...]
) -> tuple[ca.Function, ca.Function]:
    """(Q, Q̇, Q̈, Ω, Ω̇, L, GJ, EI, EI_w, ρI_p) → (M, f) of torsion's Lagrange terms and
    → (T, ΔU, h, ḣ) for the outputs: the rotary kinetic energy, the strain energy added to
    the twist-free frame's, the section's angular momentum about its tangent (hub frame)
    and its rate. Q = (axial, in-plane, out-of-plane, twist coordinates)."""
    counts = (*kin.counts, twist.count)
    n = sum(counts)
    Q, Qd, Qdd = (ca.MX.sym(name, n) for name in ("Q", "Qd", "Qdd"))
    omega, alpha = ca.MX.sym("omega", 3), ca.MX.sym("alpha", 3)
    L, GJ, EI, EI_w, rho_ip = (ca.MX.sym(name) for name in ("L", "GJ", "EI", "EI_w", "rhoIp"))
    psi, kappa, theta, bend, beta, twist_rate, tangent = _section(kin, twist, counts, Q, L)
    weights = L * ca.DM(kin.rule.w)
    ei = ca.DM(polynomial_shape(ei_shape, kin.rule.xi))
    cos_theta = ca.cos(theta)
    k2 = -bend * ca.cos(beta) + kappa * cos_theta * ca.sin(beta)
    k3 = bend * ca.sin(beta) + kappa * cos_theta * ca.cos(beta)
    density = GJ * twist_rate**2 + ei * (
        EI_w * (k2**2 - bend**2) + EI * (k3**2 - (cos_theta * kappa) ** 2)
    )
    added = 0.5 * ca.dot(weights, density)
    psi_rate = ca.jtimes(psi, Q, Qd)
    spin = sum(omega[k] * tangent[k] for k in range(3))
    about = spin + psi_rate * ca.sin(theta) + ca.jtimes(beta, Q, Qd)  # ω₁ at the points
    kinetic = 0.5 * rho_ip * ca.dot(weights, about**2)
    momentum = ca.gradient(kinetic, Qd)
    mass = ca.jacobian(momentum, Qd)
    force = ca.gradient(kinetic - added, Q) - ca.mtimes(ca.jacobian(momentum, Q), Qd)
    force -= ca.mtimes(ca.jacobian(momentum, omega), alpha)
    h = ca.vertcat(*[rho_ip * ca.dot(weights, about * tangent[k]) for k in range(3)])
    h_rate = ca.jtimes(h, Q, Qd) + ca.jtimes(h, Qd, Qdd) + ca.jtimes(h, omega, alpha)
    inputs = [Q, Qd, Qdd, omega, alpha, L, GJ, EI, EI_w, rho_ip]
    names = ["Q", "Qd", "Qdd", "omega", "alpha", "L", "GJ", "EI", "EI_w", "rhoIp"]
    return (
        ca.Function("twist_mechanics", inputs, [mass, force], names, ["M", "f"]),
        ca.Function("twist_outputs", inputs, [kinetic, added, h, h_rate], names,
                    ["T", "U", "h", "h_rate"]),
    )  # fmt: skip


def twist_terms(
    kin: PointKinematics,
    twist: TwistField,
    ei_shape: tuple[float, ...],
    parameters: dict,
    q: ca.MX,
    qd: ca.MX,
    omega: list,
    alpha: list,
    qdd: ca.MX | None = None,
) -> tuple[TwistTerms, list]:
    """:class:`TwistTerms` for the beam's coordinates q (all groups, twist last) under the
    hub's ``omega`` and ``alpha`` (3-lists), and the outputs' (T, ΔU, h, ḣ)."""
    mechanics, outputs = twist_functions(kin, twist, ei_shape)
    p = parameters
    given = [ca.vertcat(*omega), ca.vertcat(*alpha), p["L"], p["GJ"], p["EI"], p["EI_w"]]
    given.append(p["rhoIp"])
    acceleration = ca.MX.zeros(q.numel()) if qdd is None else qdd
    mass, force = mechanics(q, qd, acceleration, *given)
    made = outputs(q, qd, acceleration, *given)
    nt = twist.count
    terms = TwistTerms(
        mass, force, twist.tip, q[-nt:], qd[-nt:], None if qdd is None else qdd[-nt:]
    )
    return terms, list(made)
