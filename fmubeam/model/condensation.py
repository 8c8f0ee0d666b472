"""Quasi-static axial coordinates: algebraic unknowns solved inside the equations.

The axial coordinates a of a beam carry frequencies two orders of magnitude above the
bending ones (hundreds to thousands of rad/s), which makes every model that keeps them as
states stiff, while what they do for the bending is slow: the stretch follows the loads of
the current motion. Their Lagrange equations

    M_aa ä + M_ab q̈ = f_a(q, a, q̇, ȧ, t)

are replaced by the quasi-static limit M_aa ä → 0 (the inertia of the axial coordinates'
own acceleration dropped, everything else kept: centrifugal, Coriolis and Euler loads, the
coupling M_ab q̈ to the bending accelerations), so a is an algebraic unknown of an index-1
DAE, and the remaining coordinates q (bending, and the hub angle of a free hub) keep

    M_qq q̈ = f_q(q, a, q̇, ȧ, t).

The unit stays an explicit ODE of (q, q̇): for given (q, q̇, t) the equations are solved in
the generated code by a fixed number of unrolled fixed-point steps,

    M_qq(a_k) q̈_k = f_q(a_k),    a_{k+1} = a_k + K⁻¹ [f_a(a_k) − M_aq(a_k) q̈_k],

with K = −∂f_a/∂a at rest (the axial stiffness, a function of the parameters only). Besides
K a the equations depend on a only through the inertia loads, relative size ρΩ²L²/EA (below
5e-4 on the benchmark beams), so each step gains three to four digits and one step
(``iterations = 1``) is enough. Measured on the exact formulation with 4 bending functions,
Wu & Haug's beam spun up to 10 rad/s, 0–30 s: one step is 1.28e-7 m and two steps 1.29e-7
m from the same model with the stretch as stiff states.

The axial *rates* matter as well: the Coriolis load 2ω ρ ȧ of the stretch rate acts on the
bending; without ȧ the same comparison gives 2.2e-4 m, as much as dropping the stretch
altogether (2.8e-4 m). ȧ is the time derivative of the
solution a(q, q̇, ω, ω̇) along the motion, computed exactly by forward differentiation of
the unrolled step in the direction (q̇, q̈, ω̇, ω̈) (ω̈ zero for hub rates that are inputs);
the last solve for q̈ then uses (a, ȧ). Left out: M_aa ä, the inertia of the axial
coordinates' own acceleration (relative size (ω_bending / ω_axial)² of the stretch, below
1e-4), which is why energy and angular momentum of a free hub are conserved only to the
drift measured in ``docs/accuracy.md``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca

if TYPE_CHECKING:
    from fmubeam.model.hub import HubKind

DEFAULT_ITERATIONS = 1
DEFAULT_RATE_PASSES = 1


@dataclass(frozen=True)
class QuasiStatic:
    """Which coordinates of a model's Q are algebraic (``start``, ``count``), their
    stiffness K(p) (None: from the mechanics, which must then be SX) and how hard the
    generated code works on them."""

    start: int
    count: int
    stiffness: ca.Function | None = None
    iterations: int = DEFAULT_ITERATIONS
    rate_passes: int = DEFAULT_RATE_PASSES

    def __post_init__(self) -> None:
        if self.count < 1 or self.start < 0:
            raise ValueError("quasi-static coordinates need start >= 0 and count >= 1")
        if self.iterations < 1 or self.rate_passes < 0:
            raise ValueError("quasi-static solve needs iterations >= 1 and rate_passes >= 0")

    def covers(self, index: int) -> bool:
        """Whether entry ``index`` of Q is algebraic."""
        return self.start <= index < self.start + self.count


def axial_stiffness(mechanics: ca.Function, algebraic: QuasiStatic) -> ca.Function:
    """K(p) = −∂f_a/∂a at rest (every coordinate, rate and hub motion zero), from the SX
    mechanics ``(Q, Q̇, motion..., p) -> (M, f)``."""
    arguments = [ca.SX.sym(f"arg{i}", mechanics.sparsity_in(i)) for i in range(mechanics.n_in())]
    Q = arguments[0]
    force = mechanics(*arguments)[1]
    rows = range(algebraic.start, algebraic.start + algebraic.count)
    jacobian = -ca.jacobian(force[list(rows)], Q[list(rows)])
    at_rest = arguments[:-1]
    stiffness = ca.substitute(
        jacobian, ca.vertcat(*at_rest), ca.SX.zeros(ca.vertcat(*at_rest).sparsity())
    )
    return ca.Function("axial_stiffness", [arguments[-1]], [ca.densify(stiffness)])


def motion_rates(kind: HubKind, t: ca.MX, motion: dict[str, ca.MX]) -> list[ca.MX]:
    """Time derivatives of the given hub-motion arguments, in the order of ``motion``:
    exact for a prescribed profile of t, ω̇ = α for inputs (whose own derivatives are
    unknown and taken as zero), zero for a constant spin or a free hub's torque."""
    rates = {name: ca.MX.zeros(value.sparsity()) for name, value in motion.items()}
    if kind.rate_is_alpha and "omega" in motion:
        rates["omega"] = motion["alpha"]
    if "alpha" in motion:
        rates["alpha"] = kind.alpha_rate(t, motion["alpha"])
    return list(rates.values())


def _index_sets(total: int, algebraic: QuasiStatic) -> tuple[list[int], list[int]]:
    alg = list(range(algebraic.start, algebraic.start + algebraic.count))
    return [i for i in range(total) if i not in alg], alg


def _assemble(total: int, differential: list[int], algebraic: list[int], d_part, a_part) -> ca.MX:
    """The full coordinate vector from its differential and algebraic parts."""
    pieces = [None] * total
    for k, i in enumerate(differential):
        pieces[i] = d_part[k]
    for k, i in enumerate(algebraic):
        pieces[i] = a_part[k]
    return ca.vertcat(*pieces)


def quasi_static_solution(
    mechanics: ca.Function,
    algebraic: QuasiStatic,
    Q_d: ca.MX,
    Qd_d: ca.MX,
    motion: Sequence[ca.MX],
    motion_rates: Sequence[ca.MX],
    p: ca.MX,
    linear_solver: str = "qr",
) -> tuple[ca.MX, ca.MX, ca.MX]:
    """(Q, Q̇, Q̈) of the whole model from the differential coordinates and rates.

    ``motion`` are the given hub-motion arguments of ``mechanics`` and ``motion_rates``
    their time derivatives (zero where unknown, e.g. for inputs). The algebraic entries of
    Q̈ are zero (their inertia is what the quasi-static limit drops). ``linear_solver`` is
    CasADi's linear solver of the small systems ("symbolicqr" when the result is to be
    expanded to SX).
    """
    total = mechanics.size1_in(0)
    differential, alg = _index_sets(total, algebraic)
    n_d = len(differential)
    stiffness = algebraic.stiffness
    if stiffness is None:
        stiffness = axial_stiffness(mechanics, algebraic)

    # one symbolic function, differentiated along the motion for the axial rates
    q_s, qd_s = ca.MX.sym("q", n_d), ca.MX.sym("qd", n_d)
    motion_s = [ca.MX.sym(f"m{i}", m.sparsity()) for i, m in enumerate(motion)]
    rates_s = [ca.MX.sym(f"dm{i}", m.sparsity()) for i, m in enumerate(motion)]
    p_s = ca.MX.sym("p", p.sparsity())
    K = stiffness(p_s)

    def evaluate(a: ca.MX, a_rate: ca.MX) -> tuple[ca.MX, ca.MX]:
        """Mass matrix and force at the given axial coordinates and rates."""
        return mechanics(
            _assemble(total, differential, alg, q_s, a),
            _assemble(total, differential, alg, qd_s, a_rate),
            *motion_s,
            p_s,
        )

    a, a_rate = ca.MX.zeros(algebraic.count), ca.MX.zeros(algebraic.count)
    arguments = ca.vertcat(q_s, qd_s, *motion_s)
    for _ in range(max(algebraic.rate_passes, 1)):
        for _ in range(algebraic.iterations):
            mass, force = evaluate(a, a_rate)
            qdd = ca.solve(mass[differential, differential], force[differential], linear_solver)
            residual = force[alg] - ca.mtimes(mass[alg, differential], qdd)
            a = a + ca.solve(K, residual, linear_solver)
        if algebraic.rate_passes:
            a_rate = ca.jtimes(a, arguments, ca.vertcat(qd_s, qdd, *rates_s))
    mass, force = evaluate(a, a_rate)
    qdd = ca.solve(mass[differential, differential], force[differential], linear_solver)
    solve = ca.Function(
        "quasi_static",
        [q_s, qd_s, *motion_s, *rates_s, p_s],
        [a, a_rate, qdd],
    )
    a, a_rate, qdd = solve(Q_d, Qd_d, *motion, *motion_rates, p)
    Q = _assemble(total, differential, alg, Q_d, a)
    Qd = _assemble(total, differential, alg, Qd_d, a_rate)
    Qdd = _assemble(total, differential, alg, qdd, ca.MX.zeros(algebraic.count))
    return Q, Qd, Qdd
