"""Every parameter a beam model can have, in one table: name, unit, value, nominal, text.

The assembler declares a model's parameters from this table (each one a symbol in the
equations and a runtime parameter of the unit), a scene takes the value of a parameter it
fixes from it, and the unit's description shows its unit, nominal and description. Which
parameters a model has depends on its formulation and hub motion; any of them can be fixed
(folded into the generated code as a number). A tip body, damping and a mount give their
parameters only to models that have them (:mod:`fmubeam.model.tip`, :class:`Damping`,
:mod:`fmubeam.model.mount`); their start values come from the beam's ``tip`` and
``damping`` and the hub's ``mount``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from fmubeam.model.beam import BeamProperties, Damping
from fmubeam.model.contract import Variable
from fmubeam.model.hub import HubMotion
from fmubeam.model.mount import Mount
from fmubeam.model.tip import TipBody

Source = Callable[[BeamProperties, HubMotion], float]


@dataclass(frozen=True)
class Parameter:
    """One parameter: its unit variable, the symbol key in the equations, where its value
    comes from (the beam or the hub motion) and its nominal magnitude."""

    name: str
    symbol: str
    unit: str
    description: str
    value: Source
    nominal: Source
    minimum: float | None = 0.0
    positive: bool = False  # the value must exceed ``minimum`` (a length, a stiffness)
    follows: Callable[[HubMotion], str | None] | None = None  # see Variable.follows

    def variable(self, beam: BeamProperties, hub: HubMotion) -> Variable:
        """The unit variable, with the start value taken from ``beam`` and ``hub``."""
        return Variable(
            self.name,
            self.value(beam, hub),
            self.unit,
            self.description,
            nominal=self.nominal(beam, hub),
            min=self.minimum,
            variability="fixed",
            min_exclusive=self.positive,
            follows=self.follows(hub) if self.follows else None,
        )


def nominal_spin(beam: BeamProperties, hub: HubMotion) -> float:
    """The spin rate a steady axial load is taken at: Ω of a constant spin, else Ω_s."""
    return hub.type.nominal_spin(hub)


def final_rate_parameter(hub: HubMotion) -> str | None:
    """The parameter holding a prescribed profile's final spin rate (None for a hub whose
    motion is an input, or free without a drive): what Likins' nominal spin follows unless
    set."""
    return hub.final_rate_parameter


def _at_least_one(source: Source) -> Source:
    return lambda beam, hub: max(abs(source(beam, hub)), 1.0)


def _tip(beam: BeamProperties) -> TipBody:
    return beam.tip or TipBody()


def _mount(hub: HubMotion) -> Mount:
    return hub.mount or Mount()


def _components(
    name: str, unit: str, description: str, part: Callable[[BeamProperties, HubMotion], tuple]
) -> tuple[Parameter, ...]:
    """``name[1..3]``: the three components of a vector parameter (``part`` gives it)."""
    entries = []
    for i in range(3):
        value: Source = lambda b, h, i=i: part(b, h)[i]  # noqa: E731
        entries.append(
            Parameter(
                f"{name}[{i + 1}]",
                f"{name.replace('.', '_')}_{i + 1}",
                unit,
                f"{description}, axis {i + 1}",
                value,
                _at_least_one(value),
                minimum=0.0 if unit == "kg.m2" else None,
            )
        )
    return tuple(entries)


# The parameters of the appendage's realism and of its mount on a bus.
APPENDAGE_PARAMETERS: tuple[Parameter, ...] = (
    Parameter(
        "tip.mass",
        "tip_mass",
        "kg",
        "mass of the body at the tip",
        lambda b, h: _tip(b).mass,
        _at_least_one(lambda b, h: _tip(b).mass),
    ),
    *_components(
        "tip.offset",
        "m",
        "offset of the tip body's centre of mass from the tip, tip section",
        lambda b, h: _tip(b).offset,
    ),
    *_components(
        "tip.inertia",
        "kg.m2",
        "principal moment of inertia of the tip body about its centre of mass, tip section",
        lambda b, h: _tip(b).inertia,
    ),
    Parameter(
        "damping.eta",
        "eta",
        "s",
        "Kelvin-Voigt retardation time of the bending (damping ratio eta*omega/2)",
        lambda b, h: (b.damping or Damping()).eta,
        lambda b, h: max((b.damping or Damping()).eta, 1e-3),
    ),
    *_components(
        "mount.position",
        "m",
        "position of the beam root from the bus reference point, bus",
        lambda b, h: _mount(h).position,
    ),
    *_components(
        "mount.angle",
        "rad",
        "mount angle of R = Rz(a3) Ry(a2) Rx(a1), root to bus",
        lambda b, h: _mount(h).angles,
    ),
)


PARAMETERS: tuple[Parameter, ...] = (
    Parameter("beam.L", "L", "m", "beam length", lambda b, h: b.L, lambda b, h: b.L, positive=True),
    Parameter(
        "beam.rhoA",
        "rhoA",
        "kg/m",
        "mass per unit length at the root",
        lambda b, h: b.rhoA,
        lambda b, h: b.rhoA,
        positive=True,
    ),
    Parameter(
        "beam.EI",
        "EI",
        "N.m2",
        "in-plane bending stiffness EI_z at the root",
        lambda b, h: b.EI,
        lambda b, h: b.EI,
        positive=True,
    ),
    Parameter(
        "beam.EI_w",
        "EI_w",
        "N.m2",
        "out-of-plane bending stiffness EI_y at the root",
        lambda b, h: b.EI_w,
        lambda b, h: b.EI_w,
        positive=True,
    ),
    Parameter(
        "beam.GJ",
        "GJ",
        "N.m2",
        "torsional stiffness GJ",
        lambda b, h: b.GJ,
        lambda b, h: b.GJ,
        positive=True,
    ),
    Parameter(
        "beam.rhoIp",
        "rhoIp",
        "kg.m",
        "torsional inertia per unit length rho*I_p",
        lambda b, h: b.rhoIp,
        lambda b, h: b.rhoIp,
        positive=True,
    ),
    Parameter(
        "beam.EA",
        "EA",
        "N",
        "axial stiffness at the root",
        lambda b, h: b.EA,
        lambda b, h: b.EA,
        positive=True,
    ),
    Parameter(
        "hub.R",
        "R",
        "m",
        "hub radius (beam root offset)",
        lambda b, h: h.R,
        _at_least_one(lambda b, h: h.R),
    ),
    Parameter(
        "hub.J",
        "J",
        "kg.m2",
        "hub inertia about the spin axis",
        lambda b, h: h.J,
        _at_least_one(lambda b, h: h.J),
    ),
    Parameter(
        "likins.Omega",
        "likins_Omega",
        "rad/s",
        "nominal spin rate of the steady axial load",
        nominal_spin,
        _at_least_one(nominal_spin),
        minimum=None,
        follows=final_rate_parameter,
    ),
    Parameter(
        "spinup.Omega_s",
        "Omega_s",
        "rad/s",
        "final spin rate of Kane's profile",
        lambda b, h: h.Omega_s,
        _at_least_one(lambda b, h: h.Omega_s),
        minimum=None,
    ),
    Parameter(
        "spinup.T_s",
        "T_s",
        "s",
        "spin-up time of Kane's profile",
        lambda b, h: h.T_s,
        lambda b, h: h.T_s,
        positive=True,
    ),
    Parameter(
        "hub.Omega",
        "Omega",
        "rad/s",
        "constant spin rate",
        lambda b, h: h.Omega,
        _at_least_one(lambda b, h: h.Omega),
        minimum=None,
    ),
    *APPENDAGE_PARAMETERS,
)
BY_NAME: dict[str, Parameter] = {p.name: p for p in PARAMETERS}
PARAMETER_NAMES: tuple[str, ...] = tuple(BY_NAME)


def parameter(name: str) -> Parameter:
    """The table entry ``name``, or a ValueError listing the parameters."""
    try:
        return BY_NAME[name]
    except KeyError:
        raise ValueError(
            f"{name!r} is not a parameter of a beam model; parameters: {', '.join(BY_NAME)}"
        ) from None


def values_of(names: tuple[str, ...] | list[str], beam: BeamProperties, hub: HubMotion):
    """``{name: value}`` of the named parameters, taken from ``beam`` and ``hub``."""
    return {name: parameter(name).value(beam, hub) for name in names}


def check_fixed(fixed: Mapping[str, float] | None) -> dict[str, float]:
    """Fixed parameter values by name, checked: known names, finite numbers."""
    checked: dict[str, float] = {}
    for key, value in (fixed or {}).items():
        if key not in BY_NAME:
            raise ValueError(
                f"cannot fix {key!r}: not a parameter; fixable: {', '.join(PARAMETER_NAMES)}"
            )
        try:
            number = float(value)
        except (TypeError, ValueError):
            raise ValueError(f"fixed parameter {key!r} must be a number, got {value!r}") from None
        if not math.isfinite(number):
            raise ValueError(f"fixed parameter {key!r} must be finite, got {value!r}")
        checked[key] = number
    return checked
