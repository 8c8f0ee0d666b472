"""A checked scene: what a study builds and how it runs it, and its input signals."""

from __future__ import annotations

from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from fmubeam.fmu.solver import SolverSettings
from fmubeam.model.assembly import build_model, unpruned_model
from fmubeam.model.beam import BeamProperties
from fmubeam.model.contract import Model
from fmubeam.model.hub import SPINUP, HubMotion, kane_spinup
from fmubeam.model.modes import Modes
from fmubeam.model.outputs import available_outputs
from fmubeam.model.parameters import values_of
from fmubeam.runtime.timegrid import time_grid

SIGNAL_KINDS = (SPINUP.name, "sine", "table")  # a spin-up signal follows the hub kind's profile


class SceneError(ValueError):
    """A scene file is missing, unreadable or has a value that is not allowed."""


@dataclass(frozen=True)
class Signal:
    """An input signal of time: Kane's profile, a sine or a piecewise linear table.

    ``derivative = 1`` gives the time derivative (a rate's acceleration), so consistent
    ω and α inputs come from one description.
    """

    kind: str
    settings: tuple[tuple[str, object], ...]

    def __call__(self, t: np.ndarray | ca.MX) -> np.ndarray | ca.MX:
        """The signal at times ``t``: numbers, an array, or a CasADi symbol (every kind but
        a table), so that a model can take the signal as a closed form of time."""
        symbolic = isinstance(t, ca.MX | ca.SX)
        sin, cos = (ca.sin, ca.cos) if symbolic else (np.sin, np.cos)
        t = t if symbolic else np.asarray(t, dtype=float)
        s = dict(self.settings)
        if self.kind == "constant":
            return s["value"] + 0 * t if symbolic else np.full(t.shape, s["value"])
        if self.kind == SPINUP.name:
            _, omega, alpha = kane_spinup(t, s["Omega_s"], s["T_s"])
            return s["scale"] * (alpha if s["derivative"] else omega)
        if self.kind == "sine":
            phase = s["frequency"] * t + s["phase"]
            if s["derivative"]:
                return s["amplitude"] * s["frequency"] * cos(phase)
            return s["offset"] + s["amplitude"] * sin(phase)
        if symbolic:
            raise ValueError("a table signal has no closed form of time (allowed: "
                             "constant, spinup, sine)")  # fmt: skip
        return np.interp(t, s["time"], s["value"])

    def integral(self, t: np.ndarray) -> np.ndarray:
        """∫₀ᵗ of the signal, exact for every kind (a table is linear between its rows and
        held beyond its ends, as when it is evaluated)."""
        t = np.asarray(t, dtype=float)
        s = dict(self.settings)
        if self.kind == "constant":
            return s["value"] * t
        if self.kind == SPINUP.name:
            theta, omega, _ = kane_spinup(t, s["Omega_s"], s["T_s"])
            return s["scale"] * (omega if s["derivative"] else theta)
        if self.kind == "sine":
            amplitude, frequency, phase = s["amplitude"], s["frequency"], s["phase"]
            if s["derivative"]:
                return amplitude * (np.sin(frequency * t + phase) - np.sin(phase))
            if frequency == 0:
                return (s["offset"] + amplitude * np.sin(phase)) * t
            swing = np.cos(frequency * t + phase) - np.cos(phase)
            return s["offset"] * t - amplitude / frequency * swing
        time, value = np.asarray(s["time"], dtype=float), np.asarray(s["value"], dtype=float)
        return _table_integral(time, value, t) - _table_integral(time, value, np.zeros(1))[0]

    def step_averages(self, times: np.ndarray) -> np.ndarray:
        """The mean of the signal over each step [times[k], times[k + 1]] (the last entry:
        the value at the last time): what a unit that holds its input over a step must get
        so that every step receives the signal's exact impulse, without the half-step lag
        of the value at the start of the step."""
        times = np.asarray(times, dtype=float)
        averages = self(times)
        if times.size > 1:
            averages[:-1] = np.diff(self.integral(times)) / np.diff(times)
        return averages


def _table_integral(time: np.ndarray, value: np.ndarray, t: np.ndarray) -> np.ndarray:
    """∫ from time[0] to t of the piecewise-linear table (held beyond its ends)."""
    widths = np.diff(time)
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * widths * (value[1:] + value[:-1]))])
    segment = np.clip(np.searchsorted(time, t, side="right") - 1, 0, time.size - 1)
    start = time[segment]
    span = np.append(widths, 0.0)[segment]  # 0 beyond the last row: the value is held
    following = value[np.minimum(segment + 1, time.size - 1)]
    slope = np.where(span > 0, (following - value[segment]) / np.where(span > 0, span, 1.0), 0.0)
    inside = np.clip(t - start, 0.0, None)
    before = np.where(t < time[0], value[0] * (t - time[0]), 0.0)
    return cumulative[segment] + value[segment] * inside + 0.5 * slope * inside**2 + before


def constant_signal(value: float) -> Signal:
    return Signal("constant", (("value", value),))


@dataclass(frozen=True)
class Scene:
    """A checked scene: what to build and how to run it."""

    name: str
    description: str
    formulations: tuple[str, ...]
    beam: BeamProperties
    hub: HubMotion
    modes: Modes
    outputs: tuple[str, ...] | None
    fixed: tuple[str, ...]
    solver: SolverSettings
    stop_time: float
    output_interval: float
    start_values: dict[str, float] = field(default_factory=dict)
    parameters: dict[str, float] = field(default_factory=dict)
    inputs: dict[str, Signal] = field(default_factory=dict)
    start: str = "rest"
    source: str = "<scene>"

    def only(self, keys: Sequence[str]) -> Scene:
        """The same scene with only the formulations ``keys`` (each must be in the scene).

        Outputs that none of the remaining formulations can compute are left out (a list
        of outputs is checked against the scene's formulations together).
        """
        missing = [key for key in keys if key not in self.formulations]
        if missing or not keys:
            raise SceneError(
                f"{self.source}: formulation(s) {', '.join(missing) or '(none)'} not in the "
                f"scene; it has: {', '.join(self.formulations)}"
            )
        outputs = self.outputs
        if outputs is not None:

            def computable(name: str, chosen: Sequence[str]) -> bool:
                return any(name in available_outputs(k, self.hub, self.modes) for k in chosen)

            outputs = tuple(
                name
                for name in outputs
                if computable(name, keys) or not computable(name, self.formulations)
            )
        return replace(self, formulations=tuple(keys), outputs=outputs)

    def model_exchange_form(self) -> Scene:
        """The same scene with the units for an importer's solver (Model Exchange): the
        axial field, where a formulation has one, quasi-static (solved inside each
        evaluation of the derivatives) instead of stiff states, and the units named
        ``<scene>_me_<formulation>``. Their Co-Simulation interface works as well."""
        return replace(
            self,
            name=f"{self.name}_me",
            modes=replace(self.modes, axial_field="quasi_static"),
        )

    def unit_name(self, formulation: str) -> str:
        return f"{self.name}_{formulation}"

    def fixed_values(self) -> dict[str, float]:
        """The value of each fixed parameter, taken from the scene's beam and hub."""
        return values_of(self.fixed, self.beam, self.hub)

    def model(self, formulation: str) -> Model:
        """The model of one formulation, pruned to what the scene needs."""
        if formulation not in self.formulations:
            raise SceneError(
                f"{self.source}: formulation {formulation!r} is not in this scene; "
                f"the scene has: {', '.join(self.formulations)}"
            )
        outputs = None
        if self.outputs is not None:
            available = available_outputs(formulation, self.hub, self.modes)
            outputs = [name for name in self.outputs if name in available]
        return build_model(
            formulation,
            self.beam,
            self.hub,
            self.modes,
            outputs=outputs,
            name=self.unit_name(formulation),
            fixed=self.fixed_values(),
        )

    def unpruned_model(self, formulation: str) -> Model:
        """The general model of the same formulation, beam and modes (for comparison)."""
        return unpruned_model(
            formulation,
            self.beam,
            self.hub,
            self.modes,
            name=self.unit_name(formulation) + "_unpruned",
        )

    def models(self) -> dict[str, Model]:
        """Every formulation's pruned model, with the scene's names checked against them."""
        built = {key: self.model(key) for key in self.formulations}
        check_names(self, built)
        return built

    def start_values_for(self, model: Model) -> dict[str, float]:
        """FMPy start values of one unit: the parameters and states it has.

        ``start = "steady"`` starts from the equilibrium in the hub frame at t = 0 (the
        steady-spin stretch and deflection), with ``start_values`` added on top.
        """
        parameters = {k: v for k, v in self.parameters.items() if k in model.parameter_names}
        values: dict[str, float] = dict(parameters)
        if self.start == "steady":
            from fmubeam.model.linear import equilibrium

            state = equilibrium(model, parameters=parameters)
            values.update(zip(model.state_names, map(float, state), strict=True))
        for name, value in self.start_values.items():
            if name in model.state_names:
                values[name] = values.get(name, 0.0) + value if self.start == "steady" else value
        return values

    def input_table(self, model: Model, held: bool = True) -> np.ndarray | None:
        """The input signals of one unit at the communication points (FMPy's format).

        ``held`` (a Co-Simulation unit, which holds each input over a step): the row at
        t_k is the signal's mean over [t_k, t_k+1], so each step gets the exact impulse;
        the value at t_k held over the step would lag the signal by half a step (on
        Kane's free hub, 2.5e-3 rad/s of hub rate and twice the tip error). A rate and its
        derivative input (``hub.omega``, ``hub.alpha``) are not held: the unit follows their
        course from the values at the points, so those get the values at the points.
        Otherwise (an importer that interpolates between rows): the values at the points.
        """
        if not model.inputs:
            return None
        pairs = {v.derivative_of for v in model.inputs if v.derivative_of is not None}
        pairs |= {v.name for v in model.inputs if v.derivative_of is not None}
        times = time_grid(0.0, self.stop_time, self.output_interval)
        table = np.zeros(
            times.size, dtype=[("time", float)] + [(n, float) for n in model.input_names]
        )
        table["time"] = times
        for variable in model.inputs:
            signal = self.inputs.get(variable.name, constant_signal(variable.start))
            averaged = held and variable.name not in pairs
            table[variable.name] = signal.step_averages(times) if averaged else signal(times)
        return table

    def input_functions(self, model: Model) -> dict[str, Callable[[np.ndarray], np.ndarray]]:
        """The input signals as functions of time, for :func:`~fmubeam.runtime.simulate_model`."""
        return {name: signal for name, signal in self.inputs.items() if name in model.input_names}


def check_names(scene: Scene, models: Mapping[str, Model]) -> None:
    """Every start value, parameter, input, output and fixed parameter the scene names
    exists in at least one of its units, and every value is inside the declared range of
    the variable in each unit that has it (the unit would refuse it at run time)."""
    origin = scene.source

    def union(attribute: str) -> set[str]:
        return set().union(*(getattr(m, attribute) for m in models.values()))

    states, parameters, inputs = (
        union("state_names"),
        union("parameter_names"),
        union("input_names"),
    )
    outputs = union("output_names") | states
    for key, allowed, what in (
        ("simulation.start_values", states, "states"),
        ("simulation.parameters", parameters, "parameters"),
        ("simulation.inputs", inputs, "inputs"),
    ):
        table = {
            "simulation.start_values": scene.start_values,
            "simulation.parameters": scene.parameters,
            "simulation.inputs": scene.inputs,
        }[key]
        for name in table:
            if name in allowed:
                continue
            if key == "simulation.parameters" and name in scene.fixed:
                raise SceneError(
                    f"{origin}: {key}.{name}: the parameter is fixed by this scene (key "
                    "'fixed'), so it is a constant of the unit and cannot be set at run time"
                )
            raise SceneError(
                f"{origin}: {key}: {name!r} is not one of the {what} of the scene's units; "
                f"allowed: {', '.join(sorted(allowed)) or 'none'}"
            )
    for key, table in (
        ("simulation.start_values", scene.start_values),
        ("simulation.parameters", scene.parameters),
    ):
        for model in models.values():
            declared = {v.name: v for v in model.states + model.parameters}
            for name, value in table.items():
                problem = name in declared and declared[name].range_error(value)
                if problem:
                    raise SceneError(f"{origin}: {key}.{name}: {problem} (unit {model.name})")
    folded = set().union(*(m.summary.fixed for m in models.values()))
    for name in scene.fixed:
        if name not in folded:
            raise SceneError(
                f"{origin}: fixed: {name!r} is not a parameter of any unit of this scene "
                f"(hub kind {scene.hub.kind!r}); parameters: {', '.join(sorted(parameters))}"
            )
    for name in scene.outputs or ():
        if name not in outputs:
            raise SceneError(
                f"{origin}: outputs: {name!r} does not exist for hub kind {scene.hub.kind!r} "
                f"with these modes and formulations; available: {', '.join(sorted(outputs))}"
            )
