"""Simulate a unit: the run loop over one :class:`UnitInstance`, results as an array.

    from fmubeam.runtime import UnitRunner, simulate

    result = simulate("beam.fmu", stop_time=30.0, start_values={"spinup.Omega_s": 6.0})
    result["tip.v"]                       # structured numpy array, one field per variable

    with UnitRunner("beam.fmu") as runner:  # extract and load once, reset between runs
        for omega in (4.0, 6.0, 10.0):
            runs.append(runner.simulate(start_values={"spinup.Omega_s": omega}))

Co-Simulation runs step the unit in :func:`run_cosimulation`: communication points from
:func:`~fmubeam.runtime.timegrid.time_grid`, the input signals interpolated at those
points once before the run, and every step three direct calls on preallocated arrays
(set inputs, ``fmi2DoStep``, read outputs straight into the result), made by the C loop of
:mod:`fmubeam.runtime.stepper` in blocks of :data:`MONITOR_BLOCK` steps (or, without it,
by the same loop in Python). What is
recorded at a communication point is read right after the step that ends there, before the
inputs of the next step are set, as FMPy's own loop does. Model Exchange runs are
integrated by FMPy (its CVode) on the same instance.

Extracting, parsing and loading a unit costs about 16 ms; a reused instance costs well
under a millisecond per run.
"""

from __future__ import annotations

import ctypes
import numbers
import os
from collections.abc import Callable, Mapping, Sequence

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.util import auto_interval

from fmubeam.runtime.instance import FmiType, UnitCallError, UnitInstance
from fmubeam.runtime.stepper import FAILED_CALLS, function_address, stepper
from fmubeam.runtime.timegrid import time_grid

MONITOR_BLOCK = 64  # communication steps between calls of a run's monitor
MAX_OUTPUT_POINTS = 1000  # FMPy's rule for a default output interval from the experiment

Monitor = Callable[[np.ndarray, int, int], None]


class UnitStepError(UnitCallError):
    """A communication step failed: ``time`` is where the failing step began."""

    def __init__(self, error: UnitCallError, time: float) -> None:
        super().__init__(error.function, error.status, error.reasons)
        self.time = time


class UnitRunner(UnitInstance):
    """A unit instance kept for many runs (each :meth:`simulate` after the first resets it)."""

    def simulate(self, **options) -> np.ndarray:
        """:func:`simulate` on this instance."""
        return simulate(self, **options)


def input_matrix(table: np.ndarray, times: np.ndarray, names: Sequence[str]) -> np.ndarray:
    """Input values at ``times``, (len(times), len(names)), from FMPy's input table format.

    Linear between the table's rows, held beyond its ends; where a time repeats (a step in
    the signal) the later row holds from that time on.
    """
    if table.dtype.names is None or table.dtype.names[0] != "time":
        raise ValueError("an input table is a structured array whose first field is 'time'")
    missing = [name for name in names if name not in table.dtype.names]
    if missing:
        raise KeyError(f"the input table has no column {', '.join(missing)}")
    t = np.asarray(table["time"], dtype=float)
    if t.size == 0 or np.any(np.diff(t) < 0):
        raise ValueError("the times of an input table must not decrease")
    after = np.clip(np.searchsorted(t, times, side="right") - 1, 0, t.size - 1)
    following = np.minimum(after + 1, t.size - 1)
    span = t[following] - t[after]
    weight = np.where(span > 0, (times - t[after]) / np.where(span > 0, span, 1.0), 0.0)
    weight = np.clip(weight, 0.0, 1.0)
    values = np.empty((times.size, len(names)))
    for j, name in enumerate(names):
        column = np.asarray(table[name], dtype=float)
        values[:, j] = column[after] + weight * (column[following] - column[after])
    if not np.all(np.isfinite(values)):
        raise ValueError("the input table has values that are not finite")
    return values


def run_cosimulation(
    unit: UnitInstance,
    times: np.ndarray,
    outputs: Sequence[str],
    *,
    start_values: Mapping[str, float] | None = None,
    inputs: np.ndarray | None = None,
    tolerance: float | None = None,
    monitor: Monitor | None = None,
) -> np.ndarray:
    """Initialise ``unit`` and step it over ``times``: the outputs, (len(times), len(outputs)).

    ``inputs`` is an input table (FMPy's format). ``monitor(history, first, end)`` is
    called with the rows ``first:end`` recorded since its last call, every
    :data:`MONITOR_BLOCK` steps, before a failing step is reported and at the end; it may
    raise to stop the run. A failing step raises :class:`UnitStepError`.
    """
    times = np.ascontiguousarray(times, dtype=float)
    input_names = [] if inputs is None else [n for n in inputs.dtype.names[1:]]
    signal = input_matrix(inputs, times, input_names) if input_names else None
    input_selection = unit.references(input_names)
    output_selection = unit.references(list(outputs))
    values = dict(start_values or {})
    if signal is not None:
        values.update(zip(input_names, signal[0].tolist(), strict=True))
    unit.start(float(times[0]), values, tolerance=tolerance)
    # An FMI 3.0 unit reads and writes whole arrays: the values recorded are those of the
    # variables that hold the outputs, the inputs are completed with the values they have.
    recorded = np.empty((times.size, output_selection.count))
    history = recorded if output_selection.complete else np.empty((times.size, len(outputs)))
    if signal is not None and not input_selection.complete:
        held = unit.complete_values(input_selection, signal[0])
        signal = np.repeat(held[None, :], times.size, axis=0)
        signal[:, input_selection.positions] = input_matrix(inputs, times, input_names)

    # everything a step needs, converted once: the calls below do no Python-side work
    read, write, advance = unit.reader(output_selection), None, unit.stepper()
    if input_names:
        write = unit.writer(input_selection)
    calls = unit.call_names
    row_bytes, address = recorded.strides[0], recorded.ctypes.data
    signal_address = 0 if signal is None else signal.ctypes.data
    signal_row = 0 if signal is None else signal.strides[0]
    points = times.tolist()
    checked = 0

    def report(end: int) -> None:
        nonlocal checked
        if history is not recorded and end > checked:
            history[checked:end] = recorded[checked:end, output_selection.positions]
        if monitor is not None and end > checked:
            monitor(history, checked, end)
        checked = end

    status = read(address)
    if status > 1:
        unit.check(calls["get"], status)
    kernel = stepper() if unit.runs_in_c else None
    if kernel is not None:
        failed_step, failed_call = ctypes.c_long(), ctypes.c_int()
        functions = [function_address(f) for f in unit.raw_calls()]
        component = ctypes.c_void_p(unit.component)
        outputs_at = ctypes.cast(output_selection.references, ctypes.c_void_p)
        inputs_at = ctypes.cast(input_selection.references, ctypes.c_void_p)
        first = 1
        while first < times.size:
            end = min(first + MONITOR_BLOCK, times.size)
            status = kernel.fmubeam_run_steps(
                component, *functions, times.ctypes.data, first, end, inputs_at,
                len(input_names), signal_address, outputs_at, len(outputs), address,
                ctypes.byref(failed_step), ctypes.byref(failed_call),
            )  # fmt: skip
            if status > 1:
                k, function = failed_step.value, FAILED_CALLS[failed_call.value]
                report(k)
                try:
                    unit.check(function, status)
                except UnitCallError as error:
                    if function != "fmi2DoStep":
                        raise
                    raise UnitStepError(error, points[k - 1]) from None
            report(end)
            first = end
        return history
    for k in range(1, len(points)):
        if write is not None:
            status = write(signal_address + (k - 1) * signal_row)
            if status > 1:
                unit.check(calls["set"], status)
        status = advance(points[k - 1], points[k] - points[k - 1])
        if status > 1:
            report(k)
            try:
                unit.check(calls["step"], status)
            except UnitCallError as error:
                raise UnitStepError(error, points[k - 1]) from None
        status = read(address + k * row_bytes)
        if status > 1:
            unit.check(calls["get"], status)
        if k - checked >= MONITOR_BLOCK:
            report(k + 1)
    report(times.size)
    return history


def _check_start_values(unit: UnitInstance, start_values: Mapping[str, float]) -> None:
    for name, value in start_values.items():
        unit.variable(name)  # KeyError naming the variables
        if isinstance(value, bool) or not isinstance(value, numbers.Real):
            raise TypeError(f"start value of {name!r} must be a number, got {value!r}")
        if not np.isfinite(value):
            raise ValueError(f"start value of {name!r} must be finite, got {value!r}")


def _experiment(
    unit: UnitInstance,
    start_time: float | None,
    stop_time: float | None,
    output_interval: float | None,
    relative_tolerance: float | None,
) -> tuple[float, float, float | None, float | None]:
    """Start, stop, output interval and tolerance, defaults from the default experiment."""
    for what, value in (("start_time", start_time), ("stop_time", stop_time)):
        if value is not None and not (isinstance(value, numbers.Real) and np.isfinite(value)):
            raise ValueError(f"{what} must be a finite number, got {value!r}")
    experiment = unit.model_description.defaultExperiment
    if start_time is None:
        start_time = experiment.startTime if experiment and experiment.startTime else 0.0
    start_time = float(start_time)
    if stop_time is None:
        stop_time = experiment.stopTime if experiment and experiment.stopTime else None
        stop_time = start_time + 1.0 if stop_time is None else float(stop_time)
    stop_time = float(stop_time)
    if not stop_time > start_time:
        raise ValueError(f"stop_time ({stop_time}) must be later than start_time ({start_time})")
    if output_interval is not None and not (
        isinstance(output_interval, numbers.Real) and 0 < output_interval <= stop_time - start_time
    ):
        raise ValueError(
            "output_interval must be a number > 0 and <= stop_time - start_time "
            f"({stop_time - start_time}), got {output_interval!r}"
        )
    if relative_tolerance is None and experiment is not None and experiment.tolerance:
        relative_tolerance = float(experiment.tolerance)
    return start_time, stop_time, output_interval, relative_tolerance


def _default_interval(unit: UnitInstance, start_time: float, stop_time: float) -> float:
    """FMPy's Co-Simulation default: the experiment's step size, doubled while there would
    be more than 1000 points; else a round interval giving 500 to 1000 points."""
    experiment = unit.model_description.defaultExperiment
    if experiment is not None and experiment.stepSize:
        interval = float(experiment.stepSize)
        while (stop_time - start_time) / interval > MAX_OUTPUT_POINTS:
            interval *= 2
        return interval
    return float(auto_interval(stop_time - start_time))


def simulate(
    fmu: str | os.PathLike | UnitInstance,
    start_values: Mapping[str, float] | None = None,
    stop_time: float | None = None,
    output_interval: float | None = None,
    input: np.ndarray | None = None,
    fmi_type: FmiType = "CoSimulation",
    output: Sequence[str] | None = None,
    *,
    start_time: float | None = None,
    relative_tolerance: float | None = None,
) -> np.ndarray:
    """Simulate a unit (a path, or a :class:`UnitInstance` to reuse) and return the result.

    The result is a structured array: ``result["time"]``, ``result["<output>"]`` (default:
    every output of the unit). ``start_values`` may set states, inputs and parameters
    (solver.* included); ``input`` is an input table (FMPy's format, ``time`` first). With
    an instance, ``fmi_type`` is the instance's. Arguments the unit cannot use raise
    ValueError, KeyError or TypeError before it is called; a call the unit refuses raises
    :class:`UnitCallError` with the unit's reason, and the instance stays usable.
    """
    if not isinstance(fmu, UnitInstance):
        with UnitInstance(fmu, fmi_type) as unit:
            return simulate(
                unit,
                start_values,
                stop_time,
                output_interval,
                input,
                output=output,
                start_time=start_time,
                relative_tolerance=relative_tolerance,
            )
    unit = fmu
    start_values = dict(start_values or {})
    _check_start_values(unit, start_values)
    if isinstance(output, str):
        raise KeyError(f"output must be a list of variable names, not the string {output!r}")
    names = list(output) if output is not None else unit.names_of("output")
    unknown = [name for name in names if name not in unit.variables]
    if unknown:
        raise KeyError(
            f"output must list variables of {unit.path.name}; unknown: {', '.join(unknown)}"
        )
    start, stop, interval, tolerance = _experiment(
        unit, start_time, stop_time, output_interval, relative_tolerance
    )
    if unit.fmi_type == "ModelExchange":
        return _simulate_model_exchange(
            unit, start_values, start, stop, interval, input, names, tolerance
        )
    interval = interval or _default_interval(unit, start, stop)
    times = time_grid(start, stop, interval)
    history = run_cosimulation(
        unit, times, names, start_values=start_values, inputs=input, tolerance=tolerance
    )
    result = np.empty(times.size, dtype=[("time", float)] + [(name, float) for name in names])
    result["time"] = times
    for j, name in enumerate(names):
        result[name] = history[:, j]
    return result


def _simulate_model_exchange(
    unit: UnitInstance,
    start_values: dict[str, float],
    start: float,
    stop: float,
    interval: float | None,
    input: np.ndarray | None,
    names: list[str],
    tolerance: float | None,
) -> np.ndarray:
    """FMPy integrates the instance (its CVode), after a reset if it was used. FMPy names an
    FMI 3.0 array as a whole: the names, start values and inputs are given to it so, and
    its result is returned element by element."""
    unit.reset_if_used()
    unit.log.clear()
    variables = list(dict.fromkeys(unit.variable_name(name) for name in names))
    try:
        result = fmpy.simulate_fmu(
            str(unit.directory),
            validate=False,
            start_time=start,
            stop_time=stop,
            output_interval=interval,
            relative_tolerance=tolerance,
            fmi_type="ModelExchange",
            start_values=unit.variable_values(start_values),
            input=None if input is None else unit.grouped_inputs(input),
            output=variables,
            model_description=unit.model_description,
            fmu_instance=unit.fmu,
        )
    except UnitCallError:
        raise
    except FMICallException as error:
        raise UnitCallError(error.function, error.status, unit.log.failures()) from error
    return unit.by_element(np.asarray(result), names)
