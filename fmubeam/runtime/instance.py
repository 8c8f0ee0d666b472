"""One instance of a unit: extraction, callbacks, the log, values by name, states, close.

    with UnitInstance("beam.fmu") as unit:          # CoSimulation (or "ModelExchange")
        unit.start(start_values={"spinup.Omega_s": 6.0})
        unit.step(0.0, 0.01)
        unit.get(["tip.v"])                         # numpy array, one value per name
        state = unit.save_state()
        ...
        unit.restore_state(state)

The class is a thin layer over FMPy's ``FMU2Slave`` / ``FMU2Model`` and, for an FMI 3.0
unit, ``FMU3Slave`` / ``FMU3Model`` (available as :attr:`UnitInstance.fmu` for anything it
does not wrap), through one version class, :class:`~fmubeam.runtime.versions.Fmi2Unit` or
:class:`~fmubeam.runtime.versions.Fmi3Unit` (:attr:`UnitInstance.version`), that holds
what differs between the versions: no method here asks which version it drives. What it
adds:

- the FMI callbacks, built once, whose logger sends every message of the unit to the
  ``logging`` logger ``fmubeam.unit.<instance name>`` (OK as DEBUG, Warning and Discard as
  WARNING, Error as ERROR, Fatal as CRITICAL) and keeps the last ones;
- :class:`UnitCallError` for a failed call: FMPy's ``FMICallException`` (``function``,
  ``status``) with ``reasons``, what the unit logged about the failure;
- values by name, with the value references and the ctypes arrays of the hot calls
  (``fmi2DoStep``, ``fmi2GetReal``, ``fmi2SetReal`` or their FMI 3.0 counterparts) prepared
  once (:class:`Selection`) and called directly, so a communication step costs about a
  microsecond above the unit's own work;
- a public fast-loop API for run loops and co-simulation masters: :meth:`~UnitInstance.
  references` (a :class:`Selection`), :meth:`~UnitInstance.reader`, :meth:`~UnitInstance.
  writer` and :meth:`~UnitInstance.stepper` for loops in Python, :attr:`~UnitInstance.
  runs_in_c` and :meth:`~UnitInstance.raw_calls` for loops in C;
- the same names for both FMI versions: the elements of an FMI 3.0 array variable are
  named ``q.v[1]``, ``hub.omega[3]``, as the FMI 2.0 unit names its scalars. Setting some
  elements of an array keeps the others: before initialisation at the values this instance
  set (the start values after a reset), after it at the unit's current values.
"""

from __future__ import annotations

import contextlib
import ctypes
import itertools
import logging
import os
import shutil
from collections import deque
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Literal, NamedTuple

import fmpy
import numpy as np
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from fmubeam.runtime.versions import VERSIONS, Fmi2Unit, Fmi3Unit, RawCalls

FmiType = Literal["CoSimulation", "ModelExchange"]
FMI_TYPES: tuple[str, ...] = ("CoSimulation", "ModelExchange")
STATUS_LABELS = ("OK", "Warning", "Discard", "Error", "Fatal", "Pending")
OK, WARNING, DISCARD, ERROR, FATAL, PENDING = range(6)
LOG_LEVELS = (
    logging.DEBUG,
    logging.WARNING,
    logging.WARNING,
    logging.ERROR,
    logging.CRITICAL,
    logging.INFO,
)
UNIT_LOGGER = "fmubeam.unit"


class UnitCallError(FMICallException):
    """A call into the unit failed.

    ``function`` and ``status`` (an FMI status, 0 OK … 4 Fatal) as in FMPy's
    ``FMICallException``; ``reasons`` lists what the unit logged about the failure
    (Discard, Error and Fatal messages), also appended to the message.
    """

    def __init__(self, function: str, status: int, reasons: Sequence[str] = ()) -> None:
        super().__init__(function, status)
        self.reasons = list(reasons)
        if self.reasons:
            self.args = (f"{self.args[0]} The unit says: {' | '.join(self.reasons)}",)


class UnitLoadError(RuntimeError):
    """A unit could not be extracted, read or instantiated (the message says why)."""


class LogRecord(NamedTuple):
    """One message of the unit: FMI status, category and text."""

    status: int
    category: str
    message: str

    @property
    def label(self) -> str:
        return STATUS_LABELS[self.status] if 0 <= self.status < len(STATUS_LABELS) else "?"


class UnitLog:
    """FMI callbacks whose logger sends the unit's messages to ``logging`` and keeps the
    last ``keep`` of them (None keeps all), so that a failed call can say why.

    FMPy's logger proxy (it formats the unit's printf-style message before Python sees it)
    forwards to one process-wide callback, the last one registered. So every unit gets the
    same callback, :func:`_dispatch`, and its own ``componentEnvironment``, a key that sends
    the message to the log of the unit that wrote it, however many units live at once.
    """

    def __init__(self, instance_name: str, keep: int | None = 50) -> None:
        self.logger = logging.getLogger(f"{UNIT_LOGGER}.{instance_name}")
        self.records: deque[LogRecord] = deque(maxlen=keep)
        self.key = next(_LOG_KEYS)
        _LOGS[self.key] = self
        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = _DISPATCH
        self.callbacks.allocateMemory = _ALLOCATE
        self.callbacks.freeMemory = _FREE
        self.callbacks.componentEnvironment = ctypes.c_void_p(self.key)
        # FMPy's proxy formats the unit's printf-style message before it reaches Python.
        from fmpy.logging import addLoggerProxy

        addLoggerProxy(ctypes.byref(self.callbacks))

    def receive(self, status: int, category: bytes | None, message: bytes | None) -> None:
        record = LogRecord(
            int(status),
            category.decode("utf-8", errors="replace") if category else "",
            message.decode("utf-8", errors="replace") if message else "",
        )
        self.records.append(record)
        level = LOG_LEVELS[record.status] if 0 <= record.status < len(LOG_LEVELS) else 40
        self.logger.log(level, "[%s] %s", record.label, record.message)

    def failures(self) -> list[str]:
        """The Discard, Error and Fatal messages kept, each once, oldest first."""
        return list(dict.fromkeys(r.message for r in self.records if r.status >= DISCARD))

    def receive_fmi3(self, environment, status: int, category, message) -> None:
        """The FMI 3.0 logger (a plain message, one callback per instance)."""
        self.receive(status, category, message)

    def clear(self) -> None:
        self.records.clear()

    def detach(self) -> None:
        """Stop routing messages here (the unit is freed)."""
        _LOGS.pop(self.key, None)


_LOG_KEYS = itertools.count(1)
_LOGS: dict[int, UnitLog] = {}  # the logs of the units not yet freed, by key


def _dispatch(environment, instance_name, status, category, message) -> None:
    """The one logger of every unit: to the log whose key is the component environment."""
    log = _LOGS.get(environment or 0)
    if log is not None:
        log.receive(status, category, message)
    else:  # a unit whose log is gone (or not ours): keep the message anyway
        name = instance_name.decode("utf-8", errors="replace") if instance_name else "?"
        text = message.decode("utf-8", errors="replace") if message else ""
        logging.getLogger(f"{UNIT_LOGGER}.{name}").warning("%s", text)


_DISPATCH = fmi2CallbackLoggerTYPE(_dispatch)
_ALLOCATE = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
_FREE = fmi2CallbackFreeMemoryTYPE(fmpy.free)


@dataclass(frozen=True)
class Selection:
    """Real variables picked by name, prepared for direct calls (:meth:`UnitInstance.
    get_into`, :meth:`UnitInstance.reader`).

    ``references`` go to the unit, which reads or writes ``count`` values for them (an FMI
    3.0 array's value reference stands for all its elements); ``positions`` is where each
    of ``names`` is among those values. A selection is ``complete`` when those values are
    exactly the names, in order (always so for an FMI 2.0 unit).
    """

    names: tuple[str, ...]
    references: ctypes.Array
    count: int
    positions: np.ndarray

    @property
    def complete(self) -> bool:
        return self.count == len(self.names) and bool(
            np.array_equal(self.positions, np.arange(self.count))
        )

    def __len__(self) -> int:
        return len(self.names)


class UnitInstance:
    """An extracted unit, its model description and one instance of it.

    ``fmu`` is a .fmu file (extracted into a temporary folder that :meth:`close` deletes) or
    an extracted folder (used in place and left alone). ``guid`` overrides the description's
    GUID (to test a unit's refusal); ``keep_log`` is how many messages the log keeps.
    """

    def __init__(
        self,
        fmu: str | os.PathLike,
        fmi_type: FmiType = "CoSimulation",
        *,
        instance_name: str = "fmubeam",
        validate: bool = True,
        guid: str | None = None,
        keep_log: int | None = 50,
        logging_on: bool = False,
    ) -> None:
        if fmi_type not in FMI_TYPES:
            raise ValueError(f"fmi_type must be one of {', '.join(FMI_TYPES)}, not {fmi_type!r}")
        self.path = Path(fmu)
        self.fmi_type: FmiType = fmi_type
        self.name = instance_name
        self._owns_directory = not (self.path / "modelDescription.xml").is_file()
        self._unit: Fmi2Unit | Fmi3Unit | None = None
        if not self.path.exists():
            raise FileNotFoundError(f"{self.path}: no such unit (a .fmu file or extracted folder)")
        if self._owns_directory:
            try:
                self.directory = Path(fmpy.extract(str(self.path)))
            except Exception as error:
                raise UnitLoadError(f"{self.path}: cannot extract the unit: {error}") from error
        else:
            self.directory = self.path
        try:
            self.model_description = fmpy.read_model_description(
                str(self.directory), validate=validate
            )
            interface = (
                self.model_description.coSimulation
                if fmi_type == "CoSimulation"
                else self.model_description.modelExchange
            )
            if interface is None:
                raise UnitLoadError(f"{self.path.name} does not support {fmi_type}")
            self.interface = interface
            self.fmi_version = 3 if self.model_description.fmiVersion.startswith("3") else 2
            self.log = UnitLog(instance_name, keep_log)
            unit = VERSIONS[self.fmi_version](
                self.model_description,
                fmi_type,
                guid=guid or self.model_description.guid,
                unzipDirectory=str(self.directory),
                modelIdentifier=interface.modelIdentifier,
                instanceName=instance_name,
            )
            self.variables = unit.variables
            try:
                unit.instantiate(self.log, logging_on)
            except Exception as error:
                reasons = self.log.failures()
                unit.fmu.freeLibrary()
                raise UnitLoadError(
                    f"{self.path.name}: failed to instantiate"
                    + (f": {' | '.join(reasons)}" if reasons else f" ({error})")
                ) from error
            self._unit = unit
        except BaseException:
            if hasattr(self, "log"):
                self.log.detach()
            self._remove_directory()
            raise
        self._fresh = True

    # -- facts ---------------------------------------------------------------------------
    @property
    def version(self) -> Fmi2Unit | Fmi3Unit:
        """The FMI 2.0 or 3.0 side of the instance (:mod:`fmubeam.runtime.versions`)."""
        if self._unit is None:
            raise RuntimeError(f"unit {self.name!r} is closed")
        return self._unit

    @property
    def fmu(self):
        """FMPy's instance (``FMU2Slave``, ``FMU3Slave``, ...: for calls not wrapped here)."""
        return self.version.fmu

    @property
    def component(self) -> int:
        return self.fmu.component

    @property
    def guid(self) -> str:
        return self.model_description.guid

    @property
    def variable_names(self) -> list[str]:
        return list(self.variables)

    def names_of(self, causality: str) -> list[str]:
        """Names of the variables of one causality (output, input, parameter, ...)."""
        return [name for name, v in self.variables.items() if v.causality == causality]

    @property
    def can_save_state(self) -> bool:
        return bool(self.interface.canGetAndSetFMUstate)

    def variable(self, name: str):
        try:
            return self.variables[name]
        except KeyError:
            raise KeyError(
                f"{self.path.name} has no variable {name!r}; variables are: "
                f"{', '.join(self.variables)}"
            ) from None

    def nominal(self, name: str) -> float:
        """The variable's nominal magnitude (1 when it declares none)."""
        value = self.variable(name).nominal
        return abs(float(value)) if value not in (None, "") else 1.0

    def references(self, names: Sequence[str]) -> Selection:
        """The :class:`Selection` of ``names`` (each must be Real)."""
        references: list[int] = []
        offsets: dict[int, int] = {}  # value reference -> first of its values
        positions = []
        count = 0
        for name in names:
            variable = self.variable(name)
            if variable.type != "Real":
                raise TypeError(f"{name!r} is a {variable.type} variable, not a Real")
            reference = variable.valueReference
            element, size = self.version.element(variable)
            if not self.version.arrays or reference not in offsets:
                offsets[reference] = count
                references.append(reference)
                count += size
            positions.append(offsets[reference] + element)
        array = (ctypes.c_uint * len(references))(*references)
        return Selection(tuple(names), array, count, np.array(positions, dtype=np.intp))

    def reader(self, selection: Selection) -> Callable[[int], int]:
        """``read(address)``: all ``selection.count`` values into memory at ``address``;
        returns the FMI status."""
        return self._direct(self.version.get_real, selection)

    def writer(self, selection: Selection) -> Callable[[int], int]:
        """``write(address)``: all ``selection.count`` values from memory at ``address``."""
        return self._direct(self.version.set_real, selection)

    def _direct(self, call, selection: Selection) -> Callable[[int], int]:
        """``call`` (the raw get or set) bound to the instance and the selection."""
        component = ctypes.c_void_p(self.component)
        references = ctypes.cast(selection.references, ctypes.c_void_p)
        return self.version.direct(
            call, component, references, len(selection.references), selection.count
        )

    def stepper(self) -> Callable[[float, float], int]:
        """``advance(time, step)``: one communication step; returns the FMI status."""
        if self.version.do_step is None:
            raise RuntimeError(f"unit {self.name!r} is a Model Exchange instance: it cannot step")
        return self.version.stepper(ctypes.c_void_p(self.component))

    @property
    def runs_in_c(self) -> bool:
        """Whether the C run loops can drive this unit (they make FMI 2.0 calls)."""
        return self.version.runs_in_c

    def raw_calls(self) -> RawCalls:
        """The unit's own DoStep, GetReal and SetReal (FMI 2.0 only, :attr:`runs_in_c`), for
        a loop in C; :meth:`reader`, :meth:`writer` and :meth:`stepper` serve Python loops."""
        return self.version.raw_calls()

    @property
    def is_fresh(self) -> bool:
        """True until the instance is started or driven (:meth:`mark_used`)."""
        return self._fresh

    def variable_name(self, name: str) -> str:
        """The name of the variable that holds ``name`` (an FMI 3.0 array's for an element)."""
        self.variable(name)
        return self.version.variable_name(name)

    def grouped_inputs(self, table: np.ndarray) -> np.ndarray:
        """An input table as FMPy takes it: an FMI 3.0 array as one array column, its
        elements the table lacks at their start values."""
        return self.version.grouped_inputs(table, self.variable)

    def by_element(self, result: np.ndarray, names: Sequence[str]) -> np.ndarray:
        """FMPy's result of this unit with one column per name (an FMI 3.0 array split)."""
        return self.version.by_element(result, names, self.variable)

    def complete_values(self, selection: Selection, values: np.ndarray) -> np.ndarray:
        """All ``selection.count`` values: ``values`` at the selected positions, the others
        as the unit holds them (before initialisation: as this instance last set them)."""
        if selection.complete:
            return np.asarray(values, dtype=float)
        full = np.empty(selection.count)
        start = 0
        for reference in selection.references:
            with self._reported():
                current = self.version.current_values(reference)
            full[start : start + current.size] = current
            start += current.size
        full[selection.positions] = values
        return full

    # -- calls ---------------------------------------------------------------------------
    @contextlib.contextmanager
    def _reported(self) -> Iterator[None]:
        """Turn FMPy's FMICallException into a UnitCallError with the unit's reasons."""
        try:
            yield
        except UnitCallError:
            raise
        except FMICallException as error:
            raise UnitCallError(error.function, error.status, self.log.failures()) from error

    def check(self, function: str, status: int) -> None:
        """Raise :class:`UnitCallError` if ``status`` is worse than Warning."""
        if status > WARNING:
            raise UnitCallError(function, status, self.log.failures())

    def set(self, values: Mapping[str, float | int | bool]) -> None:
        """Set variables by name (Real, Integer or Boolean; an FMI 3.0 array's elements not
        named keep their values)."""
        with self._reported():
            self.version.set(values, self.variable)

    @property
    def call_names(self) -> dict[str, str]:
        """The FMI functions behind ``get``, ``set`` and ``step`` (for messages)."""
        return dict(self.version.call_names)

    def variable_values(self, values: Mapping[str, float]) -> dict[str, object]:
        """``values`` by name as FMPy sets them: an FMI 3.0 array as one list of all its
        elements (the others at their start values)."""
        return self.version.variable_values(values, self.variable)

    def get(self, names: Sequence[str]) -> np.ndarray:
        """Values of Real variables by name, in order."""
        values = np.empty(len(names))
        if names:
            self.get_into(self.references(names), values)
        return values

    def get_into(self, selection: Selection, values: np.ndarray) -> None:
        """Read Real variables straight into ``values`` (float64, C-contiguous)."""
        target = values if selection.complete else np.empty(selection.count)
        status = self.reader(selection)(target.ctypes.data)
        if status > WARNING:
            self.check(self.version.call_names["get"], status)
        if not selection.complete:
            values[:] = target[selection.positions]

    def set_from(self, selection: Selection, values: np.ndarray) -> None:
        """Set Real variables straight from ``values`` (float64, C-contiguous)."""
        source = values if selection.complete else self.complete_values(selection, values)
        status = self.writer(selection)(source.ctypes.data)
        if status > WARNING:
            self.check(self.version.call_names["set"], status)
        self.version.note_written(selection, source)

    def start(
        self,
        start_time: float = 0.0,
        start_values: Mapping[str, float | int | bool] | None = None,
        *,
        tolerance: float | None = None,
        stop_time: float | None = None,
    ) -> None:
        """Set up an experiment and initialise: reset first if the instance was used.

        Start values (parameters, initial states, inputs, solver settings) are set before
        initialisation; ``tolerance`` is the experiment's relative tolerance (the unit's
        own default when None).
        """
        if not self._fresh:
            self.reset()
        self._fresh = False
        self.log.clear()
        with self._reported():
            self.version.start(
                lambda: self.version.set(dict(start_values or {}), self.variable),
                start_time,
                tolerance,
                stop_time,
            )
        self.version.initialized = True

    def step(self, time: float, step: float) -> None:
        """One Co-Simulation step from ``time`` (raises UnitCallError if it fails)."""
        status = self.stepper()(time, step)
        if status > WARNING:
            self.check(self.version.call_names["step"], status)

    def reset(self) -> None:
        """Back to the state right after instantiation."""
        with self._reported():
            self.fmu.reset()
        self._fresh = True
        self.version.reset_written()

    def reset_if_used(self) -> None:
        """:meth:`reset` unless the instance is fresh; then mark it used (for a caller, such
        as FMPy's ``simulate_fmu``, that drives the instance itself)."""
        if not self._fresh:
            self.reset()
        self.mark_used()

    def mark_used(self, initialized: bool = True) -> None:
        """Record that a caller drove the instance itself, so :meth:`start` resets first
        (``initialized``: the caller took it past initialisation)."""
        self._fresh = False
        self.version.initialized = initialized

    def terminate(self) -> None:
        with self._reported():
            self.fmu.terminate()

    def save_state(self):
        """A copy of the instance's whole state (free it with :meth:`free_state`)."""
        with self._reported():
            return self.version.save_state()

    def restore_state(self, state) -> None:
        with self._reported():
            self.version.restore_state(state)

    def free_state(self, state) -> None:
        with self._reported():
            self.version.free_state(state)

    # -- lifetime ------------------------------------------------------------------------
    def close(self) -> None:
        """Free the instance and delete the extracted files (an extracted folder stays)."""
        if self._unit is not None:
            unit, self._unit = self._unit, None
            unit.unbind()
            with contextlib.suppress(Exception):
                unit.fmu.freeInstance()
            self.log.detach()
        self._remove_directory()

    def _remove_directory(self) -> None:
        if self._owns_directory:
            shutil.rmtree(self.directory, ignore_errors=True)

    def __enter__(self) -> UnitInstance:
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.close()
