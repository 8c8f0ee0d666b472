"""Model assembly in stages: request → symbols → energies → Lagrange → outputs → model.

:func:`build_model` runs the stages in order; each is a function of the typed result of
the ones before it (the types are in :mod:`fmubeam.model.formulations.context`):

1. :func:`check_request` — the formulation, beam, hub motion, modes, outputs and fixed
   parameters, checked before any symbolic work;
2. :func:`declare_symbols` — coordinates, rates, given hub motion, parameters;
3. energies — :func:`fmubeam.model.energies.modal_energies` (modal tensors) or the
   formulation's own ``energies`` callable: T, U, the stiffening potential, first moment,
   tip position and angles, dissipation function; then :func:`with_tip_body` adds a body
   at the tip (:mod:`fmubeam.model.tip`) to T, the origin's potential and the first moment;
4. :func:`lagrange` — the hub coordinate of a free hub, then by CasADi's differentiation

       M(q) q̈ = ∂T/∂q − ∂U/∂q − (∂²T/∂q̇∂q) q̇ − (∂²T/∂q̇∂ω) ω̇ + Q,

   Q holding the Kelvin–Voigt damping force −η ∂D/∂q̇ of a damped beam;
5. :func:`output_expressions` — tip displacements, root loads, torque, energies, H (they
   may use the accelerations); with a mount in bus axes (:mod:`fmubeam.model.mount`);
6. :func:`mechanics_of` — fixed parameters folded in, the typed
   :class:`~fmubeam.model.contract.Mechanics`;
7. :func:`to_model` — the MX model: hub motion from t, u or p (a mounted root's from the
   bus's), q̈ from the solve stage (a QR solve inside the generated code unless the
   formulation gives its own).

No equation of motion is written by hand.
"""

from __future__ import annotations

import json
import logging
from collections.abc import Mapping
from dataclasses import asdict, dataclass, replace

import casadi as ca
import numpy as np

from fmubeam.model import appendage, formulations
from fmubeam.model.axial import axial_basis
from fmubeam.model.beam import BeamProperties, Damping, preset
from fmubeam.model.condensation import QuasiStatic, motion_rates, quasi_static_solution
from fmubeam.model.contract import Mechanics, Model, ModelOrigin, Variable
from fmubeam.model.energies import modal_energies
from fmubeam.model.formulations.base import Formulation
from fmubeam.model.formulations.context import (
    BeamEnergies,
    BeamSymbols,
    MechanicsAt,
    qr_solve,
)
from fmubeam.model.hub import HubMotion, beam_inertia, kane_spinup
from fmubeam.model.modes import Modes, default_quadrature
from fmubeam.model.mount import BeamKinetics, Mount
from fmubeam.model.outputs import (
    ALL_OUTPUTS,
    OPT_IN,
    OutputParts,
    available_outputs,
    output_candidates,
    output_variable,
)
from fmubeam.model.parameters import check_fixed, parameter
from fmubeam.model.point_assembly import expanded, point_mechanics_of, straight_line
from fmubeam.model.pointwise import (
    strain_basis_energies,
)
from fmubeam.model.request import Request
from fmubeam.model.summary import describe, summarize
from fmubeam.model.tip import TipBody
from fmubeam.model.twist import check_torsion, with_twist_states, without_rigid_torsion

logger = logging.getLogger(__name__)

__all__ = ["ALL_OUTPUTS", "available_outputs", "build_model", "unpruned_model"]


# -- 1. the request ---------------------------------------------------------------------


def check_request(
    formulation: str | Formulation,
    beam: BeamProperties | str,
    hub: HubMotion | None,
    modes: Modes | None,
    outputs: tuple[str, ...] | list[str] | None,
    name: str | None,
    fixed: Mapping[str, float] | None,
    tip: TipBody | None = None,
    damping: Damping | None = None,
    mount: Mount | None = None,
) -> Request:
    """Every argument of :func:`build_model` checked, with a message naming what is wrong."""
    fixed_values = check_fixed(fixed)
    spec = formulations.get(formulation) if isinstance(formulation, str) else formulation
    if isinstance(beam, str):
        beam = preset(beam)
    if not isinstance(beam, BeamProperties):
        raise TypeError(f"beam must be a BeamProperties or a preset name, got {beam!r}")
    hub = hub or HubMotion()
    modes = modes or Modes()
    if not isinstance(hub, HubMotion):
        raise TypeError(f"hub must be a HubMotion, got {hub!r}")
    beam, hub = appendage.merged(beam, hub, tip, damping, mount)
    if not isinstance(modes, Modes):
        raise TypeError(f"modes must be a Modes, got {modes!r}")
    if isinstance(outputs, str):
        raise TypeError(f"outputs must be a list of output names, not the string {outputs!r}")
    if outputs is not None:
        unknown = [o for o in outputs if o not in ALL_OUTPUTS]
        if unknown:
            raise ValueError(
                f"unknown output(s) {', '.join(unknown)}; allowed: {', '.join(ALL_OUTPUTS)}"
            )
        available = available_outputs(spec, hub, modes)
        missing = [o for o in outputs if o not in available]
        if missing:
            raise ValueError(
                f"output(s) {', '.join(missing)} do not exist for formulation {spec.key!r} "
                f"with hub motion {hub.kind!r}; available: {', '.join(available)}"
            )
    if spec.has_axial_field and modes.axial == 0:
        raise ValueError(f"formulation {spec.key!r} keeps the axial field: give >= 1 axial mode")
    request = Request(
        spec, beam, hub, modes, None if outputs is None else tuple(outputs), name, fixed_values
    )
    treatment = request.treatment  # a basis or field the formulation cannot take
    appended = any(x is not None for x in (beam.tip, beam.damping, hub.mount))
    if treatment.kinematics not in (None, "exact") and appended:
        raise ValueError(
            f"formulation {spec.key!r} with axial_basis {treatment.basis!r} (mass points of "
            f"the {treatment.kinematics!r} strain) cannot carry a tip body, damping or a "
            'mount; allowed: axial_basis "auto", "rod" or "complete" for it, or the '
            "formulation exact"
        )
    check_torsion(request.treatment, modes, beam, request.free)
    return request


def request_text(request: Request) -> str | None:
    """The request as canonical JSON (every number exactly), or None for a formulation that
    is not the registered one of its key (its content is not known by name)."""
    if formulations.REGISTRY.get(request.spec.key) is not request.spec:
        return None
    return json.dumps(
        {
            "formulation": request.spec.key,
            "beam": without_rigid_torsion(asdict(request.beam)),
            "hub": asdict(request.hub),
            "modes": without_rigid_torsion(asdict(request.modes)),
            "outputs": request.outputs,
            "name": request.name,
            "fixed": request.fixed,
        },
        sort_keys=True,
    )


# -- 2. symbols -------------------------------------------------------------------------


class _Parameters:
    """The model's parameters in declaration order: table entry, variable and symbol."""

    def __init__(self, request: Request) -> None:
        self.request = request
        self.declared: list[tuple[Variable, ca.SX]] = []
        self.symbols: dict[str, ca.SX] = {}

    def declare(self, name: str) -> ca.SX:
        """The symbol of parameter ``name`` of the table (declared on first use)."""
        entry = parameter(name)
        if entry.symbol not in self.symbols:
            symbol = ca.SX.sym(name)
            self.symbols[entry.symbol] = symbol
            self.declared.append((entry.variable(self.request.beam, self.request.hub), symbol))
        return self.symbols[entry.symbol]


def declare_symbols(request: Request) -> tuple[BeamSymbols, _Parameters]:
    """Coordinates, rates, the given hub motion and the physical parameters."""
    spec, hub = request.spec, request.hub
    na, nv, nw = request.counts
    parameters = _Parameters(request)
    for name in ("beam.L", "beam.rhoA", "beam.EI"):
        parameters.declare(name)
    if nw:
        parameters.declare("beam.EI_w")
    for name in ("beam.GJ", "beam.rhoIp") if request.modes.torsion else ():
        parameters.declare(name)
    if spec.has_axial_field:  # every formulation whose equations use EA has one
        parameters.declare("beam.EA")
    parameters.declare("hub.R")
    parameters.declare("hub.J")
    tip = appendage.tip_symbols(request.beam, (not hub.planar) or nw > 0, parameters.declare)
    damping = parameters.declare("damping.eta") if request.beam.damping is not None else None
    mount = appendage.mount_symbols(hub, parameters.declare)
    values = dict(parameters.symbols)
    values.setdefault("EA", ca.SX(request.beam.EA))
    omega = ca.SX.sym("omega", 3)  # the hub angular velocity, hub-frame components
    alpha = ca.SX.sym("alpha", 3)  # its time derivative
    accel = ca.SX.sym("accel", 3)  # inertial acceleration of the hub origin
    if hub.planar:  # spin about z only: other components are exact zeros
        omega = ca.vertcat(0, 0, omega[2])
        alpha = ca.vertcat(0, 0, alpha[2])
        accel = ca.SX.zeros(3)
    basis = request.treatment.basis
    chosen, reason = request.auto_basis
    if na and reason:
        logger.info(
            "%s: axial basis 'auto' took %r: %s",
            request.name or request.spec.key,
            chosen.name,
            reason,
        )
    symbols = BeamSymbols(
        beam=request.beam,
        hub=hub,
        quadrature=default_quadrature(),
        axial_basis=basis if na else None,
        qa=ca.SX.sym("qa", na),
        qv=ca.SX.sym("qv", nv),
        qw=ca.SX.sym("qw", nw),
        qda=ca.SX.sym("qda", na),
        qdv=ca.SX.sym("qdv", nv),
        qdw=ca.SX.sym("qdw", nw),
        omega=omega,
        alpha=alpha,
        accel=accel,
        parameters=values,
        declare=parameters.declare,
        tip=tip,
        damping=damping,
        mount=mount,
        qt=ca.SX.sym("qt", request.modes.torsion),
        qdt=ca.SX.sym("qdt", request.modes.torsion),
    )
    return symbols, parameters


def energies_of(spec: Formulation, symbols: BeamSymbols) -> BeamEnergies:
    """The energies stage: the formulation's own, the mass points of the strain basis, or
    the modal-tensor path; then the body at the tip
    (:func:`fmubeam.model.appendage.with_tip_body`)."""
    if spec.energies:
        energies = spec.energies(symbols)
    elif symbols.axial_basis and axial_basis(symbols.axial_basis).pointwise:
        energies = strain_basis_energies(spec.axial_strain)(symbols)
    else:
        energies = modal_energies(spec, symbols)
    return appendage.with_tip_body(spec, symbols, energies)


# -- 4. Lagrange's equations -------------------------------------------------------------


@dataclass(frozen=True)
class Coordinates:
    """Generalised coordinates Q (a free hub's spin angle first), their rates, the torque
    symbol of a free hub, and the hub rate to put where the energies have ω₃."""

    Q: ca.SX
    Qd: ca.SX
    torque: ca.SX
    hub_rate: ca.SX | None

    @property
    def free(self) -> bool:
        return self.hub_rate is not None


def hub_coordinates(request: Request, symbols: BeamSymbols) -> Coordinates:
    """Q = q, or (θ, q) for a free hub whose rate θ̇ is the ω₃ of the energies."""
    if request.free:
        theta, theta_d = ca.SX.sym("theta"), ca.SX.sym("theta_d")
        return Coordinates(
            ca.vertcat(theta, symbols.q), ca.vertcat(theta_d, symbols.qd), ca.SX.sym("tau"), theta_d
        )
    return Coordinates(symbols.q, symbols.qd, ca.SX(0), None)


def _given(
    expr: ca.SX, symbols: BeamSymbols, coordinates: Coordinates, accelerations=None
) -> ca.SX:
    """Free hub: replace the given hub rate (and acceleration) by the hub coordinate's."""
    if not coordinates.free:
        return expr
    expr = ca.substitute(expr, symbols.omega_symbols, coordinates.hub_rate)
    if accelerations is not None:
        expr = ca.substitute(expr, symbols.alpha_symbols, accelerations[0])
    return expr


def lagrange(
    symbols: BeamSymbols, coordinates: Coordinates, energies: BeamEnergies
) -> tuple[ca.SX, ca.SX]:
    """M and rhs of Lagrange's equations; the stiffening potential and the damping act on
    q only."""
    Q, Qd = coordinates.Q, coordinates.Qd
    J = symbols.parameters["J"]
    T_total = _given(energies.kinetic, symbols, coordinates)
    if coordinates.free:
        T_total += 0.5 * J * Qd[0] ** 2
    potential = energies.strain + energies.translation
    momentum = ca.gradient(T_total, Qd)
    M = ca.jacobian(momentum, Qd)
    rhs = ca.gradient(T_total, Q) - ca.gradient(potential, Q) - ca.jtimes(momentum, Q, Qd)
    omega = symbols.omega_symbols
    if not coordinates.free and omega.numel():
        rhs -= ca.jtimes(momentum, omega, symbols.alpha_symbols)
    stiff_force = -ca.gradient(energies.stiffening, symbols.q)
    damping = appendage.damping_force(symbols, energies)  # on the elastic rates only
    if damping is not None:
        stiff_force += damping
    if coordinates.free:
        rhs += ca.vertcat(coordinates.torque, _given(stiff_force, symbols, coordinates))
    else:
        rhs += stiff_force
    return M, rhs


# -- 5. outputs --------------------------------------------------------------------------


def output_expressions(
    request: Request,
    symbols: BeamSymbols,
    coordinates: Coordinates,
    energies: BeamEnergies,
    Qdd: ca.SX,
) -> dict[str, ca.SX | None]:
    """Every output the model can have, as SX of (Q, Q̇, Q̈, given motion, p); ``hub.theta``
    of a prescribed motion is None (a closed form of time, added by :func:`to_model`)."""
    hub, spec = request.hub, request.spec
    q, qd = symbols.q, symbols.qd
    qdd = Qdd[1:] if coordinates.free else Qdd
    omega, alpha, accel = symbols.omega, symbols.alpha, symbols.accel
    spinning = [i for i in range(3) if omega[i].is_symbolic()]
    omega_symbols = symbols.omega_symbols

    def d_dt(expr):
        """Total time derivative along the motion (explicit hub-rate dependence included)."""
        result = ca.jtimes(expr, q, qd) + ca.jtimes(expr, qd, qdd)
        if omega_symbols.numel():
            result += ca.jtimes(expr, omega_symbols, ca.vertcat(*[alpha[i] for i in spinning]))
        return result

    momentum = ca.gradient(energies.kinetic, omega_symbols) if spinning else ca.SX.zeros(0)
    H = ca.SX.zeros(3)
    for k, i in enumerate(spinning):
        H[i] = momentum[k]
    S1 = energies.first_moment
    S1_d = ca.jtimes(S1, q, qd)
    S1_dd = ca.jtimes(S1, q, qdd) + ca.jtimes(S1_d, q, qd)
    mass = symbols.mass if symbols.tip is None else symbols.mass + symbols.tip.mass
    force_on_beam = (
        mass * accel
        + S1_dd
        + 2 * ca.cross(omega, S1_d)
        + ca.cross(alpha, S1)
        + ca.cross(omega, ca.cross(omega, S1))
    )
    moment_on_beam = d_dt(H) + ca.cross(omega, H) + ca.cross(S1, accel)
    kinetic, hub_omega, hub_alpha = energies.kinetic, omega, alpha
    if symbols.mount is not None:  # in bus axes, about the bus's reference point
        root = BeamKinetics(
            force_on_beam, moment_on_beam, H, kinetic, mass, S1, S1_d + ca.cross(omega, S1)
        )
        bus, hub_omega, hub_alpha = appendage.on_the_bus(symbols, root, omega, alpha)
        force_on_beam, moment_on_beam, H, kinetic = bus.force, bus.moment, bus.momentum, bus.kinetic
    parts = OutputParts(
        tip=energies.tip,
        tip_axial_offset=energies.tip_axial_offset,
        kinetic=kinetic,
        strain=energies.strain + energies.stiffening,
        H=H,
        force=force_on_beam,
        moment=moment_on_beam,
        omega3=omega[2],
        alpha3=hub_alpha[2],
        parameters=symbols.parameters,
        hub_omega3=hub_omega[2],
        twist=energies.tip_angles[2] if request.modes.torsion else None,
        angles=energies.tip_angles,
    )
    return output_candidates(spec, hub, request.modes, parts)


# -- 6. mechanics ------------------------------------------------------------------------


def mechanics_of(
    request: Request,
    symbols: BeamSymbols,
    parameters: _Parameters,
    coordinates: Coordinates,
    M: ca.SX,
    rhs: ca.SX,
    outputs: list[ca.SX],
    Qdd: ca.SX,
) -> tuple[Mechanics, dict[str, float]]:
    """Fixed parameters become numbers, the others stay symbols: the typed mechanics and
    the values that were folded into them."""
    y = ca.vertcat(*outputs) if outputs else ca.SX.zeros(0)
    y = _given(y, symbols, coordinates, Qdd)
    folded = [(v, s) for v, s in parameters.declared if v.name in request.fixed]
    if folded:
        M, rhs, y = ca.substitute(
            [M, rhs, y],
            [symbol for _, symbol in folded],
            [ca.SX(request.fixed[variable.name]) for variable, _ in folded],
        )
    kept = [(v, s) for v, s in parameters.declared if v.name not in request.fixed]
    p = ca.vertcat(*[symbol for _, symbol in kept])
    if coordinates.free:
        motion = {"torque": coordinates.torque}
    else:
        motion = {
            "omega": symbols.omega_symbols,
            "alpha": symbols.alpha_symbols,
            "accel": symbols.accel_symbols,
        }
    names = [*motion]
    function = ca.Function(
        "mechanics",
        [coordinates.Q, coordinates.Qd, *motion.values(), p],
        [M, rhs],
        ["Q", "Qd", *names, "p"],
        ["M", "rhs"],
    )
    output_function = ca.Function(
        "outputs",
        [coordinates.Q, coordinates.Qd, Qdd, *motion.values(), p],
        [y],
        ["Q", "Qd", "Qdd", *names, "p"],
        ["y"],
    )
    mechanics = Mechanics(
        hub_kind=request.hub.kind,
        coordinates=tuple(coordinate_names(request)),
        motion=tuple((name, int(value.numel())) for name, value in motion.items()),
        parameters=tuple(v for v, _ in kept),
        function=function,
        outputs=output_function,
    )
    return mechanics, {v.name: request.fixed[v.name] for v, _ in folded}


def coordinate_names(request: Request) -> list[str]:
    """Names of the generalised coordinates: hub angle (free hub), axial, v, w, twist."""
    na, nv, nw = request.counts
    names = ["hub.theta"] if request.free else []
    names += [f"q.{request.spec.axial_coordinate}[{i + 1}]" for i in range(na)]
    names += [f"q.v[{j + 1}]" for j in range(nv)]
    names += [f"q.w[{j + 1}]" for j in range(nw)]
    names += [f"q.phi[{i + 1}]" for i in range(request.modes.torsion)]
    return names


# -- the whole assembly ------------------------------------------------------------------


def build_model(
    formulation: str | Formulation = "kane",
    beam: BeamProperties | str = "kane1987",
    hub: HubMotion | None = None,
    modes: Modes | None = None,
    outputs: tuple[str, ...] | list[str] | None = None,
    name: str | None = None,
    fixed: Mapping[str, float] | None = None,
    *,
    tip: TipBody | None = None,
    damping: Damping | None = None,
    mount: Mount | None = None,
) -> Model:
    """The symbolic model of a beam on a hub for one formulation, pruned to what is asked.

    ``outputs`` picks computed outputs from :data:`ALL_OUTPUTS` (None: every one that
    applies); states are always available. A planar hub motion without out-of-plane modes
    has no out-of-plane states, inputs or outputs. Parameters stay symbolic (tunable in a
    unit) except those in ``fixed`` (names of :mod:`fmubeam.model.parameters`), which are
    substituted as numbers before code generation, so terms they zero vanish, and are not
    parameters of the model. Fixing a parameter the model does not have changes nothing.

    ``tip`` (a body at the free end), ``damping`` (Kelvin–Voigt damping of the bending) and
    ``mount`` (the root's place on a three-axis bus; hub kind ``"input3d"``) may also come
    as ``beam.tip``, ``beam.damping`` and ``hub.mount``; each adds its parameters
    (``tip.*``, ``damping.eta``, ``mount.*``), with its values as start values. Without
    them the model is exactly the bare beam's.
    """
    request = check_request(
        formulation, beam, hub, modes, outputs, name, fixed, tip, damping, mount
    )
    symbols, parameters = declare_symbols(request)
    energies = energies_of(request.spec, symbols)
    coordinates = hub_coordinates(request, symbols)
    available = available_outputs(request.spec, request.hub, request.modes)
    asked = request.outputs  # None: every output that applies but those opt-in by name
    chosen = [n for n in ALL_OUTPUTS if (n not in OPT_IN if asked is None else n in asked)]
    wanted = [n for n in chosen if n in available]
    if energies.points is not None:  # mass points: the equations written as MX
        motion = {"torque": 1} if request.free else {
            "omega": symbols.omega_symbols.numel(),
            "alpha": symbols.alpha_symbols.numel(),
            "accel": symbols.accel_symbols.numel(),
        }  # fmt: skip
        mechanics = point_mechanics_of(
            energies.points, request.spec, request.beam, request.hub, request.modes,
            coordinate_names(request), motion,
            (symbols.parameters, parameters.declared, request.fixed), wanted,
        )  # fmt: skip
        folded = {v.name: request.fixed[v.name] for v, _ in parameters.declared
                  if v.name in request.fixed}  # fmt: skip
    else:
        M, rhs = lagrange(symbols, coordinates, energies)
        Qdd = ca.SX.sym("Qdd", coordinates.Q.numel())
        candidates = output_expressions(request, symbols, coordinates, energies, Qdd)
        expressions = [candidates[n] for n in wanted if n != "hub.theta"]
        mechanics, folded = mechanics_of(
            request, symbols, parameters, coordinates, M, rhs, expressions, Qdd
        )
    if request.treatment.quasi_static:
        axial = f"q.{request.spec.axial_coordinate}["
        mechanics = replace(
            mechanics, algebraic=tuple(c for c in mechanics.coordinates if c.startswith(axial))
        )
    elif energies.points is not None:
        mechanics = replace(
            mechanics, function=expanded(mechanics.function, request.spec.axial_strain)
        )
    return to_model(request, symbols, mechanics, wanted, folded)


def unpruned_model(
    formulation: str = "kane",
    beam: BeamProperties | str = "kane1987",
    hub: HubMotion | None = None,
    modes: Modes | None = None,
    name: str | None = None,
) -> Model:
    """The general model a pruned one is cut from, for comparison.

    General 3D base motion as inputs (a free hub keeps its planar spin coordinate),
    out-of-plane modes as many as in-plane ones, every output, every parameter symbolic.
    """
    hub = hub or HubMotion()
    modes = modes or Modes()
    general_hub = hub if hub.type.free else replace(hub, kind="input3d")
    general_modes = replace(modes, outofplane=max(modes.outofplane, modes.inplane))
    return build_model(formulation, beam, general_hub, general_modes, outputs=None, name=name)


# -- 7. the model ------------------------------------------------------------------------


def _state_variables(request: Request, axial_states: bool = True) -> list[Variable]:
    """Names, units and realistic nominals of the states (without the axial coordinates
    when they are algebraic)."""
    beam, spec = request.beam, request.spec
    na, nv, nw = (request.counts[0] if axial_states else 0), *request.counts[1:]
    bending = [1.875104068711961, 4.694091132974175, 7.854757438237613]
    omega_1 = bending[0] ** 2 * np.sqrt(beam.EI / (beam.rhoA * beam.L**4))
    axial_static = beam.rhoA * omega_1**2 * beam.L**3 / (3 * beam.EA)
    positions, rates = [], []
    if request.free:
        positions.append(Variable("hub.theta", 0.0, "rad", "hub spin angle", nominal=1.0))
        rates.append(Variable("hub.omega", 0.0, "rad/s", "hub spin rate", nominal=1.0))
    for i in range(na):
        nominal = max(axial_static, 1e-9) / (2 * i + 1) ** 2
        frequency = (2 * i + 1) * np.pi / 2 * np.sqrt(beam.EA / (beam.rhoA * beam.L**2))
        name = f"q.{spec.axial_coordinate}[{i + 1}]"
        positions.append(
            Variable(name, 0.0, "m", f"axial modal coordinate {i + 1}", nominal=nominal)
        )
        rates.append(
            Variable(
                "d" + name,
                0.0,
                "m/s",
                f"rate of axial coordinate {i + 1}",
                nominal=nominal * frequency,
            )
        )
    for letter, count, label in (("v", nv, "in-plane"), ("w", nw, "out-of-plane")):
        for j in range(count):
            beta = bending[j] if j < len(bending) else (2 * j + 1) * np.pi / 2
            nominal = 0.01 * beam.L / (j + 1) ** 2
            frequency = beta**2 * np.sqrt(beam.EI / (beam.rhoA * beam.L**4))
            name = f"q.{letter}[{j + 1}]"
            positions.append(
                Variable(name, 0.0, "m", f"{label} bending coordinate {j + 1}", nominal=nominal)
            )
            rates.append(
                Variable(
                    "d" + name,
                    0.0,
                    "m/s",
                    f"rate of {label} bending coordinate {j + 1}",
                    nominal=nominal * frequency,
                )
            )
    return with_twist_states(beam, request.modes.torsion, positions, rates)


def _rigid_spinup_torque(
    request: Request, mechanics: Mechanics, p_physical: ca.MX, t: ca.MX, value: dict
) -> ca.MX:
    """The free hub's drive: the rigid spin-up torque from the unit's own parameters
    (hub.J, hub.R, beam.L, beam.rhoA, or their fixed numbers) and Kane's ω̇(t)."""
    own = {v.name: p_physical[i] for i, v in enumerate(mechanics.parameters)}
    own.update({name: ca.MX(number) for name, number in request.fixed.items()})
    inertia = own["hub.J"] + beam_inertia(
        own["beam.L"], own["beam.rhoA"], own["hub.R"], request.beam.rhoA_shape
    )
    return inertia * kane_spinup(t, value["spinup.Omega_s"], value["spinup.T_s"])[2]


def _hub_motion(
    request: Request,
    mechanics: Mechanics,
    p_physical: ca.MX,
    t: ca.MX,
    u: ca.MX,
    value: dict[str, ca.MX],
) -> tuple[ca.MX, ca.MX, dict[str, ca.MX]]:
    """(θ, ω about z, the mechanics' motion arguments) of the request's hub, from time,
    the inputs ``u`` and the profile's parameters ``value``."""
    hub = request.hub
    theta, omega3, alpha3 = hub.type.planar_motion(t, u, value)
    if hub.type.free:
        torque = u[0]
        if hub.drive_type.adds_rigid_torque:
            torque = torque + _rigid_spinup_torque(request, mechanics, p_physical, t, value)
        return theta, omega3, {"torque": torque}
    if hub.mount is not None:
        names = [v.name for v in mechanics.parameters]

        def physical(name: str) -> ca.MX:
            return p_physical[names.index(name)] if name in names else ca.MX(request.fixed[name])

        return theta, omega3, appendage.mounted_motion(u, physical)
    if not hub.planar:
        return theta, omega3, {"omega": u[0:3], "alpha": u[3:6], "accel": u[6:9]}
    return theta, omega3, {"omega": omega3, "alpha": alpha3}


def to_model(
    request: Request,
    symbols: BeamSymbols,
    mechanics: Mechanics,
    wanted: list[str],
    folded: dict[str, float],
) -> Model:
    """Wrap the SX mechanics in an MX model: hub motion from t, u or p; q̈ from the solve."""
    hub, spec, beam = request.hub, request.spec, request.beam
    free = request.free
    n_q = len(mechanics.coordinates) - len(mechanics.algebraic)  # coordinates that are states
    t = ca.MX.sym("t")
    has_theta_state = hub.type.theta_state
    x = ca.MX.sym("x", 2 * n_q + int(has_theta_state))
    Q, Qd = x[:n_q], x[n_q : 2 * n_q]

    # parameters: physical ones, then those of the prescribed hub motion
    profile = [parameter(n).variable(beam, hub) for n in hub.profile_parameters]
    hub_fixed = {v.name: request.fixed[v.name] for v in profile if v.name in request.fixed}
    profile = [v for v in profile if v.name not in hub_fixed]
    all_parameters = [*mechanics.parameters, *profile]
    names = {v.name for v in all_parameters}
    all_parameters = [  # a parameter follows only a source the unit still has (not fixed)
        v if v.follows is None or v.follows in names else replace(v, follows=None)
        for v in all_parameters
    ]
    p = ca.MX.sym("p", len(all_parameters))
    p_physical = p[: len(mechanics.parameters)]
    value = {v.name: p[len(mechanics.parameters) + i] for i, v in enumerate(profile)}
    value.update({key: ca.MX(number) for key, number in hub_fixed.items()})

    inputs = appendage.MOUNTED_INPUTS if hub.mount is not None else hub.type.inputs(hub)
    u = ca.MX.sym("u", len(inputs))
    theta, omega3, motion = _hub_motion(request, mechanics, p_physical, t, u, value)

    def evaluate(Q_at: ca.MX, Qd_at: ca.MX) -> tuple[ca.MX, ca.MX]:
        result = mechanics.function(Q=Q_at, Qd=Qd_at, p=p_physical, **motion)
        return result["M"], result["rhs"]

    def condensed(linear_solver: str) -> tuple[ca.MX, ca.MX]:
        """xdot and y with the algebraic coordinates solved by ``linear_solver``'s steps."""
        names = mechanics.coordinates
        quasi = QuasiStatic(names.index(mechanics.algebraic[0]), len(mechanics.algebraic),
                            mechanics.stiffness)  # fmt: skip
        arguments = [motion.get(n, ca.MX.zeros(size)) for n, size in mechanics.motion]
        rates = motion_rates(hub.type, t, dict(zip(mechanics.motion_names, arguments, strict=True)))
        Q_all, Qd_all, Qdd = quasi_static_solution(
            mechanics.function,
            quasi,
            Q,
            Qd,
            arguments,
            rates,
            p_physical,
            linear_solver=linear_solver,
        )
        states_only = [i for i in range(len(names)) if not quasi.covers(i)]
        xdot = [Qd_all[states_only], Qdd[states_only], *([omega3] if has_theta_state else [])]
        y = mechanics.outputs(Q=Q_all, Qd=Qd_all, Qdd=Qdd, p=p_physical, **motion)["y"]
        return ca.vertcat(*xdot), y

    if mechanics.algebraic:  # (Q, Q̇, Q̈) of every coordinate from those of the states
        xdot_all, y = straight_line(t, x, u, p, condensed("symbolicqr"))
        if xdot_all is None:  # too long as SX: the MX solve
            xdot_all, y = condensed("qr")
    else:
        M, rhs = evaluate(Q, Qd)
        Qdd = (spec.solve or qr_solve)(MechanicsAt(M, rhs, Q, Qd, evaluate))
        xdot_all = ca.vertcat(Qd, Qdd, *([omega3] if has_theta_state else []))
        if mechanics.outputs.sparsity_jac("Qdd", "y").nnz() == 0:
            Qdd = ca.MX.zeros(Qdd.sparsity())  # outputs without Q̈ (no loads): no solve for them
        y = mechanics.outputs(Q=Q, Qd=Qd, Qdd=Qdd, p=p_physical, **motion)["y"]
    mounted = hub.mount is not None
    outputs = [output_variable(n, mounted) for n in wanted if n != "hub.theta"]
    if "hub.theta" in wanted and not free and not has_theta_state:
        outputs = [output_variable("hub.theta"), *outputs]
        y = ca.vertcat(theta, y)

    text = request_text(request)
    states = _state_variables(request, axial_states=not mechanics.algebraic)
    if has_theta_state:
        states.append(Variable("hub.theta", 0.0, "rad", "hub spin angle"))
    stop_time = hub.default_stop_time
    return Model(
        name=request.name or f"beam_{spec.key}_{hub.kind}",
        description=describe(request),
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=xdot_all,
        y=y,
        states=tuple(states),
        inputs=tuple(inputs),
        parameters=tuple(all_parameters),
        outputs=tuple(outputs),
        stop_time=stop_time,
        output_interval=0.01,
        mechanics=mechanics,
        summary=summarize(request, symbols, mechanics, {**folded, **hub_fixed}),
        origin=None if text is None else ModelOrigin(text, xdot_all, y),
    )
