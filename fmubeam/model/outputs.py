"""The computed outputs a beam model can have: names, units, descriptions, which apply.

States are outputs of a unit by their own names in addition (a free hub's ``hub.theta``
and ``hub.omega`` are states).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass

from fmubeam.model import formulations
from fmubeam.model.contract import Variable
from fmubeam.model.formulations.base import Formulation
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.model.pointwise import axial_treatment

ALL_OUTPUTS = (
    "tip.u",
    "tip.v",
    "tip.w",
    "tip.twist",
    "tip.attitude[1]",
    "tip.attitude[2]",
    "tip.attitude[3]",
    "hub.theta",
    "hub.omega",
    "hub.torque",
    "root.force[1]",
    "root.force[2]",
    "root.force[3]",
    "root.moment[1]",
    "root.moment[2]",
    "root.moment[3]",
    "energy.kinetic",
    "energy.strain",
    "H",
)

# Outputs a unit has only when asked for by name: a request without ``outputs`` (every
# output that applies) builds the same unit as before they existed.
OPT_IN = ("tip.attitude[1]", "tip.attitude[2]", "tip.attitude[3]")

UNITS = {
    "tip.twist": "rad",
    "tip.attitude": "rad",
    "tip": "m",
    "hub.theta": "rad",
    "hub.omega": "rad/s",
    "hub.torque": "N.m",
    "root.force": "N",
    "root.moment": "N.m",
    "energy": "J",
    "H": "kg.m2/s",
}

DESCRIPTIONS = {
    "tip.u": "axial tip displacement (stretch and foreshortening), hub frame",
    "tip.v": "in-plane tip displacement, hub frame",
    "tip.w": "out-of-plane tip displacement, hub frame",
    "tip.twist": "tip section's turn about the tangent from the tangent's twist-free frame",
    "tip.attitude[1]": "tip section's roll about its tangent x'' (z-y'-x'' angles, hub frame)",
    "tip.attitude[2]": "tip section's pitch about its y' axis (z-y'-x'' angles, hub frame)",
    "tip.attitude[3]": "tip section's yaw about the hub z axis (z-y'-x'' angles, hub frame)",
    "hub.theta": "hub spin angle",
    "hub.omega": "hub spin rate",
    "hub.torque": "torque needed to drive the hub along its prescribed motion",
    "energy.kinetic": "kinetic energy of beam and hub",
    "energy.strain": "strain energy of the beam (with the stiffening potential)",
    "H": "angular momentum about the spin axis",
}


def unit_of(name: str) -> str:
    for prefix, unit in UNITS.items():
        if name.startswith(prefix):
            return unit
    return ""


MOUNTED = {  # a beam mounted on a bus (fmubeam.model.mount): what changes
    "H": "angular momentum about the bus z axis through its reference point",
    "energy.kinetic": "kinetic energy of beam and hub relative to the bus reference point",
}


def describe(name: str, mounted: bool = False) -> str:
    if name.startswith("root.force"):
        if mounted:
            return "force the beam puts on the bus, bus axis " + name[-2]
        return "force the beam puts on the hub, hub axis " + name[-2]
    if name.startswith("root.moment"):
        if mounted:
            return "moment the beam puts on the bus about its reference point, bus axis " + name[-2]
        return "moment the beam puts on the hub about its origin, hub axis " + name[-2]
    if mounted and name in MOUNTED:
        return MOUNTED[name]
    return DESCRIPTIONS.get(name, name)


def output_variable(name: str, mounted: bool = False) -> Variable:
    """The unit variable of a computed output (``mounted``: of a beam mounted on a bus)."""
    return Variable(name, 0.0, unit_of(name), describe(name, mounted))


def available_outputs(
    formulation: str | Formulation, hub: HubMotion, modes: Modes
) -> tuple[str, ...]:
    """The computed outputs (of :data:`ALL_OUTPUTS`) a model of this kind can have."""
    spec = formulations.get(formulation) if isinstance(formulation, str) else formulation
    three_d = (not hub.planar) or modes.outofplane > 0
    # the attitude needs tip angles, which mass points of a strain basis other than exact's
    # lack ("auto" takes that basis when nothing is appended); the roll, a third angle
    # (:func:`attitude`), exists in exact and with torsion
    exact = spec.axial_strain == "exact"
    angled = exact or axial_treatment(spec, modes).kinematics is None
    rolls = angled and (exact or modes.torsion > 0)
    present = {
        "tip.u": spec.axial != "rigid",
        "tip.v": modes.inplane > 0,
        "tip.w": modes.outofplane > 0,
        "tip.twist": modes.torsion > 0,
        "tip.attitude[1]": modes.inplane > 0 and modes.outofplane > 0 and rolls,
        "tip.attitude[2]": angled and modes.outofplane > 0,
        "tip.attitude[3]": angled and modes.inplane > 0,
        "hub.theta": hub.type.prescribed,
        "hub.omega": hub.type.prescribed,
        "hub.torque": not hub.type.free,
        "root.force[1]": True,
        "root.force[2]": True,
        "root.force[3]": three_d,
        "root.moment[1]": three_d,
        "root.moment[2]": three_d,
        "root.moment[3]": True,
        "energy.kinetic": True,
        "energy.strain": True,
        "H": True,
    }
    return tuple(name for name in ALL_OUTPUTS if present[name])


@dataclass(frozen=True)
class OutputParts:
    """What the outputs of a beam model are made of (SX, or MX for mass points): the
    hub-frame tip position with an axial offset added to its first component, T and U of
    the beam (U with any stiffening potential), its angular momentum H and the force and
    moment the beam needs about the hub origin (3-vectors), the spin rate ω₃ and ω̇₃, and
    the physical parameters by equation key (R, L, J); ``hub_omega3``: the spin rate the
    hub's own inertia J has (a mounted beam's bus rate), ω₃ if None; ``alpha3`` is the
    acceleration J has; ``twist`` the tip twist of a model with torsion."""

    tip: Sequence
    tip_axial_offset: object
    kinetic: object
    strain: object
    H: Sequence
    force: Sequence
    moment: Sequence
    omega3: object
    alpha3: object
    parameters: Mapping[str, object]
    hub_omega3: object = None
    twist: object = None
    angles: object = None


def attitude(angles) -> tuple[object, object, object]:
    """(roll, pitch, yaw) of the tip section in the hub frame from the tip angles (ψ, θ, β)
    the tip body sits on: its axes are Rz(ψ)·Ry(−θ)·Rx(β)
    (:func:`fmubeam.model.tip.section_axes`), so the intrinsic z-y'-x'' (yaw, pitch, roll)
    angles are (ψ, −θ, β); Euler angles rather than a quaternion because each reads as
    one bending slope or the twist (β = 0 where the model has no third angle)."""
    roll = angles[2] if angles.numel() > 2 else 0
    return roll, -angles[1], angles[0]


def output_candidates(
    spec: Formulation, hub: HubMotion, modes: Modes, parts: OutputParts
) -> dict[str, object]:
    """Every output a model of this kind has, by name, from its parts; ``hub.theta`` of a
    prescribed motion is None (a closed form of time, added with the model)."""
    p = parts.parameters
    three_d = (not hub.planar) or modes.outofplane > 0
    available = set(available_outputs(spec, hub, modes))
    candidates: dict[str, object] = {}
    if spec.axial != "rigid":
        candidates["tip.u"] = parts.tip[0] - p["R"] - p["L"] + parts.tip_axial_offset
    if modes.inplane:
        candidates["tip.v"] = parts.tip[1]
    if modes.outofplane:
        candidates["tip.w"] = parts.tip[2]
    if modes.torsion:
        candidates["tip.twist"] = parts.twist
    if parts.angles is not None:
        for i, angle in enumerate(attitude(parts.angles)):
            if f"tip.attitude[{i + 1}]" in available:
                candidates[f"tip.attitude[{i + 1}]"] = angle
    if hub.type.prescribed:
        candidates["hub.theta"] = None
        candidates["hub.omega"] = parts.omega3
    if not hub.type.free:
        candidates["hub.torque"] = parts.moment[2] + p["J"] * parts.alpha3
    for i in range(3):
        if three_d or i < 2:
            candidates[f"root.force[{i + 1}]"] = -parts.force[i]
    for i in range(3):
        if three_d or i == 2:
            candidates[f"root.moment[{i + 1}]"] = -parts.moment[i]
    spin = parts.omega3 if parts.hub_omega3 is None else parts.hub_omega3
    candidates["energy.kinetic"] = parts.kinetic + 0.5 * p["J"] * spin**2
    candidates["energy.strain"] = parts.strain
    candidates["H"] = parts.H[2] + p["J"] * spin
    assert set(candidates) == available
    return candidates
