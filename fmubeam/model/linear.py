"""Linear models of a symbolic model about an operating point, and their modes.

A model is ``ẋ = f(t, x, u, p)``, ``y = g(t, x, u, p)``. About an operating point
``(t₀, x₀, u₀, p)`` its linear model is

    δẋ = A δx + B δu,    δy = C δx + D δu,

with ``A = ∂f/∂x``, ``B = ∂f/∂u``, ``C = ∂g/∂x``, ``D = ∂g/∂u`` differentiated exactly by
CasADi from the symbolic expressions (no finite differences). The operating point is either
given (:func:`operating_point`: a state, inputs, parameters and time) or the **steady spin**
of a beam model (:func:`steady_spin`): the hub turning at a constant rate Ω and the beam at
rest in the hub frame, deformed by the centrifugal load, its elastic coordinates solving
``q̈(q, q̇ = 0) = 0`` (Newton). How the spin rate enters depends on the hub:

- ``constant``: the parameter ``hub.Omega``;
- ``spinup``: the parameter ``spinup.Omega_s``, at the time ``spinup.T_s`` (the spin-up is
  over, the rate is constant from then on);
- ``input``: the inputs ``hub.omega = Ω``, ``hub.alpha = 0``; ``input3d``:
  ``hub.omega[3] = Ω`` (spin about z), the other hub inputs 0;
- ``free``: the states ``hub.theta = 0``, ``hub.omega = Ω``, the input ``hub.torque = 0``
  (steady spin of a free hub needs no torque).

Likins' nominal spin ``likins.Omega`` follows Ω unless it is given: his model is exact
only at the spin its load was computed for.

:func:`modal_analysis` gives, for every pair of eigenvalues of ``A``, the frequency
(|Im λ|), the natural frequency (|λ|), the damping ratio (−Re λ / |λ|), the field of
coordinates the mode shape lives in (axial, in-plane, out-of-plane, twist, hub) and its kind:
``oscillatory``, ``divergent`` (a real pair, one positive: buckled by the centrifugal
softening, as ``conventional`` in-plane above its first bending frequency) or ``rigid``
(λ = 0: the spin angle of a free hub). A mode that is not oscillatory has frequency 0.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace
from pathlib import Path

import casadi as ca
import numpy as np

from fmubeam.model.contract import Model
from fmubeam.model.hub import hub_kind

FIELDS = {
    "q.v": "in-plane",
    "q.w": "out-of-plane",
    "q.phi": "twist",
    "hub.theta": "hub",
    "hub.omega": "hub",
}
NEWTON_TOLERANCE = 1e-12
# |λ| below this fraction of the largest |λ| counts as zero (a rigid-body mode)
RIGID_TOLERANCE = 1e-9
SAVE_FORMATS = (".npz", ".mat")


def identifiers(names: Sequence[str]) -> tuple[str, ...]:
    """Names valid as identifiers in python-control and MATLAB, one per FMI name, in order:
    every character but letters, digits and ``_`` becomes ``_`` (``hub.theta`` →
    ``hub_theta``, ``q.v[2]`` → ``q_v_2``), no trailing ``_``, a letter first, unique."""
    result: list[str] = []
    for name in names:
        text = re.sub(r"_+", "_", re.sub(r"[^A-Za-z0-9_]", "_", name)).strip("_") or "signal"
        if not text[0].isalpha():
            text = "s_" + text
        candidate, count = text, 2
        while candidate in result:
            candidate, count = f"{text}_{count}", count + 1
        result.append(candidate)
    return tuple(result)


@dataclass(frozen=True)
class OperatingPoint:
    """Where a model is linearised: time, every state, every input and the parameters
    that differ from their start values; ``spin`` is the hub rate of a steady spin."""

    time: float
    states: dict[str, float]
    inputs: dict[str, float]
    parameters: dict[str, float] = field(default_factory=dict)
    spin: float | None = None


def _numbers(values: Mapping[str, float] | None, what: str) -> dict[str, float]:
    checked = {}
    for name, value in (values or {}).items():
        number = float(value)
        if not math.isfinite(number):
            raise ValueError(f"{what} {name!r}: value {value!r} is not finite")
        checked[name] = number
    return checked


def _check_names(given: Mapping[str, float], known: list[str], what: str, model: Model) -> None:
    unknown = [name for name in given if name not in known]
    if unknown:
        raise KeyError(
            f"model {model.name!r} has no {what} {', '.join(map(repr, unknown))}; its "
            f"{what}s are: {', '.join(known) or 'none'}"
        )


def operating_point(
    model: Model,
    states: Mapping[str, float] | None = None,
    inputs: Mapping[str, float] | None = None,
    parameters: Mapping[str, float] | None = None,
    time: float = 0.0,
) -> OperatingPoint:
    """A given operating point: states and inputs not named keep their start values."""
    states, inputs = _numbers(states, "state"), _numbers(inputs, "input")
    parameters = _numbers(parameters, "parameter")
    _check_names(states, model.state_names, "state", model)
    _check_names(inputs, model.input_names, "input", model)
    _check_names(parameters, model.parameter_names, "parameter", model)
    if not math.isfinite(time):
        raise ValueError(f"time {time!r} is not finite")
    x = {v.name: states.get(v.name, v.start) for v in model.states}
    u = {v.name: inputs.get(v.name, v.start) for v in model.inputs}
    return OperatingPoint(float(time), x, u, parameters)


def _parameter_value(model: Model, name: str, parameters: Mapping[str, float]) -> float | None:
    """A parameter's value: given, its start value, the number it was fixed to, or None."""
    if name in parameters:
        return parameters[name]
    if name in model.parameter_names:
        return model.parameters[model.parameter_names.index(name)].start
    if model.summary is not None and name in model.summary.fixed:
        return model.summary.fixed[name]
    return None


def _set_spin_parameter(model: Model, name: str, spin: float, parameters: dict) -> None:
    if name in model.parameter_names:
        parameters[name] = spin
        return
    fixed = _parameter_value(model, name, parameters)
    if fixed is None or not math.isclose(fixed, spin, rel_tol=1e-12, abs_tol=0.0):
        raise ValueError(
            f"model {model.name!r}: the spin rate is the parameter {name}, which is "
            f"{'fixed to ' + repr(fixed) if fixed is not None else 'not in the model'}; "
            f"a steady spin at {spin!r} rad/s needs it free (do not fix it)"
        )


def steady_spin(
    model: Model, spin: float, parameters: Mapping[str, float] | None = None
) -> OperatingPoint:
    """The steady spin at rate ``spin`` (rad/s) with the beam's equilibrium deformation."""
    return Linearization(model).steady_spin(spin, parameters)


def _spin_settings(
    model: Model, spin: float, parameters: Mapping[str, float] | None
) -> tuple[dict[str, float], dict[str, float], dict[str, float], float]:
    """States, inputs, parameters and time that make the hub spin steadily at ``spin``."""
    if model.summary is None:
        raise ValueError(f"model {model.name!r} is not a beam model: it has no steady spin")
    if not math.isfinite(spin):
        raise ValueError(f"spin rate {spin!r} is not finite")
    parameters = _numbers(parameters, "parameter")
    _check_names(parameters, model.parameter_names, "parameter", model)
    steady = hub_kind(model.summary.hub_kind).steady_spin(spin)
    for name, value in steady.parameters.items():
        _set_spin_parameter(model, name, value, parameters)
    time = 0.0
    if steady.time_parameter is not None:
        time = float(_parameter_value(model, steady.time_parameter, parameters))
    inputs = {name: 0.0 for name in model.input_names} | steady.inputs
    states = dict(steady.states)
    if "likins.Omega" in model.parameter_names and "likins.Omega" not in parameters:
        parameters["likins.Omega"] = spin
    return states, inputs, parameters, time


def equilibrium(
    model: Model,
    parameters: Mapping[str, float] | None = None,
    inputs: Mapping[str, float] | None = None,
    states: Mapping[str, float] | None = None,
    time: float = 0.0,
) -> np.ndarray:
    """The state at rest in the hub frame: the elastic coordinates ``q.*`` solve q̈ = 0 with
    their rates ``dq.*`` zero; every other state (a free hub's angle and rate) keeps the
    value in ``states`` or its start value."""
    return Linearization(model).equilibrium(parameters, inputs, states, time)


def linearize(model: Model, point: OperatingPoint) -> LinearModel:
    """The exact Jacobians A, B, C, D of ``model`` at ``point``."""
    return Linearization(model).at(point)


class Linearization:
    """The CasADi functions that linearise one model, made once for many operating points
    (a Campbell diagram linearises the same model at every spin rate)."""

    def __init__(self, model: Model) -> None:
        self.model = model
        names = model.state_names
        self._unknown = [i for i, n in enumerate(names) if n.startswith("q.")]
        self._rates = [
            names.index("d" + names[i]) for i in self._unknown if "d" + names[i] in names
        ]
        self._jacobians: ca.Function | None = None
        self._solver: tuple[ca.Function, ca.Function] | None = None

    def steady_spin(
        self, spin: float, parameters: Mapping[str, float] | None = None
    ) -> OperatingPoint:
        """The steady spin at rate ``spin`` (rad/s) with the equilibrium deformation."""
        states, inputs, parameters, time = _spin_settings(self.model, spin, parameters)
        point = operating_point(self.model, states, inputs, parameters, time)
        solved = self.equilibrium(point.parameters, point.inputs, point.states, time)
        states = dict(zip(self.model.state_names, solved.tolist(), strict=True))
        return OperatingPoint(time, states, point.inputs, point.parameters, float(spin))

    def _equilibrium_functions(self) -> tuple[ca.Function, ca.Function]:
        """The residual q ↦ q̈ (the other states, inputs, parameters, time as arguments) and
        Newton's method on it."""
        if self._solver is None:
            model = self.model
            q = ca.MX.sym("q", len(self._unknown))
            base = ca.MX.sym("x", len(model.states))
            position = {i: k for k, i in enumerate(self._unknown)}
            x = ca.vertcat(*[q[position[i]] if i in position else base[i]
                             for i in range(len(model.states))])  # fmt: skip
            arguments = [q, model.t, base, model.u, model.p]
            residual = ca.Function("residual", arguments, [model.ode_function(
                model.t, x, model.u, model.p)[self._rates]])  # fmt: skip
            options = {"abstol": NEWTON_TOLERANCE}
            self._solver = residual, ca.rootfinder("equilibrium", "newton", residual, options)
        return self._solver

    def equilibrium(
        self,
        parameters: Mapping[str, float] | None = None,
        inputs: Mapping[str, float] | None = None,
        states: Mapping[str, float] | None = None,
        time: float = 0.0,
    ) -> np.ndarray:
        """See :func:`equilibrium`."""
        model = self.model
        if len(self._rates) != len(self._unknown):
            raise ValueError(
                f"model {model.name!r}: the equilibrium needs states q.* with rates dq.*; "
                f"states are: {', '.join(model.state_names)}"
            )
        point = operating_point(model, states, inputs, parameters, time)
        x0 = np.array([point.states[n] for n in model.state_names])
        x0[self._rates] = 0.0
        u0 = [point.inputs[n] for n in model.input_names]
        p0 = model.parameter_values(point.parameters)
        residual, solver = self._equilibrium_functions()
        guess = np.zeros(len(self._unknown))
        solution = np.array(solver(guess, point.time, x0, u0, p0)).ravel()
        left = np.array(residual(solution, point.time, x0, u0, p0)).ravel()
        nominal = np.array([model.states[i].nominal for i in self._unknown])
        if not np.all(np.isfinite(solution)) or np.any(np.abs(solution) > 1e5 * nominal):
            raise RuntimeError(f"no equilibrium found for model {model.name!r}")
        if left.size and not np.max(np.abs(left)) <= 1e-6 * max(1.0, np.max(np.abs(x0))):
            raise RuntimeError(
                f"no equilibrium found for model {model.name!r}: the accelerations left "
                f"are {np.max(np.abs(left)):.3g}"
            )
        x0[self._unknown] = solution
        return x0

    def at(self, point: OperatingPoint) -> LinearModel:
        """The exact Jacobians A, B, C, D at ``point``."""
        model = self.model
        if self._jacobians is None:
            self._jacobians = ca.Function(
                "jacobians",
                [model.t, model.x, model.u, model.p],
                [
                    ca.densify(ca.jacobian(model.xdot, model.x)),
                    ca.densify(ca.jacobian(model.xdot, model.u)),
                    ca.densify(ca.jacobian(model.y, model.x)),
                    ca.densify(ca.jacobian(model.y, model.u)),
                    model.y,
                ],
            )
        x0 = np.array([point.states[n] for n in model.state_names], dtype=float)
        u0 = np.array([point.inputs[n] for n in model.input_names], dtype=float)
        p0 = model.parameter_values(point.parameters)
        values = self._jacobians(point.time, x0, u0, p0)
        A, B, C, D, y0 = (np.array(m, dtype=float) for m in values)
        nx, nu, ny = len(x0), len(u0), len(model.outputs)
        return LinearModel(
            name=model.name,
            A=A.reshape(nx, nx),
            B=B.reshape(nx, nu),
            C=C.reshape(ny, nx),
            D=D.reshape(ny, nu),
            states=tuple(model.state_names),
            inputs=tuple(model.input_names),
            outputs=tuple(model.output_names),
            x0=x0,
            u0=u0,
            y0=y0.ravel(),
            point=point,
        )


@dataclass(frozen=True)
class LinearModel:
    """``δẋ = A δx + B δu``, ``δy = C δx + D δu`` about ``point`` (``x0``, ``u0``, ``y0``)."""

    name: str
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    x0: np.ndarray
    u0: np.ndarray
    y0: np.ndarray
    point: OperatingPoint

    def modes(self) -> list[Mode]:
        return modal_analysis(self)

    def arrays(self) -> dict[str, object]:
        """Everything, as arrays (names as arrays of strings), for .npz and .mat files.

        ``states``, ``inputs``, ``outputs`` are the FMI names; ``state_ids``, ``input_ids``,
        ``output_ids`` the same signals, position by position, as identifiers that
        python-control and MATLAB accept (:func:`identifiers`): the map between the two.
        """
        names = sorted(self.point.parameters)
        return {
            "A": self.A,
            "B": self.B,
            "C": self.C,
            "D": self.D,
            "states": np.array(self.states, dtype=object),
            "inputs": np.array(self.inputs, dtype=object),
            "outputs": np.array(self.outputs, dtype=object),
            "state_ids": np.array(identifiers(self.states), dtype=object),
            "input_ids": np.array(identifiers(self.inputs), dtype=object),
            "output_ids": np.array(identifiers(self.outputs), dtype=object),
            "x0": self.x0,
            "u0": self.u0,
            "y0": self.y0,
            "time": np.array(self.point.time),
            "spin": np.array(np.nan if self.point.spin is None else self.point.spin),
            "parameter_names": np.array(names, dtype=object),
            "parameter_values": np.array([self.point.parameters[n] for n in names]),
            "model": np.array(self.name, dtype=object),
        }

    def save(self, path: str | Path) -> Path:
        """Write the model to ``path``: NumPy ``.npz`` or MATLAB ``.mat`` (by its suffix).

        In MATLAB: ``m = load(path); sys = ss(m.A, m.B, m.C, m.D, 'StateName',
        cellstr(m.state_ids), 'InputName', cellstr(m.input_ids), 'OutputName',
        cellstr(m.output_ids))``; in python-control: ``control.ss(m["A"], m["B"], m["C"],
        m["D"], states=list(m["state_ids"]), inputs=..., outputs=...)``.
        """
        path = Path(path)
        if path.suffix not in SAVE_FORMATS:
            raise ValueError(
                f"{path.name}: a linear model is written as {' or '.join(SAVE_FORMATS)}"
            )
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = self.arrays()
        if path.suffix == ".npz":
            np.savez(path, **{k: v.astype(str) if v.dtype == object else v
                              for k, v in arrays.items()})  # fmt: skip
        else:
            from scipy.io import savemat

            savemat(path, arrays, oned_as="column")
        return path


def load_linear_model(path: str | Path) -> dict[str, np.ndarray]:
    """The arrays of a linear model written by :meth:`LinearModel.save` as ``.npz``."""
    with np.load(Path(path)) as data:
        return {k: data[k] for k in data.files}


@dataclass(frozen=True)
class Mode:
    """One mode of a linear model: a pair of eigenvalues of A (see the module docstring)."""

    eigenvalue: complex
    frequency: float  # rad/s, |Im λ|; 0 for a divergent or rigid mode
    natural_frequency: float  # rad/s, |λ|
    damping_ratio: float  # −Re λ / |λ|; nan for λ = 0
    field: str  # axial, in-plane, out-of-plane or hub
    kind: str  # oscillatory, divergent, rigid or overdamped
    label: str = ""  # e.g. "in-plane 1": the field and its rank by frequency

    @property
    def hertz(self) -> float:
        return self.frequency / (2 * math.pi)


def _field(name: str) -> str:
    base = name.split("[")[0]
    return FIELDS.get(base, "axial" if base.startswith("q.") else "other")


def modal_analysis(linear: LinearModel) -> list[Mode]:
    """The modes of ``linear``, by field and frequency (see the module docstring)."""
    eigenvalues, vectors = np.linalg.eig(linear.A)
    positions = [i for i, n in enumerate(linear.states) if _field(n) != "other" and
                 not n.startswith("dq.") and n != "hub.omega"]  # fmt: skip
    fields = [_field(linear.states[i]) for i in positions]
    scale = max(float(np.max(np.abs(eigenvalues))) if eigenvalues.size else 0.0, 1e-300)

    def field_of(k: int) -> str:
        weight: dict[str, float] = {}
        for i, name in zip(positions, fields, strict=True):
            weight[name] = weight.get(name, 0.0) + abs(vectors[i, k]) ** 2
        return max(weight, key=weight.get) if weight else "other"

    modes: list[Mode] = []
    real: dict[tuple[str, str], list[complex]] = {}
    for k, value in enumerate(eigenvalues):
        if value.imag > RIGID_TOLERANCE * scale:
            magnitude = abs(value)
            modes.append(Mode(complex(value), abs(value.imag), magnitude, -value.real / magnitude,
                              field_of(k), "oscillatory"))  # fmt: skip
        elif abs(value.imag) <= RIGID_TOLERANCE * scale:
            kind = "rigid" if abs(value) <= RIGID_TOLERANCE * scale else "real"
            real.setdefault((field_of(k), kind), []).append(complex(value.real))
    for (name, kind), values in real.items():
        values.sort(key=lambda v: abs(v))
        for pair in range(0, len(values) - 1, 2):
            first, second = values[pair], values[pair + 1]
            if kind == "rigid":
                modes.append(Mode(0j, 0.0, 0.0, math.nan, name, "rigid"))
                continue
            largest = max(first.real, second.real)
            divergent = largest > 0
            value = complex(largest if divergent else min(first.real, second.real))
            modes.append(Mode(value, 0.0, abs(value), -value.real / abs(value), name,
                              "divergent" if divergent else "overdamped"))  # fmt: skip
    modes.sort(key=lambda m: (m.field, m.frequency, m.natural_frequency))
    ranked: list[Mode] = []
    counts: dict[str, int] = {}
    for mode in modes:
        counts[mode.field] = counts.get(mode.field, 0) + 1
        ranked.append(replace(mode, label=f"{mode.field} {counts[mode.field]}"))
    return sorted(ranked, key=lambda m: (m.frequency, m.natural_frequency))


def natural_frequencies(
    model: Model,
    parameters: Mapping[str, float] | None = None,
    inputs: Mapping[str, float] | None = None,
    state: np.ndarray | None = None,
) -> np.ndarray:
    """Frequencies (rad/s, ascending) of the motion about ``state`` (default: the
    equilibrium with these parameters and inputs): one per mode of :func:`modal_analysis`,
    0 for a divergent (buckled) or rigid mode. Gyroscopic coupling is included."""
    linearization = Linearization(model)
    x0 = linearization.equilibrium(parameters, inputs) if state is None else np.asarray(state)
    states = dict(zip(model.state_names, np.ravel(x0).tolist(), strict=True))
    point = operating_point(model, states, inputs, parameters)
    return np.array(sorted(mode.frequency for mode in linearization.at(point).modes()))
