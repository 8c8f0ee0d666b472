"""A three-axis spacecraft: a bus with flexible solar arrays, a star tracker and gyro, the
quaternion-feedback controller and a reaction-wheel assembly.

:class:`CraftDesign` holds the numbers; :meth:`CraftDesign.models` gives the Model of each
unit by unit name and :meth:`CraftDesign.connections` how they connect, for the flexible
craft or its rigid counterpart (the same bus carrying the arrays' rigid inertia). From
them come the co-simulated system (one unit per model) and the monolithic model (all
models in one, :func:`~fmubeam.studies.cosim.monolithic.compose_models`) whose results
share one naming, ``<unit>.<variable>``.

The signal flow: the bus's attitude and rate go to the sensor, its rate also to the wheels
and arrays, its angular acceleration to the arrays; the sensor's measurements go to the
controller, whose torque command goes to the wheels, whose torque on the bus and momentum
come back to the bus and the controller; the arrays' root moments go to the bus. The arrays'
moments are about the bus's reference point, which is taken as inertially fixed
(``hub.accel`` = 0): the translation the root forces would cause is left out (with the
arrays on opposite sides, their forces cancel in the slews here to first order).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from fmubeam.model.assembly import build_model
from fmubeam.model.beam import Damping, preset
from fmubeam.model.contract import Model
from fmubeam.model.hub import HubMotion
from fmubeam.model.linear import natural_frequencies
from fmubeam.model.modes import Modes
from fmubeam.model.mount import Mount
from fmubeam.model.tip import TipBody
from fmubeam.studies.cosim.system import Connection
from fmubeam.studies.spacecraft.companions import bus3d_model
from fmubeam.studies.spacecraft.systems import appendage_names
from fmubeam.studies.spacecraft.three_axis import (
    attitude_controller_model,
    attitude_sensor_model,
    reaction_wheels_model,
)

ARRAY_OUTPUTS = ("tip.v", "tip.w", "root.moment[1]", "root.moment[2]", "root.moment[3]")
AXES = (1, 2, 3)


@dataclass(frozen=True)
class ArrayDesign:
    """A solar array: a beam with a panel at its tip and structural damping, its root on
    the bus's ±y side (``root`` m from the bus's reference point), along ±y.

    The panel (``panel_mass`` kg, centre ``panel_offset`` m beyond the tip, principal
    inertia ``panel_inertia`` about its centre: along the beam, across it in the plane of
    spin, out of that plane) is a :class:`~fmubeam.model.tip.TipBody`; the damping is
    Kelvin–Voigt, with ``damping_ratio`` of critical at the array's first bending
    frequency (clamped, at rest, with its panel). Both arrays share one model: the −y
    array is the +y one with its mount's start values turned (:meth:`mount_values`).

    ``panel_height`` [m] puts the panel's centre off the boom's axis, out of the plane of
    spin (the bus's z for both arrays); ``GJ`` [N·m²] and ``rhoIp`` [kg·m] with
    ``twist_modes`` > 0 give the boom linear torsion modes (``Modes.torsion``), so the
    panel's moment about the boom's axis twists it; without them the boom is torsionally
    rigid, as before.
    """

    formulation: str = "vigneron"
    beam: str = "kane1987"
    inplane_modes: int = 2
    outofplane_modes: int = 2
    panel_mass: float = 5.0
    panel_offset: float = 0.5
    panel_inertia: tuple[float, float, float] = (1.0, 3.0, 2.0)
    damping_ratio: float = 0.005
    root: float = 1.0
    panel_height: float = 0.0
    GJ: float | None = None
    rhoIp: float | None = None
    twist_modes: int = 0

    def panel(self) -> TipBody:
        offset = (self.panel_offset, 0.0, self.panel_height)
        return TipBody(self.panel_mass, offset, self.panel_inertia)

    def outputs(self) -> tuple[str, ...]:
        """The array unit's outputs: :data:`ARRAY_OUTPUTS`, and ``tip.twist`` with torsion."""
        return (*ARRAY_OUTPUTS, "tip.twist") if self.twist_modes else ARRAY_OUTPUTS

    def first_frequency(self) -> float:
        """The first bending frequency (rad/s) of the undamped array clamped at rest."""
        return _first_frequency(self)

    def model(self) -> Model:
        damping = Damping.from_ratio(self.damping_ratio, self.first_frequency())
        return _array_model(self, damping)

    def mount_values(self, side: int) -> dict[str, float]:
        """Start values that put the array on the bus's +y (``side`` = 1) or −y (−1) side."""
        if side > 0:
            return {}
        return {"mount.position[2]": -self.root, "mount.angle[3]": -math.pi / 2}

    def rigid_inertia(self) -> np.ndarray:
        """Diagonal inertia (bus axes, about the bus's reference point) of one undeformed
        array on the ±y side: the beam from y = r to r + L, the panel's mass at
        y = r + L + e and z = h (``panel_height``) and its own inertia (J₁ along the beam =
        bus y, J₂ across in the plane of spin = bus x, J₃ = bus z); the products of inertia
        m (r + L + e) h of a panel off the axis cancel between the two sides."""
        properties = preset(self.beam)
        r, length, h = self.root, properties.L, self.panel_height
        beam = properties.rhoA * ((r + length) ** 3 - r**3) / 3
        panel = self.panel_mass * (r + length + self.panel_offset) ** 2
        along, across, out = self.panel_inertia
        height = self.panel_mass * h**2
        return np.array([beam + panel + across + height, along + height, beam + panel + out])


def _array_model(design: ArrayDesign, damping: Damping) -> Model:
    mount = Mount(position=(0.0, design.root, 0.0), angles=(0.0, 0.0, math.pi / 2))
    beam = preset(design.beam)
    if design.twist_modes:
        beam = beam.with_values(GJ=design.GJ, rhoIp=design.rhoIp)
    return build_model(
        design.formulation,
        beam,
        HubMotion(kind="input3d"),
        Modes(
            inplane=design.inplane_modes,
            outofplane=design.outofplane_modes,
            torsion=design.twist_modes,
        ),
        outputs=design.outputs(),
        tip=design.panel(),
        damping=damping,
        mount=mount,
    )


@functools.lru_cache(maxsize=16)
def _first_frequency(design: ArrayDesign) -> float:
    return float(natural_frequencies(_array_model(design, Damping(0.0)))[0])


@dataclass(frozen=True)
class CraftDesign:
    """The numbers of the craft; every one of them becomes a unit's start value."""

    bus_inertia: tuple[float, float, float] = (3000.0, 2000.0, 3000.0)
    array: ArrayDesign = field(default_factory=ArrayDesign)
    arrays: int = 2
    wheels: int = 4
    wheel_inertia: float = 0.2
    wheel_torque_limit: float = 8.0
    wheel_speed_limit: float = 600.0
    wheel_viscous: float = 1e-4
    natural_frequency: float = 0.3
    damping: float = 0.8
    rate_limit: float = 0.02
    torque_limit: float = 10.0
    sensor_sample_time: float = 0.1

    def inertia(self, flexible: bool = True) -> tuple[float, float, float]:
        """The bus unit's inertia: the bus alone, or the bus carrying the rigid arrays."""
        total = np.array(self.bus_inertia, dtype=float)
        if not flexible:
            total = total + self.arrays * self.array.rigid_inertia()
        return tuple(float(v) for v in total)  # type: ignore[return-value]

    def rigid_inertia(self) -> tuple[float, float, float]:
        """The whole craft's inertia with rigid arrays (what the controller's gains assume)."""
        return self.inertia(flexible=False)

    def array_names(self, flexible: bool = True) -> list[str]:
        return appendage_names(self.arrays) if flexible else []

    def start_values(self) -> dict[str, dict[str, float]]:
        """The start values the units need beyond their own: the arrays' mounts, the first
        on the +y side and the others alternating."""
        return {
            name: self.array.mount_values(1 if k % 2 == 0 else -1)
            for k, name in enumerate(self.array_names())
        }

    def models(self, flexible: bool = True) -> dict[str, Model]:
        """The Model of each unit, by unit name."""
        arrays = self.array_names(flexible)
        models = {
            "bus": bus3d_model(self.inertia(flexible), appendages=len(arrays)),
            "sensor": attitude_sensor_model(sample_time=self.sensor_sample_time),
            "controller": attitude_controller_model(
                self.rigid_inertia(),
                self.natural_frequency,
                self.damping,
                self.rate_limit,
                self.torque_limit,
            ),
            "wheels": reaction_wheels_model(
                self.wheels,
                self.wheel_inertia,
                torque_limit=self.wheel_torque_limit,
                speed_limit=self.wheel_speed_limit,
                viscous=self.wheel_viscous,
            ),
        }
        if arrays:
            array = self.array.model()
            models.update({name: array for name in arrays})
        return models

    def connections(self, flexible: bool = True) -> list[Connection]:
        """How the units connect (see the module's docstring)."""
        connections = [Connection("bus", f"bus.q[{i}]", "sensor", f"q[{i}]") for i in (1, 2, 3, 4)]
        for i in AXES:
            connections += [
                Connection("bus", f"bus.omega[{i}]", "sensor", f"omega[{i}]"),
                Connection("bus", f"bus.omega[{i}]", "wheels", f"bus.omega[{i}]"),
                Connection("controller", f"torque.command[{i}]", "wheels", f"torque.command[{i}]"),
                Connection("wheels", f"torque.bus[{i}]", "bus", f"torque[{i}]"),
                Connection("wheels", f"wheels.H[{i}]", "controller", f"wheels.H[{i}]"),
                Connection("sensor", f"measured.omega[{i}]", "controller", f"measured.omega[{i}]"),
            ]
        connections += [
            Connection("sensor", f"measured.q[{i}]", "controller", f"measured.q[{i}]")
            for i in (1, 2, 3, 4)
        ]
        for k, name in enumerate(self.array_names(flexible)):
            for i in AXES:
                connections += [
                    Connection("bus", f"bus.omega[{i}]", name, f"hub.omega[{i}]"),
                    Connection("bus", f"bus.alpha[{i}]", name, f"hub.alpha[{i}]"),
                    Connection(name, f"root.moment[{i}]", "bus", f"appendage[{k + 1}].moment[{i}]"),
                ]
        return connections


def eigen_axis_rotation(axis: tuple[float, float, float], angle: float) -> tuple[float, ...]:
    """The unit quaternion (scalar first) of a turn by ``angle`` about ``axis``."""
    direction = np.asarray(axis, dtype=float)
    norm = float(np.linalg.norm(direction))
    if not (norm > 0 and math.isfinite(norm)):
        raise ValueError(f"the slew axis must be a nonzero finite vector, not {axis!r}")
    direction /= norm
    return (math.cos(angle / 2), *(float(v) for v in math.sin(angle / 2) * direction))


def reference_start_values(quaternion: tuple[float, ...]) -> dict[str, float]:
    """The controller's start values that command ``quaternion``."""
    return {f"reference.q[{i + 1}]": float(v) for i, v in enumerate(quaternion)}
