"""Stability of a coupled loop: eigenvalues of the master's macro step, linearised.

Every unit is linearised at an operating point through its own FMI 2.0 Model Exchange
interface to ``ẋ = A x + B u, y = C x + D u`` over its connected inputs ``u`` and
connected outputs ``y``: with ``fmi2GetDirectionalDerivative`` where the unit provides it
(fmubeam's units built with derivatives: generated from the symbolic model, exact), else
by central differences of its derivatives and outputs (about 1e-10 relative). Holding the
inputs over a macro step H (as the units do), a unit's state advances by ``x⁺ = Φ x + Γ u`` with
``Φ = exp(A H)``, ``Γ = ∫₀ᴴ exp(A s) ds B`` (its own solver is far more accurate than the
coupling). The master then decides which ``u`` each unit steps with and which it reads its
outputs with (:mod:`~.master`):

- Jacobi, constant: every unit steps with ``vₙ`` and reads its outputs with ``vₙ``;
- Jacobi, linear: steps with ``1.5 vₙ − 0.5 vₙ₋₁``, reads with ``2 vₙ − vₙ₋₁``;
- Gauss-Seidel: as Jacobi for sources not yet stepped in the macro step; for sources
  already stepped it steps with ``vₙ₊₁`` (constant) or ``(vₙ + vₙ₊₁)/2`` (linear) and
  reads with ``vₙ₊₁``;
- iterative, converged: steps with ``(vₙ + vₙ₊₁)/2``, reads with ``vₙ₊₁``,

with ``v`` the coupling values (every connected output). That makes one linear map
``(x, vₙ, vₙ₋₁) → (x⁺, vₙ₊₁, vₙ)``; the coupled loop is stable at H when no eigenvalue of
it lies further outside the unit circle than the coupled units' own motion takes it, by
more than 1 % over the horizon (:class:`LinearLoop`). A loop with an undamped mode, such
as a bare appendage on a free bus, is amplified a little at every step by Jacobi with
inputs held (energy is added at a rate proportional to H); "stable over the horizon" then
means a step small enough that this stays below the 1 %. FMPy's ``simulate_ssp`` and
libcosim step as Jacobi with constant inputs. The check is of the loop frozen at each
operating point; a system whose gains change along a run (a saturating controller) is
checked at several points of a run.
"""

from __future__ import annotations

import ctypes
import logging
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.linalg

from fmubeam.runtime.instance import UnitCallError, UnitInstance, UnitLoadError
from fmubeam.studies.cosim.system import System, check_method

log = logging.getLogger(__name__)

# How much the master may amplify a mode beyond the units' own motion over the horizon
# (ln of the amplification: 1 %), and per step for the rounding of defective eigenvalues.
GROWTH_OVER_HORIZON = 0.01
ROUNDING = 1e-9
# The (method, extrapolation) pairs of a stability map, in the order of its columns.
MAP_METHODS = (
    ("jacobi", "constant"),
    ("jacobi", "linear"),
    ("gauss-seidel", "constant"),
    ("gauss-seidel", "linear"),
    ("iterative", "linear"),
)
SMALLEST_STEP, LARGEST_STEP = 1e-5, 1.0
DIFFERENCE_STEP = 1e-6  # relative step of the central differences


class NotLinearizable(ValueError):
    """A unit cannot be linearised here (no FMI 2.0 Model Exchange interface, or it failed,
    or the run did not record its states)."""


@dataclass(frozen=True)
class UnitLinearization:
    """``ẋ = A x + B u, y = C x + D u`` of one unit over its connected inputs and outputs."""

    states: tuple[str, ...]
    inputs: tuple[str, ...]
    outputs: tuple[str, ...]
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray

    def discretized(self, step: float) -> tuple[np.ndarray, np.ndarray]:
        """``(Φ, Γ)`` of a macro step with the inputs held."""
        n, m = self.B.shape
        block = np.zeros((n + m, n + m))
        block[:n, :n], block[:n, n:] = self.A, self.B
        exponential = scipy.linalg.expm(block * step)
        return exponential[:n, :n], exponential[:n, n:]


def state_names(unit: UnitInstance) -> list[str]:
    """The unit's continuous states, in the order of its derivatives."""
    return [d.variable.derivative.name for d in unit.model_description.derivatives]


def linearizable(path: str | Path) -> str | None:
    """None if the unit can be linearised here, else why not."""
    with UnitInstance(path, "CoSimulation") as unit:
        description = unit.model_description
        if unit.fmi_version != 2:
            return "an FMI 3.0 unit (linearised here through FMI 2.0 only)"
        if description.modelExchange is None:
            return "no Model Exchange interface"
    return None


class UnitLinearizer:
    """One Model Exchange instance of a unit, linearised at operating points."""

    def __init__(
        self,
        path: str | Path,
        start_values: Mapping[str, float],
        inputs: Sequence[str],
        outputs: Sequence[str],
        name: str = "unit",
    ) -> None:
        reason = linearizable(path)
        if reason is not None:
            raise NotLinearizable(f"unit {name!r} cannot be linearised: {reason}")
        self.unit = UnitInstance(path, "ModelExchange", instance_name=name)
        try:
            self.unit.start(0.0, dict(start_values))
            fmu = self.unit.fmu
            while fmu.newDiscreteStates()[:1] == (True,):  # newDiscreteStatesNeeded
                pass
            fmu.enterContinuousTimeMode()
        except BaseException:
            self.unit.close()
            raise
        self.states = tuple(state_names(self.unit))
        self.derivatives = [
            d.variable.valueReference for d in self.unit.model_description.derivatives
        ]
        self.inputs, self.outputs = tuple(inputs), tuple(outputs)

    def _references(self, names: Sequence[str]) -> list[int]:
        return [self.unit.variable(name).valueReference for name in names]

    def linearize(
        self, time: float, states: Mapping[str, float], inputs: Mapping[str, float]
    ) -> UnitLinearization:
        """The linear model at ``time`` with ``states`` and connected ``inputs`` (by name)."""
        fmu = self.unit.fmu
        x = np.array([states[name] for name in self.states], dtype=float)
        fmu.setTime(time)
        if x.size:
            fmu.setContinuousStates(_doubles(x), x.size)
        if self.inputs:
            fmu.setReal(self._references(self.inputs), [inputs[n] for n in self.inputs])
        knowns = self._references(self.states) + self._references(self.inputs)
        unknowns = self.derivatives + self._references(self.outputs)
        if self.unit.model_description.modelExchange.providesDirectionalDerivative:
            jacobian = np.zeros((len(unknowns), len(knowns)))
            for column, known in enumerate(knowns):
                jacobian[:, column] = fmu.getDirectionalDerivative(unknowns, [known], [1.0])
        else:
            jacobian = self._differences(x, [inputs[n] for n in self.inputs], unknowns)
        n = len(self.states)
        return UnitLinearization(
            self.states, self.inputs, self.outputs,
            jacobian[:n, :n], jacobian[:n, n:], jacobian[n:, :n], jacobian[n:, n:],
        )  # fmt: skip

    def _differences(self, x: np.ndarray, u: list[float], unknowns: list[int]) -> np.ndarray:
        """∂(ẋ, y)/∂(x, u) by central differences, each step 1e-6 of the variable's
        magnitude plus its nominal (truncation and rounding errors both near 1e-10
        relative)."""
        fmu, inputs = self.unit.fmu, self._references(self.inputs)
        point = np.concatenate([x, u])
        names = self.states + self.inputs
        jacobian = np.zeros((len(unknowns), point.size))

        def evaluate(values: np.ndarray) -> np.ndarray:
            if x.size:
                fmu.setContinuousStates(_doubles(values[: x.size]), x.size)
            if inputs:
                fmu.setReal(inputs, list(values[x.size :]))
            return np.array(fmu.getReal(unknowns))

        for column, name in enumerate(names):
            h = DIFFERENCE_STEP * (abs(point[column]) + self.unit.nominal(name))
            plus, minus = point.copy(), point.copy()
            plus[column] += h
            minus[column] -= h
            jacobian[:, column] = (evaluate(plus) - evaluate(minus)) / (2 * h)
        evaluate(point)
        return jacobian

    def close(self) -> None:
        self.unit.close()


def _doubles(values: np.ndarray) -> ctypes.Array:
    return (ctypes.c_double * values.size)(*values)


@dataclass(frozen=True)
class Loop:
    """A system's connections as index maps: the coupling values are every connected
    output, grouped by unit (as the master orders them)."""

    sources: list[tuple[str, str]]
    inputs: dict[str, list[str]]  # per unit, its connected inputs
    feeds: dict[str, list[int]]  # per unit, the coupling value each of its inputs takes

    @classmethod
    def of(cls, system: System) -> Loop:
        sources: list[tuple[str, str]] = []
        for name in system.units:
            for c in system.connections:
                if c.source == name and (c.source, c.source_variable) not in sources:
                    sources.append((c.source, c.source_variable))
        index = {key: i for i, key in enumerate(sources)}
        inputs = {name: [] for name in system.units}
        feeds = {name: [] for name in system.units}
        for c in system.connections:
            inputs[c.target].append(c.target_variable)
            feeds[c.target].append(index[(c.source, c.source_variable)])
        return cls(sources, inputs, feeds)

    def outputs(self, unit: str) -> list[str]:
        return [variable for name, variable in self.sources if name == unit]


def _weights(method: str, extrapolation: str, known: bool) -> tuple[tuple, tuple]:
    """Weights of (vₙ₊₁, vₙ, vₙ₋₁) in an input over the step and when outputs are read."""
    if method == "iterative":
        return (0.5, 0.5, 0.0), (1.0, 0.0, 0.0)
    if method == "gauss-seidel" and known:
        if extrapolation == "linear":
            return (0.5, 0.5, 0.0), (1.0, 0.0, 0.0)
        return (1.0, 0.0, 0.0), (1.0, 0.0, 0.0)
    if extrapolation == "linear":
        return (0.0, 1.5, -0.5), (0.0, 2.0, -1.0)
    return (0.0, 1.0, 0.0), (0.0, 1.0, 0.0)


def step_matrix(
    loop: Loop,
    linears: Mapping[str, UnitLinearization],
    step: float | Mapping[str, tuple[np.ndarray, np.ndarray]],
    method: str,
    extrapolation: str,
    order: Sequence[str] | None = None,
) -> np.ndarray:
    """The linear map of one macro step, ``(x, vₙ, vₙ₋₁) → (x⁺, vₙ₊₁, vₙ)``; ``step`` is
    the macro step or each unit's ``(Φ, Γ)`` for it."""
    check_method(method, extrapolation)
    order = list(order or linears)
    units = list(linears)
    offsets, n = {}, 0
    for name in units:
        offsets[name] = n
        n += len(linears[name].states)
    s = len(loop.sources)
    size = n + s  # unknowns: x⁺, vₙ₊₁; knowns: x, vₙ, vₙ₋₁
    left = np.eye(size)
    right = np.zeros((size, n + 2 * s))
    source_unit = [unit for unit, _ in loop.sources]
    for name in units:
        linear = linears[name]
        phi, gamma = step[name] if isinstance(step, Mapping) else linear.discretized(step)
        x = slice(offsets[name], offsets[name] + len(linear.states))
        rows = [i for i, (unit, _) in enumerate(loop.sources) if unit == name]
        right[x, x] = phi
        before = set(order[: order.index(name)])
        outputs = [n + r for r in rows]
        for j, source in enumerate(loop.feeds[name]):
            over, read = _weights(method, extrapolation, source_unit[source] in before)
            # vₙ₊₁ is unknown (left side); vₙ and vₙ₋₁ are known (right side)
            left[x, n + source] -= gamma[:, j] * over[0]
            left[outputs, n + source] -= linear.D[:, j] * read[0]
            for column, w_over, w_read in ((n + source, over[1], read[1]),
                                           (n + s + source, over[2], read[2])):  # fmt: skip
                right[x, column] += gamma[:, j] * w_over
                right[outputs, column] += linear.D[:, j] * w_read
        left[np.ix_(outputs, range(x.start, x.stop))] -= linear.C
    solved = np.linalg.solve(left, right)
    shift = np.zeros((s, n + 2 * s))
    shift[:, n : n + s] = np.eye(s)
    return np.vstack([solved, shift])


def coupled_matrix(loop: Loop, linears: Mapping[str, UnitLinearization]) -> np.ndarray:
    """``A`` of the units coupled without a master: every connection an equation, the
    algebraic loops of direct feedthrough solved (the monolithic system's linearisation)."""
    units = list(linears)
    n = sum(len(linears[name].states) for name in units)
    s = len(loop.sources)
    a, b_of_v = np.zeros((n, n)), np.zeros((n, s))
    c, d_of_v = np.zeros((s, n)), np.zeros((s, s))
    offset = 0
    for name in units:
        linear = linears[name]
        x = slice(offset, offset + len(linear.states))
        offset = x.stop
        rows = [i for i, (unit, _) in enumerate(loop.sources) if unit == name]
        a[x, x] = linear.A
        c[np.ix_(rows, range(x.start, x.stop))] = linear.C
        for j, source in enumerate(loop.feeds[name]):
            b_of_v[x, source] += linear.B[:, j]
            d_of_v[rows, source] += linear.D[:, j]
    # v = C x + D v  →  v = (I − D)⁻¹ C x
    return a + b_of_v @ np.linalg.solve(np.eye(s) - d_of_v, c)


def growth(matrix: np.ndarray) -> float:
    """The largest eigenvalue magnitude of a step map."""
    if matrix.size == 0:
        return 0.0
    return float(np.max(np.abs(np.linalg.eigvals(matrix))))


class LinearLoop:
    """A system's loop linearised at operating points, asked whether a step is stable.

    A step is stable over ``horizon`` (s) when at every point the master's step map grows
    per step by no more than the coupled units themselves do over H
    (``exp(H·max(0, max Re λ))``, λ the eigenvalues of :func:`coupled_matrix`: a loop
    frozen on a moving trajectory, such as a turning wheel imbalance, may grow slowly by
    itself; that is not the master's doing), plus :data:`GROWTH_OVER_HORIZON` spread over
    the horizon and :data:`ROUNDING` per step.
    """

    def __init__(
        self,
        loop: Loop,
        points: Sequence[Mapping[str, UnitLinearization]],
        horizon: float,
        order: Sequence[str] | None = None,
    ) -> None:
        if not (horizon > 0 and math.isfinite(horizon)):
            raise ValueError(f"horizon must be a finite number > 0 (s), not {horizon!r}")
        self.loop, self.points, self.order = loop, list(points), order
        self.horizon = horizon
        self.own_growth = [
            max(0.0, float(np.max(np.linalg.eigvals(coupled_matrix(loop, p)).real, initial=0.0)))
            for p in self.points
        ]
        self._steps: dict[float, list[dict[str, tuple[np.ndarray, np.ndarray]]]] = {}

    def _discretized(self, step: float) -> list[dict[str, tuple[np.ndarray, np.ndarray]]]:
        if step not in self._steps:
            self._steps[step] = [
                {name: linear.discretized(step) for name, linear in p.items()} for p in self.points
            ]
        return self._steps[step]

    def stable(self, step: float, method: str, extrapolation: str) -> bool:
        for linears, held, own in zip(
            self.points, self._discretized(step), self.own_growth, strict=True
        ):
            matrix = step_matrix(self.loop, linears, held, method, extrapolation, self.order)
            allowed = step * (own + GROWTH_OVER_HORIZON / self.horizon) + ROUNDING
            if math.log(max(growth(matrix), 1e-300)) > allowed:
                return False
        return True

    def largest_stable_step(
        self,
        method: str,
        extrapolation: str,
        smallest: float = SMALLEST_STEP,
        largest: float = LARGEST_STEP,
    ) -> float:
        """The largest H such that every step up to H (on a ladder of ratio 2^(1/4) from
        ``smallest``, the last interval bisected to 1 %) is stable; 0 if ``smallest`` is
        not, ``largest`` if the whole ladder is."""
        if not self.stable(smallest, method, extrapolation):
            return 0.0
        low, ratio = smallest, 2 ** (1 / 4)
        while low * ratio <= largest * (1 + 1e-12):
            high = low * ratio
            if not self.stable(high, method, extrapolation):
                while high / low > 1.01:
                    middle = math.sqrt(low * high)
                    low, high = (
                        (middle, high)
                        if self.stable(middle, method, extrapolation)
                        else (low, middle)
                    )
                return low
            low = high
        return largest

    def warning(self, step: float, method: str, extrapolation: str) -> str | None:
        """None if ``step`` is stable with the method, else a warning naming the largest
        stable step."""
        if self.stable(step, method, extrapolation):
            return None
        largest = self.largest_stable_step(method, extrapolation)
        label = "iterative" if method == "iterative" else f"{method} with {extrapolation} inputs"
        return (
            f"a macro step of {step:g} s is outside the stable region of {label} (the coupled "
            f"loop, linearised along the run, grows): the largest stable step is {largest:.3g} s"
        )


def linearize_system(
    system: System,
    result: np.ndarray,
    times: Sequence[float],
    start_values: Mapping[str, Mapping[str, float]] | None = None,
) -> list[dict[str, UnitLinearization]]:
    """Every unit linearised at the communication points of ``result`` nearest ``times``.

    ``result`` is a master's result (``"<unit>.<variable>"`` columns) holding every
    unit's states and connected outputs. Raises :class:`NotLinearizable` for a unit that
    cannot be linearised or whose states were not recorded.
    """
    loop = Loop.of(system)
    values = {unit: dict(v) for unit, v in system.start_values.items()}
    for unit, overrides in (start_values or {}).items():
        values.setdefault(unit, {}).update(overrides)
    linearizers: dict[str, UnitLinearizer] = {}
    try:
        for name, path in system.units.items():
            linearizers[name] = UnitLinearizer(
                path, values.get(name, {}), loop.inputs[name], loop.outputs(name), name
            )
        points = []
        for time in times:
            row = result[int(np.argmin(np.abs(result["time"] - time)))]
            linears = {}
            for name, linearizer in linearizers.items():
                missing = [s for s in linearizer.states if f"{name}.{s}" not in row.dtype.names]
                if missing:
                    raise NotLinearizable(
                        f"unit {name!r}: the result does not hold its states {missing}"
                    )
                states = {s: float(row[f"{name}.{s}"]) for s in linearizer.states}
                inputs = {
                    variable: float(row[f"{loop.sources[i][0]}.{loop.sources[i][1]}"])
                    for variable, i in zip(loop.inputs[name], loop.feeds[name], strict=True)
                }
                linears[name] = linearizer.linearize(float(row["time"]), states, inputs)
            points.append(linears)
        return points
    except (UnitCallError, UnitLoadError) as error:
        raise NotLinearizable(f"a unit could not be linearised: {error}") from error
    finally:
        for linearizer in linearizers.values():
            linearizer.close()


def recorded_variables(system: System) -> dict[str, list[str]]:
    """What a run must record for :func:`linearize_system`: each unit's outputs and
    states."""
    record = {}
    for name, path in system.units.items():
        with UnitInstance(path, "CoSimulation", instance_name=name) as unit:
            record[name] = list(dict.fromkeys(unit.names_of("output") + state_names(unit)))
    return record


def operating_times(stop_time: float, start_time: float = 0.0) -> list[float]:
    """Where a run is linearised: at every eighth of its horizon after the start.

    Not at the start itself: there a reaction wheel is at rest relative to the bus, where
    its Coulomb friction is steepest, and the loop frozen there would ask for a step ten
    times smaller than anywhere else although the run passes that point in a step.
    """
    return [start_time + (stop_time - start_time) * k / 8 for k in range(1, 9)]


@dataclass(frozen=True)
class StabilityMap:
    """Largest stable macro step of each (method, extrapolation) of :data:`MAP_METHODS`
    (``largest[(method, extrapolation)]``), from linearisations at ``times`` of a run."""

    system: str
    times: tuple[float, ...]
    largest: dict[tuple[str, str], float]

    def stable(self, step: float, method: str, extrapolation: str) -> bool:
        return step <= self.largest[(method, extrapolation)]


def stability_map(
    system: System,
    result: np.ndarray,
    start_values: Mapping[str, Mapping[str, float]] | None = None,
    methods: Sequence[tuple[str, str]] = MAP_METHODS,
) -> StabilityMap:
    """The stability map of ``system`` about the run ``result`` (recorded with at least
    :func:`recorded_variables`); raises :class:`NotLinearizable`."""
    end = float(result["time"][-1])
    times = operating_times(end, float(result["time"][0]))
    points = linearize_system(system, result, times, start_values)
    linear = LinearLoop(Loop.of(system), points, end - float(result["time"][0]))
    largest = {m: linear.largest_stable_step(*m) for m in methods}
    return StabilityMap(system.name, tuple(times), largest)


NICE_STEPS = (1.0, 2.0, 2.5, 4.0, 5.0)  # mantissas of the steps chosen with a margin


def step_with_margin(largest: float, horizon: float, margin: float = 2.0) -> float:
    """The largest step of 1, 2, 2.5, 4 or 5 times a power of ten that is at most
    ``largest / margin`` and a whole divisor of ``horizon``."""
    limit = largest / margin
    if not limit > 0:
        raise ValueError(f"no stable step to choose from (largest stable step {largest!r})")
    exponent = math.floor(math.log10(limit))
    candidates = sorted(
        (m * 10.0**e for e in range(exponent - 3, exponent + 1) for m in NICE_STEPS),
        reverse=True,
    )
    for step in candidates:
        count = horizon / step
        if step <= limit * (1 + 1e-12) and abs(count - round(count)) < 1e-9 * count:
            return step
    raise ValueError(f"no step up to {limit:g} s divides the horizon {horizon:g} s")
