"""What a formulation is given and what it gives back, stage by stage of the assembly.

:mod:`fmubeam.model.assembly` builds every model in stages; a formulation takes part in
three of them through these types:

- **symbols** → :class:`BeamSymbols`: the elastic coordinates and their rates, the given
  hub motion, the physical parameters (a formulation may declare one more from the table
  of :mod:`fmubeam.model.parameters`, as Likins' nominal spin);
- **energies** → :class:`BeamEnergies`: kinetic and strain energy, the stiffening
  potential, first moment, tip position and tip angles, and the dissipation function of
  structural damping. The modal-tensor path of
  :mod:`fmubeam.model.energies` makes them for every formulation of Sharf's list; a
  formulation may give its own callable instead (``Formulation.energies``), and the strain
  basis (``Modes.axial_basis = "strain"``) makes them at mass points
  (:mod:`fmubeam.model.pointwise`), whose equations are then written without
  differentiating T (``BeamEnergies.points``). The
  stiffening potential of that path is the formulation's ``stiffening(context)``, with a
  :class:`StiffeningContext`;
- **solve** → q̈ from :class:`MechanicsAt` (M and rhs at the state, and how to evaluate
  them elsewhere): a plain QR solve unless the formulation gives its own
  (``Formulation.solve``), e.g. coordinates condensed as algebraic equations.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from functools import cached_property
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from fmubeam.model.beam import BeamProperties
from fmubeam.model.hub import HubMotion
from fmubeam.model.kinematics import (
    BeamFields,
    integrate,
    integrate_product,
    polynomial_shape,
    quasi_steady_axial_series,
)
from fmubeam.model.modes import Quadrature
from fmubeam.model.tip import TipSymbols

if TYPE_CHECKING:
    from fmubeam.model.points import PointKinematics


def _symbolic_part(vector: ca.SX) -> ca.SX:
    """The entries of a 3-vector that are symbols (the others are exact zeros)."""
    return ca.vertcat(*[vector[i] for i in range(3) if vector[i].is_symbolic()])


@dataclass
class BeamSymbols:
    """The SX symbols of one model, from which every later stage is built.

    ``omega``, ``alpha`` and ``accel`` are the hub's angular velocity, its derivative and
    the inertial acceleration of the hub origin, hub-frame 3-vectors whose components a
    planar motion does not have are exact zeros. ``parameters`` maps the equation keys of
    the physical parameters (L, rhoA, EI, EI_w, EA, R, J) to their symbols (a number where
    the model has no such parameter); ``declare(name)`` adds a parameter of the table.
    ``tip`` holds the parameters of a body at the tip, ``damping`` the Kelvin–Voigt
    retardation time η and ``mount`` the root's position and angles on a bus (None: the
    model has no such thing). ``qt`` and ``qdt`` are the twist coordinates and their rates
    (``Modes.torsion`` of them; empty for a torsionally rigid beam), last in q.
    """

    beam: BeamProperties
    hub: HubMotion
    quadrature: Quadrature
    axial_basis: str | None
    qa: ca.SX
    qv: ca.SX
    qw: ca.SX
    qda: ca.SX
    qdv: ca.SX
    qdw: ca.SX
    omega: ca.SX
    alpha: ca.SX
    accel: ca.SX
    parameters: dict[str, ca.SX]
    declare: Callable[[str], ca.SX]
    tip: TipSymbols | None = None
    damping: ca.SX | None = None
    mount: tuple[ca.SX, ca.SX] | None = None  # (position, angles)
    qt: ca.SX = field(default_factory=lambda: ca.SX(0, 1))
    qdt: ca.SX = field(default_factory=lambda: ca.SX(0, 1))

    @property
    def q(self) -> ca.SX:
        return ca.vertcat(self.qa, self.qv, self.qw, self.qt)

    @property
    def qd(self) -> ca.SX:
        return ca.vertcat(self.qda, self.qdv, self.qdw, self.qdt)

    @property
    def omega_symbols(self) -> ca.SX:
        return _symbolic_part(self.omega)

    @property
    def alpha_symbols(self) -> ca.SX:
        return _symbolic_part(self.alpha)

    @property
    def accel_symbols(self) -> ca.SX:
        return _symbolic_part(self.accel)

    @cached_property
    def rho_shape(self) -> np.ndarray:
        """ρA(ξ)/ρA(0) at the quadrature points."""
        return polynomial_shape(self.beam.rhoA_shape, self.quadrature.xi)

    @cached_property
    def mass_scale(self) -> ca.SX:
        """ρA(0)·L, the factor of every mass integral (one node, shared by the energies)."""
        return self.parameters["rhoA"] * self.parameters["L"]

    @property
    def mass(self) -> ca.SX:
        """The beam's mass, ρA L ∫ shape dξ."""
        scale = float(np.dot(self.quadrature.w, self.rho_shape))
        return self.parameters["rhoA"] * self.parameters["L"] * scale


@dataclass(frozen=True)
class BeamEnergies:
    """The energies and the kinematic quantities the equations and outputs are made of.

    Every expression is SX in the symbols of :class:`BeamSymbols`, with the hub motion
    given: ``kinetic`` is T of the beam (no hub inertia), ``strain`` the elastic energy U,
    ``stiffening`` the formulation's extra potential (it acts on the elastic coordinates
    only), ``translation`` the potential ∫ρ a_O·p dx of the origin's acceleration,
    ``first_moment`` ∫ρ p dx and ``tip`` the tip position (R + L + u, v, w), hub frame,
    with ``tip_axial_offset`` added to the axial tip displacement. ``points``: the beam is a
    set of mass points with these kinematics (:mod:`fmubeam.model.pointwise`); the
    mechanics and outputs are then written from them as MX (d'Alembert's form of the same
    Lagrange equations) and the SX expressions above serve only the checks.

    Two fields serve the appendage's realism (:mod:`fmubeam.model.tip`, damping in
    :mod:`fmubeam.model.assembly`); a formulation with its own energies fills them:

    - ``tip_angles``: (ψ, θ), the angles of the deformed axis' tangent at the tip: ψ about
      the hub z axis (in the plane of spin), θ the elevation above that plane, so the
      tangent is (cos θ cos ψ, cos θ sin ψ, sin θ); a third angle χ, where given, turns the
      tip section about the tangent (the torsionally rigid section of a bent axis). An
      angle the model cannot have (θ of a planar model) is an exact zero. None: the
      formulation gives none, and a model of it cannot carry a tip body;
    - ``dissipation``: ½∫(EI_z κ̇_z² + EI_y κ̇_y²) dx, the rates of the formulation's own
      bending curvatures κ in its bending energy, SX in q and q̇: Kelvin–Voigt damping
      with retardation time η adds the generalised force −η ∂(dissipation)/∂q̇. None: the
      formulation gives none, and a model of it cannot be damped.
    """

    kinetic: ca.SX
    strain: ca.SX
    stiffening: ca.SX
    translation: ca.SX
    first_moment: ca.SX
    tip: ca.SX
    tip_axial_offset: ca.SX = field(default_factory=lambda: ca.SX(0))
    points: PointKinematics | None = None
    tip_angles: ca.SX | None = None
    dissipation: ca.SX | None = None


@dataclass(frozen=True)
class MechanicsAt:
    """The solve stage's input: M and rhs (MX) at the state (Q, Q̇), and ``evaluate(Q, Q̇)``
    giving them at another state under the same hub motion and parameters."""

    M: ca.MX
    rhs: ca.MX
    Q: ca.MX
    Qd: ca.MX
    evaluate: Callable[[ca.MX, ca.MX], tuple[ca.MX, ca.MX]]


def qr_solve(mechanics: MechanicsAt) -> ca.MX:
    """Q̈ = M⁻¹ rhs by a QR factorisation inside the generated code."""
    return ca.solve(mechanics.M, mechanics.rhs, "qr")


@dataclass
class StiffeningContext:
    """What a formulation's stiffening potential may use: parameters, the *given* hub motion,
    the beam's slope fields and the tabulated axial-load shapes."""

    fields: BeamFields
    rho_shape: np.ndarray
    ea_shape_coefficients: tuple[float, ...]
    rho_shape_coefficients: tuple[float, ...]
    rhoA: ca.SX
    EA: ca.SX
    L: ca.SX
    R: ca.SX
    omega: ca.SX
    accel: ca.SX
    declare: Callable[[str], ca.SX]
    tip: TipSymbols | None = None

    def parameter(self, name: str) -> ca.SX:
        """The symbol of a parameter of the table (declared as a parameter of the model)."""
        return self.declare(name)

    @property
    def quadrature(self) -> Quadrature:
        return self.fields.quadrature

    def tip_load(self, per_mass: Callable[[ca.SX], ca.SX]) -> list[tuple[ca.SX, np.ndarray]]:
        """The axial load of a body at the tip, as terms of P(ξ): the body's mass times the
        formulation's axial load per unit mass (a function of the axial position) at the
        body's position R + L + e₁, a tension constant along the whole beam; no terms
        without a tip body."""
        if self.tip is None:
            return []
        position = self.R + self.L + self.tip.offset[0]
        return [(self.tip.mass * per_mass(position), np.ones_like(self.quadrature.xi))]

    @property
    def load_shapes(self) -> tuple[np.ndarray, np.ndarray]:
        """gᴿ(ξ) = ∫_ξ¹ r dη and gᴸ(ξ) = ∫_ξ¹ r η dη: P = ρΩ²L(R gᴿ + L gᴸ) for steady spin."""
        first = self.quasi_steady_series[0]
        return first["R", 0][0], first["L", 0][0]

    @cached_property
    def quasi_steady_series(self):
        """The quasi-steady axial series (with the tip body's terms where there is one)."""
        return quasi_steady_axial_series(
            self.rho_shape_coefficients,
            self.ea_shape_coefficients,
            self.quadrature.xi,
            tip=self.tip is not None,
        )

    def slope_energy(self, terms: list[tuple[ca.SX, np.ndarray]]) -> ca.SX:
        """½∫P(x)(v'² + w'²) dx for an axial load P(ξ) = Σ coefficient · table(ξ)."""
        v_slope, w_slope = self.fields.transverse_slopes()
        total = ca.SX(0)
        for coefficient, table in terms:
            total += coefficient * (
                integrate_product(v_slope, v_slope, self.quadrature, table)
                + integrate_product(w_slope, w_slope, self.quadrature, table)
            )
        return 0.5 * self.L * total

    def axial_work(self, terms: list[tuple[ca.SX, np.ndarray]]) -> ca.SX:
        """∫P(x) q_a'(x) dx: the work of an axial load on the axial coordinate's strain."""
        slope = self.fields.axial_slope()
        total = ca.SX(0)
        for coefficient, table in terms:
            total += coefficient * integrate(slope, self.quadrature, table)
        return self.L * total
