"""The FMI 2.0 and FMI 3.0 sides of a unit instance: one class per version.

:class:`Fmi2Unit` and :class:`Fmi3Unit` wrap FMPy's ``FMU2Slave`` / ``FMU2Model`` and
``FMU3Slave`` / ``FMU3Model`` behind one set of methods, so that
:class:`~fmubeam.runtime.instance.UnitInstance` holds one of them and never asks which
version it drives. Each owns its FMPy instance, its scalars by name, the raw ctypes calls of
the hot path (get, set, step) and what differs between the versions: an FMI 3.0 array
variable is read and written whole, named element by element (``q.v[1]``), and before
initialisation the values this instance set are kept so that setting some elements keeps
the others.
"""

from __future__ import annotations

import ctypes
import functools
from collections.abc import Callable, Mapping, Sequence
from typing import ClassVar, NamedTuple

import numpy as np
from fmpy.fmi2 import FMU2Model, FMU2Slave
from fmpy.fmi3 import FMU3Model, FMU3Slave

from fmubeam.runtime import fmi3

# Raw FMI 2.0 prototypes of the calls made at every communication step (argument checks
# by ctypes only, no Python wrapper): component, value references, count, values.
FMI2_ARRAY_CALL = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p
)
FMI2_DO_STEP = ctypes.CFUNCTYPE(
    ctypes.c_int, ctypes.c_void_p, ctypes.c_double, ctypes.c_double, ctypes.c_int
)


class RawCalls(NamedTuple):
    """The unit's own ``DoStep``, ``GetReal`` and ``SetReal`` functions (FMI 2.0
    signatures), for a loop in C that calls them without Python in between."""

    do_step: object
    get_real: object
    set_real: object


class FmiUnit:
    """What both versions share: the raw calls' slots and whether the instance is past
    initialisation (``initialized``, kept by :class:`~fmubeam.runtime.instance.UnitInstance`)."""

    version: ClassVar[int]
    call_names: ClassVar[dict[str, str]]
    runs_in_c: ClassVar[bool]
    arrays: ClassVar[bool]  # array variables: one value reference for several values
    initialized: bool = False

    def unbind(self) -> None:
        """Drop the raw calls (the instance is freed)."""
        self.get_real = self.set_real = self.do_step = None


class Fmi2Unit(FmiUnit):
    """An FMI 2.0 instance: FMPy's ``FMU2Slave`` (Co-Simulation) or ``FMU2Model``."""

    version: ClassVar[int] = 2
    call_names: ClassVar[dict[str, str]] = {
        "get": "fmi2GetReal",
        "set": "fmi2SetReal",
        "step": "fmi2DoStep",
    }
    runs_in_c: ClassVar[bool] = True  # the C run loops make FMI 2.0 calls
    arrays: ClassVar[bool] = False

    def __init__(self, model_description, fmi_type: str, **fmpy_arguments) -> None:
        self.model_description = model_description
        self.variables: dict = {v.name: v for v in model_description.modelVariables}
        unit_class = FMU2Slave if fmi_type == "CoSimulation" else FMU2Model
        self.fmu: FMU2Slave | FMU2Model = unit_class(**fmpy_arguments)
        self.cosimulation = fmi_type == "CoSimulation"

    def instantiate(self, log, logging_on: bool) -> None:
        self.fmu.instantiate(callbacks=log.callbacks, loggingOn=logging_on)
        self.bind()

    def bind(self) -> None:
        """The raw calls of the hot path, from the unit's library."""
        library = self.fmu.dll
        self.get_real = FMI2_ARRAY_CALL((self.call_names["get"], library))
        self.set_real = FMI2_ARRAY_CALL((self.call_names["set"], library))
        self.do_step = (
            FMI2_DO_STEP((self.call_names["step"], library)) if self.cosimulation else None
        )

    def raw_calls(self) -> RawCalls:
        return RawCalls(self.do_step, self.get_real, self.set_real)

    # -- names and selections --------------------------------------------------------------
    def element(self, variable) -> tuple[int, int]:
        """(position of the scalar among its variable's values, number of those values)."""
        return 0, 1

    def variable_name(self, name: str) -> str:
        """The name of the variable that holds the scalar ``name``."""
        return name

    def direct(self, call, component: ctypes.c_void_p, references, count: int, values: int):
        """``call`` (the raw get or set) bound to the instance and the references."""
        return functools.partial(call, component, references, count)

    def stepper(self, component: ctypes.c_void_p) -> Callable[[float, float], int]:
        do_step = self.do_step
        return lambda time, step: do_step(component, time, step, 1)

    # -- values ----------------------------------------------------------------------------
    def set(self, values: Mapping[str, float | int | bool], variable) -> None:
        """Set variables by name (Real, Integer or Boolean)."""
        for name, value in values.items():
            scalar = variable(name)
            reference = [scalar.valueReference]
            if scalar.type in ("Integer", "Enumeration"):
                self.fmu.setInteger(reference, [int(value)])
            elif scalar.type == "Boolean":
                self.fmu.setBoolean(reference, [bool(value)])
            else:
                self.fmu.setReal(reference, [float(value)])

    def current_values(self, reference: int) -> np.ndarray:
        return np.array(self.fmu.getReal([reference]))

    def reset_written(self) -> None:
        """Back to before initialisation (no values to keep in FMI 2.0)."""
        self.initialized = False

    def note_written(self, selection, source: np.ndarray) -> None:
        """Record values written by a direct set (nothing to keep in FMI 2.0)."""

    def variable_values(self, values: Mapping[str, float], variable) -> dict[str, object]:
        """``values`` by name as FMPy sets them."""
        return dict(values)

    def grouped_inputs(self, table: np.ndarray, variable) -> np.ndarray:
        """An input table with one column per variable, as FMPy takes it."""
        return table

    def by_element(self, result: np.ndarray, names: Sequence[str], variable) -> np.ndarray:
        """FMPy's result, one column per scalar name."""
        return result

    # -- the experiment --------------------------------------------------------------------
    def start(self, set_values, start_time: float, tolerance, stop_time) -> None:
        """Set up the experiment, set the start values (``set_values()``) and initialise."""
        self.fmu.setupExperiment(tolerance=tolerance, startTime=start_time, stopTime=stop_time)
        set_values()
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()

    def save_state(self):
        return self.fmu.getFMUstate()

    def restore_state(self, state) -> None:
        self.fmu.setFMUstate(state)

    def free_state(self, state) -> None:
        self.fmu.freeFMUstate(state)


class Fmi3Unit(FmiUnit):
    """An FMI 3.0 instance: FMPy's ``FMU3Slave`` (Co-Simulation) or ``FMU3Model``; array
    variables read and written whole, named element by element."""

    version: ClassVar[int] = 3
    call_names: ClassVar[dict[str, str]] = {
        "get": "fmi3GetFloat64",
        "set": "fmi3SetFloat64",
        "step": "fmi3DoStep",
    }
    runs_in_c: ClassVar[bool] = False
    arrays: ClassVar[bool] = True

    def __init__(self, model_description, fmi_type: str, **fmpy_arguments) -> None:
        self.model_description = model_description
        self.variables = fmi3.scalar_table(model_description)
        unit_class = FMU3Slave if fmi_type == "CoSimulation" else FMU3Model
        self.fmu: FMU3Slave | FMU3Model = unit_class(**fmpy_arguments)  # type: ignore[assignment]
        self.cosimulation = fmi_type == "CoSimulation"
        self.step_results = [ctypes.c_bool(), ctypes.c_bool(), ctypes.c_bool(), ctypes.c_double()]
        self.reset_written()

    def instantiate(self, log, logging_on: bool) -> None:
        self.fmu.instantiate(loggingOn=logging_on, logMessage=log.receive_fmi3)
        self.bind()

    def bind(self) -> None:
        library = self.fmu.dll
        self.get_real = fmi3.ARRAY_CALL((self.call_names["get"], library))
        self.set_real = fmi3.ARRAY_CALL((self.call_names["set"], library))
        self.do_step = (
            fmi3.DO_STEP((self.call_names["step"], library)) if self.cosimulation else None
        )

    def raw_calls(self) -> RawCalls:
        raise TypeError("an FMI 3.0 unit has no FMI 2.0 calls for the C loop (runs_in_c)")

    def element(self, variable) -> tuple[int, int]:
        return variable.element, fmi3.variable_size(variable.variable)

    def variable_name(self, name: str) -> str:
        return self.variables[name].variable.name

    def direct(self, call, component: ctypes.c_void_p, references, count: int, values: int):
        return lambda address: call(component, references, count, address, values)

    def stepper(self, component: ctypes.c_void_p) -> Callable[[float, float], int]:
        do_step = self.do_step
        results = [ctypes.addressof(r) for r in self.step_results]  # kept by the instance
        return lambda time, step: do_step(component, time, step, True, *results)

    def set(self, values: Mapping[str, float | int | bool], variable) -> None:
        """Set by name: each variable once, the elements of an array not named kept."""
        arrays: dict[int, np.ndarray] = {}
        for name, value in values.items():
            scalar = variable(name)
            reference = scalar.valueReference
            if scalar.variable.shape:
                if reference not in arrays:
                    arrays[reference] = self.current_values(reference)
                arrays[reference][scalar.element] = float(value)
            elif scalar.type == "Integer":
                self.fmu.setInt32([reference], [int(value)])
            elif scalar.type == "Boolean":
                self.fmu.setBoolean([reference], [bool(value)])
            else:
                self.fmu.setFloat64([reference], [float(value)])
        for reference, array in arrays.items():
            self.fmu.setFloat64([reference], array.tolist())
            self.written[reference] = array

    def current_values(self, reference: int) -> np.ndarray:
        """Every value of the variable ``reference``: read from the unit once it is
        initialised, before that as this instance set them."""
        if not self.initialized and reference in self.written:
            return self.written[reference].copy()
        size = self.written[reference].size if reference in self.written else 1
        return np.array(self.fmu.getFloat64([reference], nValues=size))

    def reset_written(self) -> None:
        """The start values of every Float64 array variable, by value reference."""
        self.initialized = False
        self.written = {
            v.valueReference: fmi3.start_array(v)
            for v in self.model_description.modelVariables
            if v.shape and v.type == "Float64"
        }

    def note_written(self, selection, source: np.ndarray) -> None:
        if self.initialized:
            return
        start = 0
        for reference in selection.references:
            size = self.written[reference].size if reference in self.written else 1
            if reference in self.written:
                self.written[reference] = np.array(source[start : start + size])
            start += size

    def variable_values(self, values: Mapping[str, float], variable) -> dict[str, object]:
        """An array as one list of all its elements (the others at their start values)."""
        grouped: dict[str, object] = {}
        for name, value in values.items():
            scalar = variable(name)
            if not scalar.variable.shape:
                grouped[scalar.variable.name] = value
                continue
            array = grouped.setdefault(scalar.variable.name, fmi3.start_array(scalar.variable))
            array[scalar.element] = float(value)
        return {k: v.tolist() if isinstance(v, np.ndarray) else v for k, v in grouped.items()}

    def grouped_inputs(self, table: np.ndarray, variable) -> np.ndarray:
        """An array as an array column, its elements the table lacks at their start values."""
        groups: dict[str, list[str]] = {}
        for name in table.dtype.names[1:]:
            groups.setdefault(self.variable_name(name), []).append(name)
        shapes = {name: variable(names[0]).variable.shape for name, names in groups.items()}
        fields = [("time", float)] + [
            (name, float, shapes[name]) if shapes[name] else (name, float) for name in groups
        ]
        grouped = np.empty(table.size, dtype=fields)
        grouped["time"] = table["time"]
        for name, names in groups.items():
            if not shapes[name]:
                grouped[name] = table[names[0]]
                continue
            values = np.tile(fmi3.start_array(variable(names[0]).variable), (table.size, 1))
            for scalar in names:
                values[:, variable(scalar).element] = table[scalar]
            grouped[name] = values
        return grouped

    def by_element(self, result: np.ndarray, names: Sequence[str], variable) -> np.ndarray:
        columns = np.empty(result.size, dtype=[("time", float)] + [(n, float) for n in names])
        columns["time"] = result["time"]
        for name in names:
            scalar = variable(name)
            field = result[scalar.variable.name]
            columns[name] = field[:, scalar.element] if field.ndim == 2 else field
        return columns

    def start(self, set_values, start_time: float, tolerance, stop_time) -> None:
        set_values()
        self.fmu.enterInitializationMode(
            tolerance=tolerance, startTime=start_time, stopTime=stop_time
        )
        self.fmu.exitInitializationMode()

    def save_state(self):
        return self.fmu.getFMUState()

    def restore_state(self, state) -> None:
        self.fmu.setFMUState(state)

    def free_state(self, state) -> None:
        self.fmu.freeFMUState(state)


VERSIONS: dict[int, type[Fmi2Unit | Fmi3Unit]] = {2: Fmi2Unit, 3: Fmi3Unit}
