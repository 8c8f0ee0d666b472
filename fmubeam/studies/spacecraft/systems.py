"""The systems of the attitude studies: units built, connected and started.

:func:`build_units` and :func:`build_three_axis_units` build the units;
:func:`spinup_system` (bus + appendages under a constant torque), :func:`slew_system`
(with controller, wheel and optionally a gyro), :func:`monolithic_slew_system` (bus and
appendages as one free-hub unit) and :func:`three_axis_system` connect them
(:class:`fmubeam.studies.cosim.System`); :func:`built_in_system` is a study of
``fmubeam cosim`` by name.
"""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import fmpy

from fmubeam.fmu import build_fmu
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import preset
from fmubeam.model.contract import Model
from fmubeam.model.hub import SPINUP, HubMotion
from fmubeam.model.modes import Modes
from fmubeam.studies.cosim import Connection, System
from fmubeam.studies.spacecraft.companions import (
    bus3d_model,
    bus_model,
    controller_model,
    rate_sensor_model,
    wheel_model,
)

APPENDAGE_OUTPUTS = ("tip.v", "root.moment[3]", "H")
PRECISE_SOLVER = SolverSettings(method=SolverMethod.DOPRI5, rtol=1e-10, atol=1e-12)
# Macro steps for a Jacobi master holding inputs at their last values (fmpy.ssp, libcosim):
# half the largest stable step along the run, from `fmubeam stability` (docs/cosimulation.md).
# The slew's appendages outweigh the bus two to one: stable to 0.86 ms (at 0.005 s its
# attitude oscillation grows by 1.32 every 5 s once settled); the spin-up's undamped
# appendage gains energy at every Jacobi step: below 1 % over its 10 s up to 0.093 ms.
EXPLICIT_SLEW_STEP = 0.0004
EXPLICIT_SPINUP_STEP = 0.00004


@dataclass(frozen=True)
class AppendageDesign:
    """The beam model used for every appendage of a study (a cheap, non-stiff default)."""

    formulation: str = "vigneron"
    beam: str = "kane1987"
    inplane_modes: int = 2

    def model(self, hub: HubMotion) -> Model:
        return build_model(
            self.formulation,
            self.beam,
            hub,
            Modes(inplane=self.inplane_modes),
            outputs=APPENDAGE_OUTPUTS,
        )

    def rigid_inertia(self) -> float:
        """Inertia of one undeformed appendage about the hub axis (R = 0): ρA L³/3."""
        properties = preset(self.beam)
        return properties.rhoA * properties.L**3 / 3


SPINUP_SYSTEM = SPINUP.name  # the spin-up study, named as the hub motion it shows


def build_units(
    appendages: int = 1,
    bus_inertia: float = 400.0,
    design: AppendageDesign | None = None,
    cache_dir: str | os.PathLike | None = None,
    solver: SolverSettings | None = None,
) -> dict[str, Path]:
    """Build (or fetch from the cache) the units of a study.

    Keys: ``bus`` (with ``appendages`` moment inputs), ``appendage`` (beam with the hub
    motion as input), ``monolithic`` (the same beam on a free hub of inertia
    ``bus_inertia``), ``controller``, ``wheel``, ``sensor`` (rate gyro).
    """
    design = design or AppendageDesign()
    solver = PRECISE_SOLVER if solver is None else solver
    return {
        "bus": build_fmu(bus_model(bus_inertia, appendages), cache_dir=cache_dir, solver=solver),
        "appendage": build_fmu(
            design.model(HubMotion(kind="input")), cache_dir=cache_dir, solver=solver
        ),
        "monolithic": build_fmu(
            design.model(HubMotion(kind="free", J=bus_inertia)), cache_dir=cache_dir, solver=solver
        ),
        "controller": build_fmu(controller_model(), cache_dir=cache_dir, solver=solver),
        "wheel": build_fmu(wheel_model(), cache_dir=cache_dir, solver=solver),
        "sensor": build_fmu(rate_sensor_model(), cache_dir=cache_dir, solver=solver),
    }


def appendage_names(count: int) -> list[str]:
    """Unit names of the appendages (none is a prefix of another, as fmpy.ssp needs)."""
    return [f"appendage_{chr(ord('a') + i)}" for i in range(count)]


def bus_appendage_connections(appendages: Sequence[str]) -> list[Connection]:
    """Bus rate and acceleration to every appendage, root moments back to the bus."""
    connections = []
    for i, name in enumerate(appendages):
        connections += [
            Connection("bus", "bus.omega", name, "hub.omega"),
            Connection("bus", "bus.alpha", name, "hub.alpha"),
            Connection(name, "root.moment[3]", "bus", f"appendage[{i + 1}].moment"),
        ]
    return connections


def spinup_system(
    units: dict[str, Path],
    torque: float = 50.0,
    stop_time: float = 2.0,
    step_size: float = 0.01,
    appendages: int = 1,
) -> System:
    """A free bus with appendages spun up by a constant external torque."""
    names = appendage_names(appendages)
    return System(
        name=SPINUP_SYSTEM,
        description="bus with flexible appendages spun up by a constant external torque",
        units={"bus": units["bus"], **{name: units["appendage"] for name in names}},
        connections=bus_appendage_connections(names),
        start_values={"bus": {"torque.external": torque}},
        stop_time=stop_time,
        step_size=step_size,
        explicit_step_size=EXPLICIT_SPINUP_STEP,
    )


def slew_system(
    units: dict[str, Path],
    target: float = 0.5,
    appendages: int = 2,
    stop_time: float = 60.0,
    step_size: float = 0.01,
    controller: dict[str, float] | None = None,
    sensor: dict[str, float] | None = None,
) -> System:
    """Attitude slew of a bus with appendages by a PD controller and a reaction wheel.

    ``bus.theta``/``bus.omega`` → controller → wheel → bus; the wheel also reads the bus
    rate (its speed and friction are relative to the bus). The gains place the rigid
    closed loop (the bus unit's default inertia plus the appendages) at ωn = 0.5 rad/s,
    ζ = 0.8, well below the appendages' first bending frequency (3.8 rad/s). With
    ``sensor`` (start values of the rate-sensor unit, ``{}`` for its defaults) the
    controller reads the rate from a ``gyro`` unit instead of the bus.
    """
    names = appendage_names(appendages)
    bus_inertia = bus_model().parameters[0].start
    inertia = bus_inertia + appendages * AppendageDesign().rigid_inertia()
    natural_frequency, damping = 0.5, 0.8
    gains = {
        "control.kp": natural_frequency**2 * inertia,
        "control.kd": 2 * damping * natural_frequency * inertia,
        "control.rate_limit": 0.05,
        "control.torque_limit": 20.0,
        **(controller or {}),
    }
    system = System(
        name="slew",
        description="PD attitude slew of a bus with flexible appendages and a reaction wheel",
        units={
            "bus": units["bus"],
            **{name: units["appendage"] for name in names},
            "controller": units["controller"],
            "wheel": units["wheel"],
        },
        connections=[
            *bus_appendage_connections(names),
            Connection("bus", "bus.theta", "controller", "measured.theta"),
            Connection("bus", "bus.omega", "controller", "measured.omega"),
            Connection("controller", "torque.command", "wheel", "torque.command"),
            Connection("bus", "bus.omega", "wheel", "bus.omega"),
            Connection("wheel", "torque.bus", "bus", "torque.wheel"),
        ],
        start_values={"controller": {"reference": target, **gains}},
        stop_time=stop_time,
        step_size=step_size,
        explicit_step_size=EXPLICIT_SLEW_STEP,
    )
    return with_rate_sensor(system, units, "bus", "bus.omega", sensor)


def with_rate_sensor(
    system: System, units: dict[str, Path], source: str, rate: str, sensor: dict[str, float] | None
) -> System:
    """``system`` with the controller's rate read through a ``gyro`` unit (None: unchanged)."""
    if sensor is None:
        return system
    connections = [
        c
        for c in system.connections
        if not (c.target == "controller" and c.target_variable == "measured.omega")
    ]
    connections += [
        Connection(source, rate, "gyro", "omega"),
        Connection("gyro", "measured", "controller", "measured.omega"),
    ]
    return dataclasses.replace(
        system,
        description=system.description + ", rate from a gyro",
        units={**system.units, "gyro": units["sensor"]},
        connections=connections,
        start_values={**system.start_values, "gyro": dict(sensor)},
    )


def monolithic_slew_system(
    units: dict[str, Path],
    target: float = 0.5,
    appendages: int = 2,
    stop_time: float = 60.0,
    step_size: float = 0.01,
    controller: dict[str, float] | None = None,
    sensor: dict[str, float] | None = None,
) -> System:
    """The slew with bus and appendages in one free-hub unit.

    ``appendages`` symmetric beams moving alike are one beam with ρA, EI (and EA) times
    ``appendages``: the same frequencies, ``appendages`` times the root moment. The
    monolithic unit's hub is the bus (``hub.J`` = bus inertia); controller and wheel stay
    separate units.
    """
    slew = slew_system(units, target, appendages, stop_time, step_size, controller)
    properties = preset(AppendageDesign().beam)
    beam_values = {"beam.rhoA": appendages * properties.rhoA, "beam.EI": appendages * properties.EI}
    names = {v.name for v in fmpy.read_model_description(str(units["monolithic"])).modelVariables}
    if "beam.EA" in names:  # formulations that keep the axial field
        beam_values["beam.EA"] = appendages * properties.EA
    system = System(
        name="slew_monolithic",
        description="the slew with bus and appendages as one monolithic free-hub unit",
        units={
            "craft": units["monolithic"],
            "controller": units["controller"],
            "wheel": units["wheel"],
        },
        connections=[
            Connection("craft", "hub.theta", "controller", "measured.theta"),
            Connection("craft", "hub.omega", "controller", "measured.omega"),
            Connection("controller", "torque.command", "wheel", "torque.command"),
            Connection("craft", "hub.omega", "wheel", "bus.omega"),
            Connection("wheel", "torque.bus", "craft", "hub.torque"),
        ],
        start_values={"controller": slew.start_values["controller"], "craft": beam_values},
        stop_time=stop_time,
        step_size=step_size,
        explicit_step_size=EXPLICIT_SLEW_STEP,
    )
    return with_rate_sensor(system, units, "craft", "hub.omega", sensor)


def monolithic_names(appendages: int = 2) -> dict[str, str]:
    """The monolithic slew's columns in the co-simulated slew's naming: its craft unit is
    the bus (``hub.*`` → ``bus.bus.*``) and carries the appendages, which move alike
    (``craft.tip.v`` → each appendage's ``tip.v``; its root moment is theirs summed, so it
    keeps its own name). Use with :func:`fmubeam.studies.cosim.renamed`."""
    names = {"craft.hub.theta": "bus.bus.theta", "craft.hub.omega": "bus.bus.omega"}
    names["craft.tip.v"] = f"{appendage_names(appendages)[0]}.tip.v"
    return names


def build_three_axis_units(
    bus_inertia: tuple[float, float, float] = (400.0, 400.0, 400.0),
    design: AppendageDesign | None = None,
    outofplane_modes: int = 2,
    cache_dir: str | os.PathLike | None = None,
    solver: SolverSettings | None = None,
) -> dict[str, Path]:
    """Units of a three-axis study: ``bus3d`` (one appendage) and ``appendage3d``.

    The appendage takes the general hub motion (``HubMotion(kind="input3d")``) and bends
    in and out of the plane (``outofplane_modes``).
    """
    design = design or AppendageDesign()
    solver = PRECISE_SOLVER if solver is None else solver
    modes = Modes(inplane=design.inplane_modes, outofplane=outofplane_modes)
    outputs = ("tip.v", "tip.w", "root.moment[1]", "root.moment[2]", "root.moment[3]", "H")
    appendage = build_model(
        design.formulation, design.beam, HubMotion(kind="input3d"), modes, outputs=outputs
    )
    return {
        "bus3d": build_fmu(
            bus3d_model(bus_inertia, appendages=1), cache_dir=cache_dir, solver=solver
        ),
        "appendage3d": build_fmu(appendage, cache_dir=cache_dir, solver=solver),
    }


def three_axis_system(
    units: dict[str, Path],
    torque: tuple[float, float, float] = (0, 0, 50.0),
    stop_time: float = 2.0,
    step_size: float = 0.01,
) -> System:
    """A three-axis bus with one appendage under a constant body-axis torque.

    Body rates and accelerations go to the appendage, its three root moments come back.
    The appendage's ``hub.accel`` stays 0: the bus origin is taken as fixed (the
    translation the root force would cause is left out).
    """
    connections = []
    for i in (1, 2, 3):
        connections += [
            Connection("bus", f"bus.omega[{i}]", "appendage_a", f"hub.omega[{i}]"),
            Connection("bus", f"bus.alpha[{i}]", "appendage_a", f"hub.alpha[{i}]"),
            Connection("appendage_a", f"root.moment[{i}]", "bus", f"appendage[1].moment[{i}]"),
        ]
    return System(
        name="three_axis",
        description="three-axis bus with one flexible appendage under a constant torque",
        units={"bus": units["bus3d"], "appendage_a": units["appendage3d"]},
        connections=connections,
        start_values={"bus": {f"torque[{i + 1}]": float(t) for i, t in enumerate(torque)}},
        stop_time=stop_time,
        step_size=step_size,
    )


BUILT_IN_SYSTEMS = ("slew", "slew-monolithic", SPINUP_SYSTEM)


def built_in_system(name: str) -> System:
    """A built-in study by name (its units built or taken from the cache)."""
    if name == SPINUP_SYSTEM:
        return spinup_system(build_units(appendages=1), stop_time=10.0)
    units = build_units(appendages=2)
    if name == "slew":
        return slew_system(units)
    if name == "slew-monolithic":
        return monolithic_slew_system(units)
    raise ValueError(f"unknown system {name!r}: give an .ssp file or one of {BUILT_IN_SYSTEMS}")
