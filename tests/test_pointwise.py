"""Beam kinematics at quadrature points: the running integral, the corrected bending basis,
and the point-mass form of Lagrange's equations against CasADi's differentiation of T."""

from __future__ import annotations

from types import SimpleNamespace

import casadi as ca
import numpy as np
import pytest

from fmubeam.model import formulations
from fmubeam.model.modes import STATIC_LOAD_SHAPES, corrected_bending_shapes, default_quadrature
from fmubeam.model.points import point_rule
from fmubeam.model.pointwise import KINEMATICS, point_mechanics, pointwise_energies
from fmubeam.model.tip import TipSymbols, tip_body_terms


def test_running_integral_is_exact_for_polynomials_below_the_point_count() -> None:
    rule = point_rule(12)
    for degree in (0, 3, 11):
        values = rule.running @ rule.xi**degree
        assert np.allclose(values, rule.xi ** (degree + 1) / (degree + 1), atol=1e-14)
    assert np.sum(rule.w) == pytest.approx(1.0, abs=1e-15)


def test_corrected_basis_is_orthonormal_and_holds_the_uniform_load_deflection() -> None:
    quad = default_quadrature()
    shapes = corrected_bending_shapes(6, quad.xi)
    gram = (shapes[0] * quad.w) @ shapes[0].T
    assert np.allclose(gram, np.eye(6), atol=1e-8)
    # The uniform-load deflection ξ²(6 − 4ξ + ξ²)/24 lies in the span: its least-squares
    # residual is round-off, bounded by the machine epsilon times the basis's condition
    # number times the target's size (a shape outside the span, e.g. ξ⁶, leaves 6 % of
    # it). Projecting with the Gram matrix taken as I would leave ‖G − I‖ of it instead,
    # 3.5e-10 on one machine and another number on the next.
    target = np.polynomial.Polynomial(STATIC_LOAD_SHAPES[0])(quad.xi)
    basis = shapes[0].T
    coefficients = np.linalg.lstsq(basis, target, rcond=None)[0]
    residual = np.max(np.abs(basis @ coefficients - target))
    bound = 100 * np.finfo(float).eps * np.linalg.cond(basis) * np.max(np.abs(target))
    assert residual < bound
    outside = quad.xi**6
    assert np.max(np.abs(basis @ np.linalg.lstsq(basis, outside, rcond=None)[0] - outside)) > (
        1e6 * bound
    )


def _symbols(na: int, nv: int, nw: int) -> SimpleNamespace:
    sizes = (("qa", na), ("qv", nv), ("qw", nw), ("qda", na), ("qdv", nv), ("qdw", nw))
    c = SimpleNamespace(**{name: ca.SX.sym(name, size) for name, size in sizes})
    c.q, c.qd = ca.vertcat(c.qa, c.qv, c.qw), ca.vertcat(c.qda, c.qdv, c.qdw)
    return c


def _parameters() -> dict[str, ca.SX]:
    keys = ("L", "R", "rhoA", "EA", "EI", "EI_w", "J", "m", "e", "I", "eta")
    return {k: ca.SX.sym(k, 3 if k in ("e", "I") else 1) for k in keys}


VALUES = {"L": 10.0, "R": 0.7, "rhoA": 1.2, "EA": 2.8e7, "EI": 1.4e4, "EI_w": 9.0e3, "J": 40.0,
          "m": 3.0, "e": [0.4, -0.3, 0.2], "I": [0.5, 2.0, 1.5], "eta": 0.01}  # fmt: skip
CASES = [(k, h, False) for k in KINEMATICS for h in ("prescribed3d", "free")]
CASES += [("exact", h, True) for h in ("prescribed3d", "free")]


@pytest.mark.parametrize(("kinematics", "hub", "appended"), CASES)
def test_point_mechanics_are_lagrange_equations_of_the_kinetic_energy(
    kinematics: str, hub: str, appended: bool
) -> None:
    """M and f in d'Alembert's form (MX) equal those CasADi derives from T and U (SX); with
    ``appended`` a body at the tip (offset and inertia on every axis: T of
    :func:`fmubeam.model.tip.tip_body_terms` at exact's order) and Kelvin–Voigt damping (the
    force −η ∂D/∂q̇ of the energies' dissipation function)."""
    c = _symbols(2, 3, 2 if hub == "prescribed3d" else 0)
    par = _parameters()
    free = hub == "free"
    omega, alpha, accel = ca.SX.sym("w", 3), ca.SX.sym("dw", 3), ca.SX.sym("a", 3)
    theta_d = ca.SX.sym("theta_d")
    if free:
        omega, alpha, accel = ca.vertcat(0, 0, theta_d), ca.SX.zeros(3), ca.SX.zeros(3)
    shapes = ((1.0, -0.3), (1.0, 0.2), (1.0,))
    energies = pointwise_energies(kinematics, c, par, shapes, omega, accel, tip_loaded=appended)
    q, qd = c.q, c.qd
    kinetic, potential = energies.kinetic, energies.strain + energies.translation
    if appended:
        body = TipSymbols(par["m"], par["e"], par["I"])
        order = formulations.get("exact").body_kinetic_order  # None: untruncated
        terms = tip_body_terms(body, energies.tip, energies.tip_angles, omega, accel, q, qd, order)
        kinetic, potential = kinetic + terms.kinetic, potential + terms.translation
    if free:
        Q, Qd = ca.vertcat(ca.SX.sym("theta"), q), ca.vertcat(theta_d, qd)
        kinetic = kinetic + 0.5 * par["J"] * theta_d**2
        inputs = [Q, Qd]
    else:
        Q, Qd = q, qd
        inputs = [Q, Qd, omega, alpha, accel]
    momentum = ca.gradient(kinetic, Qd)
    force = ca.gradient(kinetic, Q) - ca.gradient(potential, Q) - ca.jtimes(momentum, Q, Qd)
    if not free:
        force -= ca.jtimes(momentum, omega, alpha)
    if appended:
        damping = -par["eta"] * ca.gradient(energies.dissipation, qd)
        force += ca.vertcat(0, damping) if free else damping
    p = ca.vertcat(*par.values())
    by_ad = ca.Function("ad", [*inputs, p], [ca.jacobian(momentum, Qd), force])

    mx = [ca.MX.sym(f"i{k}", s.sparsity()) for k, s in enumerate(inputs)]
    p_mx = ca.MX.sym("p", p.sparsity())
    values, start = {}, 0
    for key, symbol in par.items():
        values[key] = p_mx[start : start + symbol.numel()]
        start += symbol.numel()
    body_mx = TipSymbols(values["m"], values["e"], values["I"]) if appended else None
    eta = values["eta"] if appended else None
    if free:
        zero = [ca.MX(0)] * 3
        spin = [ca.MX(0), ca.MX(0), mx[1][0]]
        mass, force = point_mechanics(
            energies.points, values, shapes, mx[0][1:], mx[1][1:], spin, zero, zero,
            values["J"], body_mx, eta,
        )  # fmt: skip
    else:
        motion = [[m[k] for k in range(3)] for m in mx[2:]]
        mass, force = point_mechanics(
            energies.points, values, shapes, mx[0], mx[1], *motion, body=body_mx, eta=eta
        )
    by_points = ca.Function("points", [*mx, p_mx], [mass, force])

    rng = np.random.default_rng(3)
    numbers = [rng.normal(scale=0.05, size=s.numel()) for s in inputs]
    parameters = np.hstack([VALUES[key] for key in par])
    m1, f1 = (np.array(x) for x in by_points(*numbers, parameters))
    m2, f2 = (np.array(x) for x in by_ad(*numbers, parameters))
    assert np.allclose(m1, m2, rtol=1e-12, atol=1e-12 * np.abs(m2).max())
    assert np.allclose(f1, f2, rtol=1e-10, atol=1e-10 * np.abs(f2).max())
