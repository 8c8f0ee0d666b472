"""The mechanics and outputs stage of a beam made of mass points.

When the energies stage gives the beam as mass points (``BeamEnergies.points``, the strain
basis of :mod:`fmubeam.model.pointwise`), Lagrange's equations are not derived by
differentiating the SX kinetic energy: :func:`fmubeam.model.pointwise.point_mechanics`
writes the same equations in d'Alembert's form as an MX graph (matrix products over the
points, loops in the generated code). This module makes the typed
:class:`~fmubeam.model.contract.Mechanics` from them, with the same named inputs,
parameters and outputs as the SX path of :mod:`fmubeam.model.assembly`, and
:func:`expanded` turns the mechanics into straight-line SX code where that runs faster and
still builds in seconds (the comment above it).
"""

from __future__ import annotations

from collections.abc import Sequence

import casadi as ca

from fmubeam.model.beam import BeamProperties
from fmubeam.model.contract import Mechanics, Variable
from fmubeam.model.formulations.base import Formulation
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.model.mount import BeamKinetics, on_bus, rotation
from fmubeam.model.outputs import OutputParts, output_candidates
from fmubeam.model.points import PointKinematics
from fmubeam.model.pointwise import axial_stiffness, point_mechanics, point_outputs
from fmubeam.model.tip import TipSymbols
from fmubeam.model.twist import carries_a_body, twist_field, twist_terms


def _parameter_values(
    symbols: dict[str, ca.SX],
    declared: Sequence[tuple[Variable, ca.SX]],
    fixed: dict[str, float],
    p: ca.MX,
) -> dict[str, ca.MX]:
    """The physical parameters by equation key as MX: an entry of p, or the number a fixed
    parameter (or one the model does not declare) has."""
    kept = [(v, s) for v, s in declared if v.name not in fixed]
    values: dict[str, ca.MX] = {}
    for key, symbol in symbols.items():
        variable = next((v for v, s in declared if ca.is_equal(s, symbol)), None)
        if variable is None:  # a number in every model of this kind
            values[key] = ca.MX(float(ca.evalf(symbol)))
        elif variable.name in fixed:
            values[key] = ca.MX(fixed[variable.name])
        else:
            values[key] = p[[v.name for v, _ in kept].index(variable.name)]
    return values


def _vectors(motion: dict[str, ca.MX]) -> tuple[list, list, list]:
    """omega, alpha, accel as 3-lists (a planar spin is the third component, a missing
    input zero)."""
    zero = ca.MX(0)
    vectors = []
    for name in ("omega", "alpha", "accel"):
        value = motion.get(name)
        if value is None or value.numel() == 0:
            vectors.append([zero, zero, zero])
        elif value.numel() == 1:
            vectors.append([zero, zero, value])
        else:
            vectors.append([value[k] for k in range(3)])
    return vectors[0], vectors[1], vectors[2]


# The fields of BeamKinetics by the names point_outputs gives them.
BEAM_KINETICS = ("force", "moment", "H", "kinetic", "mass", "first_moment", "linear_momentum")


def _body(values: dict[str, ca.MX]) -> TipSymbols:
    """The tip body's parameters as MX; those a planar model does not have are zeros."""

    def part(name: str) -> ca.MX:
        return ca.vertcat(*[values.get(f"{name}_{i}", ca.MX(0)) for i in (1, 2, 3)])

    return TipSymbols(values["tip_mass"], part("tip_offset"), part("tip_inertia"))


def point_mechanics_of(
    kin: PointKinematics,
    spec: Formulation,
    beam: BeamProperties,
    hub: HubMotion,
    modes: Modes,
    coordinates: Sequence[str],
    motion_sizes: dict[str, int],
    parameters: tuple[dict[str, ca.SX], Sequence[tuple[Variable, ca.SX]], dict[str, float]],
    wanted: Sequence[str],
) -> Mechanics:
    """The typed mechanics of a mass-point beam: (Q, Q̇, motion, p) → (M, rhs) and
    (Q, Q̇, Q̈, motion, p) → y for the outputs ``wanted`` (``hub.theta`` left out).

    ``parameters`` are the equation-key symbols, the declared (variable, symbol) pairs and
    the fixed values of the request; fixed ones become numbers, the others entries of p.
    """
    symbols, declared, fixed = parameters
    kept = tuple(v for v, _ in declared if v.name not in fixed)
    n = len(coordinates)
    Q, Qd, Qdd = ca.MX.sym("Q", n), ca.MX.sym("Qd", n), ca.MX.sym("Qdd", n)
    motion = {name: ca.MX.sym(name, size) for name, size in motion_sizes.items()}
    p = ca.MX.sym("p", len(kept))
    values = _parameter_values(symbols, declared, fixed, p)
    shapes = (beam.rhoA_shape, beam.EI_shape, beam.EA_shape)
    body = _body(values) if beam.tip is not None else None
    eta = values["eta"] if beam.damping is not None else None
    zero = [ca.MX(0)] * 3
    field = None
    if modes.torsion:  # never with a free hub (checked with the request)
        field = twist_field(modes.torsion, kin.rule.xi, carries_a_body(beam.tip))
    if hub.kind == "free":  # Q = (θ, q), ω = θ̇, the applied torque on the hub row
        q, qd, qdd = Q[1:], Qd[1:], Qdd[1:]
        omega, alpha, accel = [zero[0], zero[0], Qd[0]], [zero[0], zero[0], Qdd[0]], zero
        mass, force = point_mechanics(
            kin, values, shapes, q, qd, omega, zero, zero, values["J"], body, eta
        )
        force = force + ca.vertcat(motion["torque"], ca.MX.zeros(q.numel()))
    else:
        q, qd, qdd = Q, Qd, Qdd
        omega, alpha, accel = _vectors(motion)
        twist = None
        if field is not None:
            twist = twist_terms(kin, field, beam.EI_shape, values, q, qd, omega, alpha)[0]
        mass, force = point_mechanics(
            kin, values, shapes, q, qd, omega, alpha, accel, body=body, eta=eta, twist=twist
        )
    measured = None
    if field is not None:
        measured = twist_terms(kin, field, beam.EI_shape, values, q, qd, omega, alpha, qdd)
    made = point_outputs(kin, values, shapes, q, qd, qdd, omega, alpha, accel, body, measured)
    kinetics = BeamKinetics(*(made[name] for name in BEAM_KINETICS))
    hub_omega, hub_alpha = ca.vertcat(*omega), ca.vertcat(*alpha)
    if hub.mount is not None:  # in bus axes, about the bus's reference point
        position, angles = (
            ca.vertcat(*[values[f"mount_{part}_{i}"] for i in (1, 2, 3)])
            for part in ("position", "angle")
        )
        matrix = rotation(angles)
        hub_omega, hub_alpha = ca.mtimes(matrix, hub_omega), ca.mtimes(matrix, hub_alpha)
        kinetics = on_bus(matrix, position, hub_omega, kinetics)
    parts = OutputParts(
        tip=made["tip"],
        tip_axial_offset=0,
        kinetic=kinetics.kinetic,
        strain=made["strain"],
        H=kinetics.momentum,
        force=kinetics.force,
        moment=kinetics.moment,
        omega3=omega[2],
        alpha3=hub_alpha[2],
        parameters=values,
        hub_omega3=hub_omega[2],
        twist=made["twist"],
        angles=made["angles"],
    )
    candidates = output_candidates(spec, hub, modes, parts)
    y = [candidates[name] for name in wanted if name != "hub.theta"]
    names = [*motion]
    algebraic = tuple(c for c in coordinates if c.startswith(f"q.{spec.axial_coordinate}["))
    return Mechanics(
        hub_kind=hub.kind,
        coordinates=tuple(coordinates),
        motion=tuple(motion_sizes.items()),
        parameters=kept,
        function=ca.Function(
            "mechanics",
            [Q, Qd, *motion.values(), p],
            [mass, force],
            ["Q", "Qd", *names, "p"],
            ["M", "rhs"],
            {"cse": True},
        ),
        outputs=ca.Function(
            "outputs",
            [Q, Qd, Qdd, *motion.values(), p],
            [ca.vertcat(*y) if y else ca.MX.zeros(0)],
            ["Q", "Qd", "Qdd", *names, "p"],
            ["y"],
        ),
        stiffness=ca.Function(
            "axial_stiffness", [p], [axial_stiffness(kin, values["EA"], values["L"], beam.EA_shape)]
        )
        if algebraic
        else None,
    )


# The mass-point mechanics with their axial coordinates as states are expanded from MX
# (loops over the points, calls) to straight-line SX code, which runs faster
# (benchmarks/cured_cost.py for the DF-1 strains, benchmarks/exact_cost.py for exact). With
# condensed axial coordinates the whole right-hand side and outputs are expanded instead
# (straight_line; expanding the mechanics alone and differentiating them made the generated
# code take 17 s to compile): exact 4 + 3 on Kane's beam builds in 3.2 s of CPU (1.8 s as
# MX) and runs 4-5 times faster, but with derivatives=True its forward derivatives take
# 18 s (3.6 s as MX). Neither beyond EXPANSION_LIMIT instructions: cold
# builds with SX mechanics of 17 k to 35 k instructions took 4.2–5.8 s of CPU (exact 10 + 4
# functions, 29 k; nonlinear 10 + 10 out of and in the plane + 4, 35 k), while exact 8 + 8
# + 4 (48 k) is estimated by fmubeam.fmu.cost at 6 minutes of compiling and refused; as MX
# it builds in about a second.
EXPANDED_POINT_STRAINS = ("moderate", "green", "exact")
EXPANSION_LIMIT = 40_000
EXPAND_CONDENSED = True  # condensed axial coordinates: the right-hand side as SX (straight_line)


def expanded(function: ca.Function, strain: str) -> ca.Function:
    """The mechanics ``function`` of a beam with the axial strain ``strain`` as straight-line
    SX code if that strain is one of :data:`EXPANDED_POINT_STRAINS` and the code has at most
    :data:`EXPANSION_LIMIT` instructions; otherwise the MX function itself."""
    if strain not in EXPANDED_POINT_STRAINS:
        return function
    sx = function.expand()
    return sx if sx.n_instructions() <= EXPANSION_LIMIT else function


def straight_line(
    t: ca.MX, x: ca.MX, u: ca.MX, p: ca.MX, equations: tuple[ca.MX, ca.MX]
) -> tuple[ca.MX | None, ca.MX | None]:
    """A model's ``(xdot, y)`` of ``(t, x, u, p)`` as calls of two straight-line SX functions
    with common subexpressions eliminated (the linear solves in ``equations`` must be
    ``symbolicqr``), or ``(None, None)`` when that code has more than
    :data:`EXPANSION_LIMIT` instructions or cannot be expanded.

    Used for condensed axial coordinates: their right-hand side evaluates the mechanics
    twice and differentiates one of them, which as MX costs several times the SX code
    (exact 4 + 3 on Kane's beam: 20 µs against 4 µs per right-hand side). Two functions, so
    that an evaluation of the derivatives does not compute the outputs."""
    if not EXPAND_CONDENSED:
        return None, None
    arguments = [t, x, u, p]
    try:
        functions = [
            ca.Function(name, arguments, [expression]).expand(name, {"cse": True})
            for name, expression in zip(("derivatives", "outputs"), equations, strict=True)
        ]
    except RuntimeError:  # an operation without an SX form: the MX code stays
        return None, None
    if sum(f.n_instructions() for f in functions) > EXPANSION_LIMIT:
        return None, None
    xdot, y = (f(*arguments) for f in functions)
    return xdot, y
