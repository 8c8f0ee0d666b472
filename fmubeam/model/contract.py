"""The model object every later stage consumes: an explicit ODE with named variables.

A :class:`Model` is ``der(x) = f(t, x, u, p)``, ``y = g(t, x, u, p)`` written as CasADi MX
expressions, together with the metadata an FMU needs (names, units, start values,
nominals). Nothing in it is specific to beams, so the FMU generator, the Python simulator
and the companion spacecraft units all share it.

States are exposed as outputs of a unit by their own names; ``outputs`` lists only the
additional, computed outputs, and no name may appear twice.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca

NAME_PATTERN = re.compile(
    r"^[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?(\.[A-Za-z_][A-Za-z0-9_]*(\[[0-9]+\])?)*$"
)


@dataclass(frozen=True)
class Variable:
    """One named scalar of a model (state, input, parameter or output)."""

    name: str
    start: float = 0.0
    unit: str = ""
    description: str = ""
    nominal: float = 1.0
    min: float | None = None
    max: float | None = None
    variability: str = "continuous"  # parameters: "fixed" or "tunable"
    min_exclusive: bool = False  # the value must be greater than min (a length, a stiffness)
    # parameters: the name of another parameter whose value this one takes until it is set
    # itself (Likins' nominal spin follows the final rate of the prescribed profile)
    follows: str | None = None
    # inputs: the name of the input whose time derivative this one is (hub.alpha is that of
    # hub.omega); a unit then lets the rate follow it over a communication step
    derivative_of: str | None = None

    def __post_init__(self) -> None:
        if not NAME_PATTERN.match(self.name):
            raise ValueError(
                f"variable name {self.name!r} is not a structured name (a.b[1].c is allowed)"
            )
        if not math.isfinite(self.start):
            raise ValueError(f"variable {self.name!r}: start value {self.start} is not finite")
        if not (math.isfinite(self.nominal) and self.nominal > 0):
            raise ValueError(f"variable {self.name!r}: nominal {self.nominal} must be > 0")
        if self.min_exclusive and self.min is None:
            raise ValueError(f"variable {self.name!r}: min_exclusive needs a min")

    def range_error(self, value: float) -> str | None:
        """Why ``value`` is outside the declared min/max (as the unit refuses it), or None."""
        low = -math.inf if self.min is None else self.min
        high = math.inf if self.max is None else self.max
        below = value <= low if self.min_exclusive else value < low
        if not (below or value > high):
            return None
        opening = "(" if self.min_exclusive else "["
        return (
            f"value {value:g} for {self.name} is outside its declared range "
            f"{opening}{low:g}, {high:g}]"
        )


@dataclass(frozen=True)
class Mechanics:
    """The equations of motion of a beam model, M(Q) Q̈ = rhs(Q, Q̇, hub motion, p), as CasADi
    functions with named inputs.

    - ``coordinates``: names of the generalised coordinates Q (a free hub's spin angle
      ``hub.theta`` first, then the axial, in-plane and out-of-plane modal coordinates);
    - ``motion``: the hub motion the equations take as given, name and size of each input
      (``torque`` for a free hub; otherwise the components of ``omega``, ``alpha`` and
      ``accel`` the motion has, 1 each for a planar spin, 3 each in 3D);
    - ``parameters``: the physical parameters p, in order (the model's parameters begin
      with them; a prescribed motion's profile parameters follow);
    - ``function``: (Q, Qd, <motion>, p) → (M, rhs); ``outputs``: (Q, Qd, Qdd, <motion>, p)
      → y, the model's computed outputs other than ``hub.theta``;
    - ``algebraic``: names of coordinates that are not states but algebraic unknowns of
      their quasi-static equation (their own inertia dropped, :mod:`fmubeam.model.condensation`),
      solved inside the generated code; ``stiffness``: p → K = −∂rhs_a/∂a at rest for them
      (None: derived from ``function``, which must then be SX).

    A beam mounted on a bus (:mod:`fmubeam.model.mount`) takes the motion of its root frame
    here (``root_motion`` gives it from the bus's, which the model's inputs are), and its
    outputs are in bus axes, as the model's.

    Call it by name: ``M, rhs = model.mechanics(Q, Qd, torque=5.0)``.
    """

    hub_kind: str
    coordinates: tuple[str, ...]
    motion: tuple[tuple[str, int], ...]
    parameters: tuple[Variable, ...]
    function: ca.Function
    outputs: ca.Function
    algebraic: tuple[str, ...] = ()
    stiffness: ca.Function | None = None

    @property
    def motion_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.motion)

    @property
    def instructions(self) -> int:
        """SX operations of M and rhs (the size of the generated equations)."""
        return self.function.n_instructions()

    def parameter_values(self, overrides: Mapping[str, float] | None = None) -> list[float]:
        """p: the start values, with ``overrides`` by name (unknown names rejected)."""
        values = {v.name: v.start for v in self.parameters}
        for name, value in (overrides or {}).items():
            if name not in values:
                raise KeyError(
                    f"the mechanics have no parameter {name!r}; parameters are: {', '.join(values)}"
                )
            values[name] = float(value)
        return list(values.values())

    def __call__(self, Q, Qd, p=None, **motion):
        """(M, rhs) at (Q, Q̇) under the hub motion given by name (missing inputs are zero)
        with the parameter vector ``p`` (default: the start values)."""
        unknown = [name for name in motion if name not in self.motion_names]
        if unknown:
            raise TypeError(
                f"unknown hub motion input(s) {', '.join(unknown)}; the mechanics of a "
                f"{self.hub_kind!r} hub take: {', '.join(self.motion_names) or 'none'}"
            )
        result = self.function(Q=Q, Qd=Qd, p=self.parameter_values() if p is None else p, **motion)
        return result["M"], result["rhs"]


@dataclass(frozen=True)
class BeamSummary:
    """What a beam model was built from: formulation, hub kind, beam, modes, fixed values,
    and the appendage's tip body, damping and mount (their start values)."""

    formulation: str
    hub_kind: str
    beam: str
    inplane: int
    outofplane: int
    axial: int  # 0 for a formulation without an axial field
    axial_basis: str | None  # "rod", "complete" or "strain"; None without axial field
    fixed: dict[str, float]  # parameters folded into the equations as numbers
    axial_field: str | None = None  # "dynamic" (states) or "quasi_static"; None without axial
    tip: object | None = None  # the TipBody at the free end (fmubeam.model.tip), if any
    damping: object | None = None  # the beam's Damping (fmubeam.model.beam), if any
    mount: object | None = None  # the Mount on a bus (fmubeam.model.mount), if any
    torsion: int = 0  # twist functions; 0: torsionally rigid


@dataclass(frozen=True, eq=False)
class ModelOrigin:
    """What a model was built from, as canonical text, bound to the expressions built.

    ``text`` identifies the equations: two models with the same text have the same
    ``xdot`` and ``y``. It holds for the model whose expressions are ``xdot`` and ``y``
    themselves; a copy with other expressions (``dataclasses.replace``) has no origin.
    """

    text: str
    xdot: ca.MX = field(repr=False)
    y: ca.MX = field(repr=False)


@dataclass
class Model:
    """An explicit ODE ``der(x) = xdot(t, x, u, p)`` with outputs ``y(t, x, u, p)``.

    ``t`` is a scalar MX symbol; ``x``, ``u``, ``p`` are MX column symbols whose entries
    are described, in order, by ``states``, ``inputs`` and ``parameters``; ``y`` matches
    ``outputs``. A beam model also has its equations of motion (``mechanics``) and what it
    was built from (``summary``); other models (the spacecraft's companions) have neither.
    """

    name: str
    description: str
    t: ca.MX
    x: ca.MX
    u: ca.MX
    p: ca.MX
    xdot: ca.MX
    y: ca.MX
    states: tuple[Variable, ...]
    inputs: tuple[Variable, ...]
    parameters: tuple[Variable, ...]
    outputs: tuple[Variable, ...]
    stop_time: float = 10.0
    output_interval: float = 0.01
    mechanics: Mechanics | None = None
    summary: BeamSummary | None = None
    origin: ModelOrigin | None = field(default=None, repr=False)

    def __post_init__(self) -> None:
        for symbol, variables, what in (
            (self.x, self.states, "states"),
            (self.u, self.inputs, "inputs"),
            (self.p, self.parameters, "parameters"),
            (self.xdot, self.states, "state derivatives"),
            (self.y, self.outputs, "outputs"),
        ):
            if symbol.numel() != len(variables):
                raise ValueError(
                    f"model {self.name!r}: {what} has {symbol.numel()} entries "
                    f"but {len(variables)} variables are described"
                )
        names = [v.name for v in self.states + self.inputs + self.parameters + self.outputs]
        seen: set[str] = set()
        for name in names:
            if name in seen:
                raise ValueError(f"model {self.name!r}: variable name {name!r} is used twice")
            seen.add(name)
        parameter_names = {v.name for v in self.parameters}
        for v in self.parameters:
            if v.follows is not None and (v.follows not in parameter_names or v.follows == v.name):
                raise ValueError(
                    f"model {self.name!r}: parameter {v.name!r} follows {v.follows!r}, "
                    "which is not another parameter of the model"
                )
        input_names = {v.name for v in self.inputs}
        for v in self.inputs:
            if v.derivative_of is not None and (
                v.derivative_of not in input_names or v.derivative_of == v.name
            ):
                raise ValueError(
                    f"model {self.name!r}: input {v.name!r} is the derivative of "
                    f"{v.derivative_of!r}, which is not another input of the model"
                )

    @property
    def origin_text(self) -> str | None:
        """The canonical text of what the equations were built from, or None when unknown
        (a model made by hand, or a copy whose expressions were replaced)."""
        origin = self.origin
        if origin is None or origin.xdot is not self.xdot or origin.y is not self.y:
            return None
        return origin.text

    # -- CasADi functions --------------------------------------------------------------
    @cached_property
    def ode_function(self) -> ca.Function:
        """``ode(t, x, u, p) -> xdot``."""
        return ca.Function(
            "ode", [self.t, self.x, self.u, self.p], [self.xdot], ["t", "x", "u", "p"], ["xdot"]
        )

    @cached_property
    def output_function(self) -> ca.Function:
        """``out(t, x, u, p) -> y``."""
        return ca.Function(
            "out", [self.t, self.x, self.u, self.p], [self.y], ["t", "x", "u", "p"], ["y"]
        )

    # -- lookups -----------------------------------------------------------------------
    @property
    def state_names(self) -> list[str]:
        return [v.name for v in self.states]

    @property
    def input_names(self) -> list[str]:
        return [v.name for v in self.inputs]

    @property
    def parameter_names(self) -> list[str]:
        return [v.name for v in self.parameters]

    @property
    def output_names(self) -> list[str]:
        return [v.name for v in self.outputs]

    def parameter_values(self, overrides: dict[str, float] | None = None) -> list[float]:
        """Parameter vector: start values with ``overrides`` applied (unknown names rejected).

        A parameter that ``follows`` another and is not overridden itself takes the other's
        value, as the unit does.
        """
        values = {v.name: v.start for v in self.parameters}
        overrides = dict(overrides or {})
        for key, value in overrides.items():
            if key not in values:
                raise KeyError(
                    f"model {self.name!r} has no parameter {key!r}; "
                    f"parameters are: {', '.join(values)}"
                )
            if not math.isfinite(float(value)):
                raise ValueError(f"parameter {key!r}: value {value} is not finite")
            values[key] = float(value)
        for v in self.parameters:
            if v.follows is not None and v.name not in overrides:
                values[v.name] = values[v.follows]
        return list(values.values())

    def initial_state(self, overrides: dict[str, float] | None = None) -> list[float]:
        """State vector: start values with ``overrides`` applied (unknown names rejected)."""
        values = {v.name: v.start for v in self.states}
        for key, value in (overrides or {}).items():
            if key not in values:
                raise KeyError(
                    f"model {self.name!r} has no state {key!r}; states are: {', '.join(values)}"
                )
            if not math.isfinite(float(value)):
                raise ValueError(f"start value of state {key!r}: {value} is not finite")
            values[key] = float(value)
        return list(values.values())
