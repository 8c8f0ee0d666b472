"""The co-simulation master: fixed macro steps, Jacobi, Gauss-Seidel or iterative coupling.

The units hold their inputs constant over a step, so the master chooses, for each input,
one value that stands for the connected output over the step:

- ``method="jacobi"``: every unit steps with values known at the start of the step;
- ``method="gauss-seidel"``: units step one after the other (``order``) and a unit uses
  the end-of-step values of units that have already stepped;
- ``method="iterative"``: a strongly coupled step. The units' states are saved, the step
  is repeated from them until the end-of-step values of all connected outputs agree with
  the values assumed for them, solved by Anderson-accelerated (interface quasi-Newton)
  iteration.

``extrapolation="constant"`` uses the latest known value of a connected output;
``"linear"`` uses the mean over the step of the straight line through the two latest
values (an extrapolation for values not yet known, the interpolation between start and
end of the step otherwise). Constant coupling is first order in the macro step; linear
coupling, and the converged iterative step (which always uses the start/end mean), are
second order. Every unit is a :class:`~fmubeam.runtime.UnitInstance`: coupled values are
read and set through preallocated arrays, and a unit's failure reason reaches
:class:`CoSimulationError`.

The explicit methods run from a plan made once per run (:class:`_StepPlan`): per unit the
direct set/step/get calls, which coupling value each input takes, and where its outputs
go. The coupling values are three ctypes arrays (previous, current, new) rotated at every
macro step; each unit's connected outputs are read straight into their slice of the new
values, and recorded outputs straight into the result, so a unit step costs four foreign
calls and a few float copies (benchmarks/runner_overhead.py). When every unit is an FMI
2.0 unit, the whole loop runs in C (:mod:`fmubeam.runtime.stepper`).
"""

from __future__ import annotations

import contextlib
import ctypes
import logging
import math
import os
from collections.abc import Callable, Iterable, Sequence
from dataclasses import dataclass, field

import numpy as np

from fmubeam.runtime.instance import Selection, UnitCallError, UnitInstance
from fmubeam.runtime.stepper import FAILED_CALLS, UnitPlan, function_address, stepper
from fmubeam.studies.cosim.ssp import read_ssp
from fmubeam.studies.cosim.system import System, check_method

log = logging.getLogger(__name__)


class CoSimulationError(RuntimeError):
    """A co-simulation could not continue (a unit failed, or values became non-finite).

    ``partial`` is what :meth:`CoSimulation.run` had recorded up to the last complete
    macro step (None if the run had not started), in the format of its result.
    """

    partial: np.ndarray | None = None


@dataclass
class CoSimulationStatistics:
    """What a run cost: macro steps, unit steps (including repeated ones), iterations."""

    macro_steps: int = 0
    unit_steps: int = 0
    iterations: int = 0
    unconverged_steps: int = 0
    largest_residual: float = 0.0  # largest relative residual left by an unconverged step


@dataclass(frozen=True)
class _Exchange:
    """Value references of one unit's coupled variables, where they sit in the coupling
    vector, and a buffer for their values."""

    references: object
    indices: np.ndarray
    buffer: np.ndarray = field(init=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "buffer", np.empty(len(self.indices)))


@dataclass
class _StepPlan:
    """One unit's part of an explicit macro step, prepared once per run.

    ``pairs`` lists, for input ``j`` of the unit, the coupling value ``i`` it takes and
    whether that value's unit has already stepped in this macro step (Gauss-Seidel), in
    which case the new value is known. ``first`` is where the unit's connected outputs
    start in the coupling vector (they are contiguous); ``column`` where its recorded
    outputs start in a result row. ``write``, ``advance``, ``read`` and ``read_record``
    are the unit's direct calls (any FMI version; an FMI 3.0 array of which only some
    elements are connected or recorded goes through a staging array); the raw FMI 2.0
    functions and reference arrays are for the C loop.
    """

    name: str
    unit: UnitInstance
    pairs: list[tuple[int, int, bool]]
    input_selection: Selection
    input_buffer: ctypes.Array
    source_selection: Selection
    first: int
    sources: int
    record_selection: Selection
    recorded: int
    column: int

    def __post_init__(self) -> None:
        unit = self.unit
        self.component = ctypes.c_void_p(unit.component)
        self.calls = unit.call_names
        # the unit's own functions, for the C loop (None: a unit it cannot drive)
        self.do_step, self.get_real, self.set_real = (
            unit.raw_calls() if unit.runs_in_c else (None, None, None)
        )
        self.inputs = len(self.pairs)
        # addresses as integers: ctypes converts them faster than array objects
        self.inputs_at = ctypes.addressof(self.input_selection.references)
        self.buffer_at = ctypes.addressof(self.input_buffer)
        self.sources_at = ctypes.addressof(self.source_selection.references)
        self.record_at = ctypes.addressof(self.record_selection.references)
        self.write = _writing(unit, self.input_selection)
        self.advance = unit.stepper()
        self.read = _reading(unit, self.source_selection)
        self.read_record = _reading(unit, self.record_selection)


def _reading(unit: UnitInstance, selection: Selection) -> Callable[[int], int]:
    """``read(address)``: the selected values, one per name, into memory at ``address``."""
    read = unit.reader(selection)
    if selection.complete:
        return read
    staging, positions = np.empty(selection.count), selection.positions
    size = len(positions)

    def read_picked(address: int) -> int:
        status = read(staging.ctypes.data)
        picked = np.ctypeslib.as_array((ctypes.c_double * size).from_address(address))
        picked[:] = staging[positions]
        return status

    return read_picked


def _writing(unit: UnitInstance, selection: Selection) -> Callable[[int], int]:
    """``write(address)``: the selected values, one per name, from memory at ``address``
    (the other elements of an FMI 3.0 array as the unit holds them)."""
    write = unit.writer(selection)
    if selection.complete:
        return write
    size = len(selection)

    def write_completed(address: int) -> int:
        values = np.ctypeslib.as_array((ctypes.c_double * size).from_address(address))
        return write(unit.complete_values(selection, values).ctypes.data)

    return write_completed


class AndersonSolver:
    """Solve Y = G(Y) by Anderson acceleration (interface quasi-Newton, least squares).

    Keeps the differences of residuals and of G values of earlier iterations; the next
    iterate is the combination of G values that minimises the linearised residual. It
    converges where plain fixed-point iteration diverges (strong coupling, a large
    appendage-to-bus inertia ratio) and solves a linear coupling in at most dim+1 steps.
    ``history=0`` is plain (relaxed) fixed-point iteration, Y ← Y + relaxation·(G(Y) − Y).
    """

    def __init__(self, first_relaxation: float = 1.0, history: int = 10) -> None:
        self.first_relaxation = first_relaxation
        self.history = history
        self._residuals: list[np.ndarray] = []
        self._values: list[np.ndarray] = []

    def next(self, guess: np.ndarray, mapped: np.ndarray) -> np.ndarray:
        residual = mapped - guess
        self._residuals.append(residual)
        self._values.append(mapped)
        if len(self._residuals) == 1 or self.history == 0:
            return guess + self.first_relaxation * residual
        start = max(0, len(self._residuals) - 1 - self.history)
        residual_differences = np.column_stack(
            [
                self._residuals[i + 1] - self._residuals[i]
                for i in range(start, len(self._residuals) - 1)
            ]
        )
        value_differences = np.column_stack(
            [self._values[i + 1] - self._values[i] for i in range(start, len(self._values) - 1)]
        )
        weights, *_ = np.linalg.lstsq(residual_differences, residual, rcond=None)
        return mapped - value_differences @ weights


class CoSimulation:
    """Instantiates the units of a :class:`System` and steps them together.

    Use as a context manager, or call :meth:`close`; :meth:`run` may be called once.
    """

    def __init__(
        self,
        system: System,
        *,
        start_time: float = 0.0,
        start_values: dict[str, dict[str, float]] | None = None,
    ) -> None:
        self.system = system
        self.start_time = start_time
        values = {unit: dict(v) for unit, v in system.start_values.items()}
        for unit, overrides in (start_values or {}).items():
            if unit not in system.units:
                raise KeyError(f"start values given for an unknown unit {unit!r}")
            values.setdefault(unit, {}).update(overrides)
        self.units: dict[str, UnitInstance] = {}
        try:
            for name, path in system.units.items():
                unit = self.units[name] = UnitInstance(path, instance_name=name)
                if not unit.can_save_state:
                    log.info("unit %s cannot get and set its state: no iterative coupling", name)
                unit.start(start_time, values.get(name, {}))
        except UnitCallError as error:
            self.close()
            raise CoSimulationError(f"a unit could not be initialised: {error}") from error
        except BaseException:
            self.close()
            raise
        # The coupling vector: every distinct connected output, grouped by unit (each
        # unit's outputs contiguous, so that one read fills them).
        self.sources: list[tuple[str, str]] = []
        for name in self.units:
            for c in system.connections:
                if c.source == name and (c.source, c.source_variable) not in self.sources:
                    self.sources.append((c.source, c.source_variable))
        self._source_index = {key: i for i, key in enumerate(self.sources)}
        self.scale = np.array([self.units[u].nominal(v) for u, v in self.sources])
        # per unit, the value references of its sources and of its connected inputs, with
        # the coupling indices they map to and a buffer: read and set in one call each
        self._reads: dict[str, _Exchange] = {}
        self._writes: dict[str, _Exchange] = {}
        for name, unit in self.units.items():
            indices = [i for i, (u, _) in enumerate(self.sources) if u == name]
            if indices:
                variables = [self.sources[i][1] for i in indices]
                self._reads[name] = _Exchange(unit.references(variables), np.array(indices))
            targets = [c for c in system.connections if c.target == name]
            if targets:
                self._writes[name] = _Exchange(
                    unit.references([c.target_variable for c in targets]),
                    np.array([self._source_index[(c.source, c.source_variable)] for c in targets]),
                )
        for name in self._writes:
            self._hold_inputs(name)
        self.statistics = CoSimulationStatistics()
        self.coupling: tuple[str, str, float] | None = None  # what run() used: method, ...
        self._has_run = False

    def _hold_inputs(self, name: str) -> None:
        """The master sets one value per input that stands for the whole macro step (for the
        linear methods its mean over the step), so an FMI 2.0 unit that would otherwise
        follow its inputs' course (a rate along its derivative input) is told to hold them:
        first input derivatives 0."""
        unit = self.units[name]
        if unit.fmi_version != 2 or not unit.model_description.coSimulation.canInterpolateInputs:
            return
        targets = [c.target_variable for c in self.system.connections if c.target == name]
        references = [unit.variables[v].valueReference for v in targets]
        self._call(name, "hold the inputs of", unit.fmu.setRealInputDerivatives, references,
                   [1] * len(references), [0.0] * len(references))  # fmt: skip

    # -- coupling values -------------------------------------------------------------
    def read_sources(
        self, units: Iterable[str] | None = None, into: np.ndarray | None = None
    ) -> np.ndarray:
        """Current values of the connected outputs (of ``units`` only, into ``into``)."""
        values = np.zeros(len(self.sources)) if into is None else into
        for unit in self.units if units is None else units:
            exchange = self._reads.get(unit)
            if exchange is not None:
                self._call(unit, "read", self.units[unit].get_into, exchange.references,
                           exchange.buffer)  # fmt: skip
                values[exchange.indices] = exchange.buffer
        return values

    def apply_inputs(self, values: np.ndarray, units: Iterable[str] | None = None) -> None:
        """Set the connected inputs (of ``units``) from coupling values ``values``."""
        for unit in self.units if units is None else units:
            exchange = self._writes.get(unit)
            if exchange is not None:
                exchange.buffer[:] = values[exchange.indices]
                self._call(unit, "set the inputs of", self.units[unit].set_from,
                           exchange.references, exchange.buffer)  # fmt: skip

    def _call(self, unit: str, what: str, function, *arguments) -> None:
        try:
            function(*arguments)
        except UnitCallError as error:
            raise CoSimulationError(f"could not {what} unit {unit!r}: {error}") from error

    def _relative_residual(self, residual: np.ndarray, values: np.ndarray) -> float:
        """Largest residual relative to |value| + nominal (≤ tolerance means converged)."""
        if residual.size == 0:
            return 0.0
        return float(np.max(np.abs(residual) / (np.abs(values) + self.scale)))

    def solve_loops(
        self, guess: np.ndarray | None = None, tolerance: float = 1e-12, max_iterations: int = 50
    ) -> np.ndarray:
        """Consistent coupling values at the current communication point.

        Outputs with direct feedthrough depend on inputs at the same instant (the bus's
        α on the appendage moments, the beam's root moment on α): an algebraic loop,
        solved here by setting inputs and reading outputs, no unit stepping.
        """
        solver = AndersonSolver()
        guess = self.read_sources() if guess is None else guess
        for _ in range(max_iterations):
            self.apply_inputs(guess)
            mapped = self.read_sources()
            if self._relative_residual(mapped - guess, mapped) <= tolerance:
                return mapped
            guess = solver.next(guess, mapped)
        log.warning("algebraic loop did not converge in %d iterations", max_iterations)
        return mapped

    # -- stepping --------------------------------------------------------------------
    def _do_step(self, unit: str, time: float, step: float) -> None:
        self.statistics.unit_steps += 1
        try:
            self.units[unit].step(time, step)
        except UnitCallError as error:
            raise CoSimulationError(
                f"unit {unit!r} failed to step at t = {time:g}: {error}"
            ) from error

    def run(
        self,
        stop_time: float | None = None,
        step_size: float | None = None,
        method: str | None = None,
        extrapolation: str | None = None,
        *,
        order: Sequence[str] | None = None,
        tolerance: float = 1e-10,
        max_iterations: int = 30,
        acceleration: str = "anderson",
        consistent_outputs: bool = False,
        record: dict[str, Sequence[str]] | None = None,
        progress: Callable[[float, float], None] | None = None,
    ) -> np.ndarray:
        """Step the system to ``stop_time``; returns the recorded values per macro step.

        The iterative method solves each step's coupling with ``acceleration="anderson"``
        (default) or by plain substitution, ``"fixed-point"``.
        ``consistent_outputs=True`` also solves the algebraic loops of direct feedthrough
        at every communication point of the Jacobi and Gauss-Seidel methods (no step is
        repeated); without it, feedthrough outputs at a communication point reflect the
        extrapolated end-of-step inputs only, the plain explicit scheme.

        ``record[unit]`` lists the variables to record (default: every output of every
        unit). The result is a structured array with ``time`` and ``"<unit>.<variable>"``
        fields, plus ``iterations`` (coupling iterations of each step, 1 without iterating).
        ``progress(time, stop_time)`` is called about every percent of the run. When a unit
        fails, the :class:`CoSimulationError` carries the steps done so far as ``partial``.
        """
        if self._has_run:
            raise RuntimeError("a CoSimulation runs once: make a new one for another run")
        self._has_run = True
        system = self.system
        stop_time = system.stop_time if stop_time is None else stop_time
        step_size = system.step_size if step_size is None else step_size
        stuck = [name for name, u in self.units.items() if not u.can_save_state]
        if method is None and system.method == "iterative" and stuck:
            # the system's default is beyond what its units allow: the most capable method
            # they do allow, order-independent as the fixed-step masters of other tools
            method = "jacobi"
            log.info(
                "units %s cannot get and set their state: coupling with jacobi (%s "
                "extrapolation) instead of the system's iterative method",
                ", ".join(stuck), extrapolation or system.extrapolation,
            )  # fmt: skip
        method = method or system.method
        extrapolation = extrapolation or system.extrapolation
        check_method(method, extrapolation)
        self.coupling = (method, extrapolation, step_size)
        if acceleration not in ("anderson", "fixed-point"):
            raise ValueError(
                f"acceleration must be 'anderson' or 'fixed-point', not {acceleration!r}"
            )
        self._history = 10 if acceleration == "anderson" else 0
        if not (step_size > 0 and math.isfinite(step_size)):
            raise ValueError(f"step_size must be > 0, got {step_size!r}")
        order = list(order) if order is not None else list(self.units)
        if sorted(order) != sorted(self.units):
            raise ValueError(f"order must list every unit once: {', '.join(self.units)}")
        if method == "iterative" and stuck:
            raise ValueError(
                f"iterative coupling needs state rollback, and units {stuck} cannot get and set "
                "their state; allowed for them: jacobi, gauss-seidel"
            )
        record = record or {name: unit.names_of("output") for name, unit in self.units.items()}
        columns = [(unit, variable) for unit, variables in record.items() for variable in variables]
        recorded = {unit: self.units[unit].references(list(v)) for unit, v in record.items()}

        steps = max(1, round((stop_time - self.start_time) / step_size))
        if abs(steps * step_size - (stop_time - self.start_time)) > 1e-9 * max(1.0, stop_time):
            raise ValueError(f"stop time {stop_time} is not a whole number of steps {step_size}")
        rows = np.zeros((steps + 1, len(columns)))
        iterations = np.zeros(steps + 1, dtype=int)

        plans = self._plans(order, recorded, record, sequential=method == "gauss-seidel")
        row_bytes, address = rows.strides[0], rows.ctypes.data

        def record_row(index: int) -> None:
            at = address + index * row_bytes
            for plan in plans:
                if plan.recorded:
                    status = plan.read_record(at + 8 * plan.column)
                    if status > 1:
                        self._failed(plan, "read", "get", status)

        def result_of(count: int) -> np.ndarray:
            dtype = [("time", float)] + [(f"{u}.{v}", float) for u, v in columns]
            dtype.append(("iterations", int))
            result = np.zeros(count, dtype=dtype)
            result["time"] = self.start_time + step_size * np.arange(count)
            for i, (unit, variable) in enumerate(columns):
                result[f"{unit}.{variable}"] = rows[:count, i]
            result["iterations"] = iterations[:count]
            return result

        # previous, current and new coupling values: three slices of one array, rotated
        size = len(self.sources)
        values = (ctypes.c_double * max(3 * size, 1))()
        slices = [(ctypes.c_double * max(size, 1)).from_buffer(values, 8 * size * k)
                  for k in range(3)]  # fmt: skip
        previous, current, new = ((b, np.ctypeslib.as_array(b)[:size]) for b in slices)
        current[1][:] = self.solve_loops()
        previous[1][:] = current[1]
        record_row(0)
        linear = extrapolation == "linear"
        explicit = method != "iterative" and not consistent_outputs
        in_c = all(unit.runs_in_c for unit in self.units.values())  # the C loop's calls
        kernel = stepper() if explicit and progress is None and in_c else None
        if kernel is not None:
            before = self.statistics.macro_steps
            try:
                self._explicit_steps_in_c(kernel, plans, linear, step_size, steps, values, size,
                                          rows)  # fmt: skip
            except CoSimulationError as error:
                error.partial = result_of(self.statistics.macro_steps - before + 1)
                raise
            iterations[1:] = 1
        report_every = max(1, steps // 100)
        for n in range(steps if kernel is None else 0):
            time = self.start_time + n * step_size
            try:
                if method == "iterative":
                    end, iterations[n + 1] = self._iterative_step(
                        time, step_size, current[1], previous[1], extrapolation, tolerance,
                        max_iterations,
                    )  # fmt: skip
                    new[1][:] = end
                else:
                    self._explicit_step(plans, time, step_size, previous[0], current[0], new[0],
                                        linear)  # fmt: skip
                    if consistent_outputs:
                        new[1][:] = self.solve_loops(new[1].copy())
                    iterations[n + 1] = 1
                if not math.isfinite(sum(new[0][:size])):
                    raise CoSimulationError(
                        f"coupling values became non-finite at t = {time + step_size:g}"
                    )
            except CoSimulationError as error:
                error.partial = result_of(n + 1)
                raise
            previous, current, new = current, new, previous
            self.statistics.macro_steps += 1
            record_row(n + 1)
            if progress is not None and ((n + 1) % report_every == 0 or n + 1 == steps):
                progress(time + step_size, self.start_time + steps * step_size)
        return result_of(steps + 1)

    def _plans(
        self,
        order: list[str],
        recorded: dict[str, object],
        record: dict[str, Sequence[str]],
        sequential: bool,
    ) -> list[_StepPlan]:
        """The explicit step of every unit, in stepping order (see :class:`_StepPlan`).

        Only Gauss-Seidel (``sequential``) takes the new values of the units stepped before
        in the macro step; Jacobi steps every unit from the values at the step's start.
        """
        column_of, position = {}, 0
        for unit, variables in record.items():
            column_of[unit] = position
            position += len(variables)
        plans = []
        for position, name in enumerate(order):
            unit = self.units[name]
            before = set(order[:position])
            targets = [c for c in self.system.connections if c.target == name]
            pairs = [
                (
                    j,
                    self._source_index[(c.source, c.source_variable)],
                    sequential and c.source in before,
                )
                for j, c in enumerate(targets)
            ]
            mine = [i for i, (source, _) in enumerate(self.sources) if source == name]
            plans.append(_StepPlan(
                name=name, unit=unit, pairs=pairs,
                input_selection=unit.references([c.target_variable for c in targets]),
                input_buffer=(ctypes.c_double * max(len(targets), 1))(),
                source_selection=unit.references([self.sources[i][1] for i in mine]),
                first=mine[0] if mine else 0, sources=len(mine),
                record_selection=recorded.get(name, unit.references([])),
                recorded=len(record.get(name, ())), column=column_of.get(name, 0),
            ))  # fmt: skip
        return plans

    def _explicit_steps_in_c(
        self,
        kernel,
        plans: list[_StepPlan],
        linear: bool,
        step: float,
        steps: int,
        values: ctypes.Array,
        size: int,
        rows: np.ndarray,
    ) -> None:
        """Every macro step of an explicit method in the C loop of
        :mod:`fmubeam.runtime.stepper`: the calls :meth:`_explicit_step` and the recording
        make, in the same order."""
        keep = []  # the arrays the C plans point into

        def address(array: ctypes.Array) -> int:
            keep.append(array)
            return ctypes.addressof(array)

        table = (UnitPlan * len(plans))()
        for entry, plan in zip(table, plans, strict=True):
            entry.component = plan.component.value
            entry.do_step = function_address(plan.do_step)
            entry.get_real = function_address(plan.get_real)
            entry.set_real = function_address(plan.set_real)
            entry.inputs = plan.inputs
            entry.input_references = plan.inputs_at
            entry.input_source = address((ctypes.c_long * max(plan.inputs, 1))(
                *[i for _, i, _ in plan.pairs]))  # fmt: skip
            entry.input_known = address((ctypes.c_int * max(plan.inputs, 1))(
                *[int(known) for _, _, known in plan.pairs]))  # fmt: skip
            entry.input_buffer = plan.buffer_at
            entry.sources, entry.source_references = plan.sources, plan.sources_at
            entry.first = plan.first
            entry.recorded, entry.record_references = plan.recorded, plan.record_at
            entry.column = plan.column
        rotation = (ctypes.c_int * 3)(0, 1, 2)
        failed_step, failed_unit, failed_call = ctypes.c_long(), ctypes.c_long(), ctypes.c_int()
        status = kernel.fmubeam_explicit_steps(
            table, len(plans), int(linear), self.start_time, step, 0, steps, values, size,
            rotation, rows.ctypes.data, rows.shape[1], ctypes.byref(failed_step),
            ctypes.byref(failed_unit), ctypes.byref(failed_call),
        )  # fmt: skip
        done = failed_step.value if status else steps
        self.statistics.macro_steps += done
        self.statistics.unit_steps += done * len(plans)
        if status:
            n, function = failed_step.value, FAILED_CALLS[failed_call.value]
            if function == "not finite":
                time = self.start_time + (n + 1) * step
                raise CoSimulationError(f"coupling values became non-finite at t = {time:g}")
            kind = {"fmi2SetReal": "set", "fmi2GetReal": "get"}.get(function, "step")
            what = {"set": "set the inputs of", "get": "read"}.get(kind, "step")
            self._failed(plans[failed_unit.value], what, kind, status, self.start_time + n * step)

    def _failed(self, plan: _StepPlan, what: str, kind: str, status: int, at=None) -> None:
        """Raise the CoSimulationError of a failed call (``kind``: get, set or step) of one
        unit."""
        try:
            plan.unit.check(plan.calls[kind], status)
        except UnitCallError as error:
            if kind == "step":
                message = f"unit {plan.name!r} failed to step at t = {at:g}: {error}"
            else:
                message = f"could not {what} unit {plan.name!r}: {error}"
            raise CoSimulationError(message) from error

    def _explicit_step(
        self,
        plans: list[_StepPlan],
        time: float,
        step: float,
        previous: ctypes.Array,
        current: ctypes.Array,
        new: ctypes.Array,
        linear: bool,
    ) -> None:
        """One Jacobi or Gauss-Seidel macro step: fills ``new`` with the end values.

        Each unit steps with, for every input, the value standing for its source over the
        step (constant: the latest known value; linear: the mean of the line through the
        two latest values), then gets the end-of-step estimate before its outputs are read
        (what feedthrough outputs need; with constant extrapolation it is the same value).
        """
        new_at = ctypes.addressof(new)
        for plan in plans:
            buffer = plan.input_buffer
            if plan.inputs:
                for j, i, known in plan.pairs:
                    if linear:
                        buffer[j] = (0.5 * (current[i] + new[i]) if known
                                     else 1.5 * current[i] - 0.5 * previous[i])  # fmt: skip
                    else:
                        buffer[j] = new[i] if known else current[i]
                status = plan.write(plan.buffer_at)
                if status > 1:
                    self._failed(plan, "set the inputs of", "set", status)
            status = plan.advance(time, step)
            if status > 1:
                self._failed(plan, "step", "step", status, time)
            if plan.inputs and linear:
                for j, i, known in plan.pairs:
                    buffer[j] = new[i] if known else 2.0 * current[i] - previous[i]
                status = plan.write(plan.buffer_at)
                if status > 1:
                    self._failed(plan, "set the inputs of", "set", status)
            if plan.sources:
                at = new_at + 8 * plan.first
                status = plan.read(at)
                if status > 1:
                    self._failed(plan, "read", "get", status)
        self.statistics.unit_steps += len(plans)

    def _iterative_step(
        self,
        time: float,
        step: float,
        current: np.ndarray,
        previous: np.ndarray,
        extrapolation: str,
        tolerance: float,
        max_iterations: int,
    ) -> tuple[np.ndarray, int]:
        """One strongly coupled macro step with state rollback: end values, iterations."""
        guess = 2 * current - previous if extrapolation == "linear" else current.copy()
        saved = {name: unit.save_state() for name, unit in self.units.items()}
        solver = AndersonSolver(history=self._history)
        try:
            for iteration in range(1, max_iterations + 1):
                if iteration > 1:
                    for name, unit in self.units.items():
                        unit.restore_state(saved[name])
                self.apply_inputs(0.5 * (current + guess))
                for name in self.units:
                    self._do_step(name, time, step)
                # End-of-step outputs with the end-of-step inputs (direct feedthrough).
                self.apply_inputs(guess)
                mapped = self.read_sources()
                residual = self._relative_residual(mapped - guess, mapped)
                self.statistics.iterations += 1
                if residual <= tolerance:
                    break
                guess = solver.next(guess, mapped)
            else:
                self.statistics.unconverged_steps += 1
                self.statistics.largest_residual = max(self.statistics.largest_residual, residual)
        finally:
            for name, unit in self.units.items():
                unit.free_state(saved[name])
        return mapped, iteration

    # -- lifetime --------------------------------------------------------------------
    def close(self) -> None:
        """Terminate and free every unit and delete the extracted files."""
        for unit in self.units.values():
            with contextlib.suppress(UnitCallError, RuntimeError):
                unit.terminate()
            unit.close()
        self.units = {}

    def __enter__(self) -> CoSimulation:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()


def cosimulate(
    system: System | str | os.PathLike,
    stop_time: float | None = None,
    step_size: float | None = None,
    method: str | None = None,
    extrapolation: str | None = None,
    *,
    start_values: dict[str, dict[str, float]] | None = None,
    record: dict[str, Sequence[str]] | None = None,
    order: Sequence[str] | None = None,
    tolerance: float = 1e-10,
    max_iterations: int = 30,
    acceleration: str = "anderson",
    consistent_outputs: bool = False,
    progress: Callable[[float, float], None] | None = None,
) -> np.ndarray:
    """Co-simulate a :class:`System` (or an .ssp file) and return the recorded result.

    See :meth:`CoSimulation.run` for the arguments and the result.
    """
    if not isinstance(system, System):
        system = read_ssp(system)
    with CoSimulation(system, start_values=start_values) as master:
        return master.run(
            stop_time,
            step_size,
            method,
            extrapolation,
            order=order,
            tolerance=tolerance,
            max_iterations=max_iterations,
            acceleration=acceleration,
            consistent_outputs=consistent_outputs,
            record=record,
            progress=progress,
        )
