"""Stateful fuzzing of one unit through FMPy's low-level classes (run as a separate process).

    python fuzz_units.py UNIT_DIR CoSimulation|ModelExchange EXAMPLES

UNIT_DIR is an extracted unit. Hypothesis drives one instance through random legal and
illegal call sequences with random values (NaN, infinities, huge and tiny numbers) and
checks after every call:

- a call that fails returns fmi2Discard or fmi2Error and the unit logged a message saying
  why (never a crash: the parent process sees a segfault as a failed run);
- whatever a call returns with fmi2OK or fmi2Warning is finite;
- fmi2Reset followed by a legal sequence gives bit for bit what a fresh instance gives.

Exit code 0 when every example passed; Hypothesis prints the failing sequence otherwise.
"""

from __future__ import annotations

import ctypes
import math
import struct
import sys

import fmpy
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)
from hypothesis import HealthCheck, settings
from hypothesis import strategies as st
from hypothesis.stateful import RuleBasedStateMachine, initialize, precondition, rule

OK, WARNING, DISCARD, ERROR = 0, 1, 2, 3
SOLVER_INTEGERS = ("solver.method", "solver.substeps", "solver.max_steps")
REFERENCE_STEPS = 4
REFERENCE_STEP_SIZE = 0.05

# numbers a hostile or careless master might send
NASTY = (
    math.nan,
    math.inf,
    -math.inf,
    0.0,
    -0.0,
    5e-324,
    -5e-324,
    1e308,
    -1e308,
    1e30,
    -1.0,
)
values = st.one_of(
    st.sampled_from(NASTY),
    st.floats(-10.0, 10.0),
    st.floats(allow_nan=True, allow_infinity=True),
)
step_sizes = st.one_of(
    st.sampled_from((0.0, -0.1, math.nan, math.inf, -math.inf, 5e-324, 1e-9)),
    st.floats(1e-3, 0.5),
)
# value references: ("own", k) is the unit's k-th variable (modulo their number), ("any", r)
# any number at all
references = st.one_of(
    st.tuples(st.just("own"), st.integers(0, 1000)),
    st.tuples(st.just("own"), st.integers(0, 1000)),
    st.tuples(st.just("any"), st.integers(0, 2**32 - 1)),
)
integers = st.one_of(st.integers(-3, 4), st.sampled_from((2**31 - 1, -(2**31))))
byte_flips = st.tuples(st.integers(0, 10**6), st.integers(1, 255))  # (position, xor mask)
# 8-byte words written over a saved state: NaN, infinities, huge numbers, garbage integers
damage_words = st.one_of(
    st.sampled_from(NASTY).map(lambda v: struct.pack("d", v)),
    st.integers(-(2**63), 2**63 - 1).map(lambda v: struct.pack("q", v)),
)
# solver.max_steps stays small so a step that cannot succeed fails quickly
max_steps = st.sampled_from((-1, 0, 1, 5, 50, 500))


class Unit:
    """The extracted unit: its library loaded once, its variables by name."""

    def __init__(self, directory: str, fmi_type: str) -> None:
        self.directory = directory
        self.fmi_type = fmi_type
        self.description = fmpy.read_model_description(directory)
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.types = {v.name: v.type for v in self.description.modelVariables}
        self.real_names = [n for n, t in self.types.items() if t == "Real"]
        self.states = [v.name for v in self.description.modelVariables if v.derivative]
        self.state_count = len(self.description.derivatives)
        self.references = sorted(self.vr.values())
        self.settable = [
            v.name
            for v in self.description.modelVariables
            if v.type == "Real" and v.causality in ("parameter", "input")
        ]
        interface = (
            self.description.coSimulation
            if fmi_type == "CoSimulation"
            else self.description.modelExchange
        )
        unit_class = FMU2Slave if fmi_type == "CoSimulation" else FMU2Model
        self.fmu = unit_class(
            guid=self.description.guid,
            unzipDirectory=directory,
            modelIdentifier=interface.modelIdentifier,
            instanceName="fuzz",
        )
        self.messages: list[tuple[int, str]] = []

        def logger(environment, name, status, category, message) -> None:
            self.messages.append((status, message.decode()))

        self.callbacks = fmi2CallbackFunctions()
        self.callbacks.logger = fmi2CallbackLoggerTYPE(logger)
        self.callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
        self.callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
        self.fresh_run = self.legal_run(fresh=True)

    def instantiate(self) -> None:
        self.fmu.instantiate(callbacks=self.callbacks)

    def free(self) -> None:
        """fmi2FreeInstance, keeping the library loaded (FMPy's freeInstance unloads it)."""
        self.fmu.fmi2FreeInstance(self.fmu.component)
        self.fmu.component = None

    def value_reference(self, choice: tuple[str, int]) -> int:
        """A value reference drawn by the ``references`` strategy."""
        kind, number = choice
        return self.references[number % len(self.references)] if kind == "own" else number

    def vector(self, function) -> list[float]:
        """Call an ME function that fills an array of the unit's states, e.g. derivatives."""
        array = (ctypes.c_double * max(self.state_count, 1))()
        function(array, self.state_count)
        return list(array[: self.state_count])

    def observed(self) -> list[float]:
        names = [n for n in self.real_names if not n.startswith("der(")]
        return self.fmu.getReal([self.vr[n] for n in names])

    def legal_run(self, fresh: bool) -> list[list[float]]:
        """A short legal simulation from the start values; ``fresh``: in a new instance."""
        if fresh:
            self.instantiate()
        self.fmu.setupExperiment(startTime=0.0)
        self.fmu.enterInitializationMode()
        self.fmu.exitInitializationMode()
        rows = [self.observed()]
        if self.fmi_type == "CoSimulation":
            for k in range(REFERENCE_STEPS):
                self.fmu.doStep(k * REFERENCE_STEP_SIZE, REFERENCE_STEP_SIZE)
                rows.append(self.observed())
        else:
            self.fmu.enterContinuousTimeMode()
            self.fmu.setTime(REFERENCE_STEP_SIZE)
            rows.append(self.observed())
            rows.append(self.vector(self.fmu.getDerivatives))
        if fresh:
            self.free()
        return rows


UNIT: Unit
FAILED = object()  # what UnitMachine.call returns for a call that failed


class UnitMachine(RuleBasedStateMachine):
    """One instance of the unit under random calls."""

    @initialize()
    def start(self) -> None:
        UNIT.messages.clear()
        UNIT.instantiate()
        self.time = 0.0
        self.saved = []  # FMU states taken from this instance

    def teardown(self) -> None:
        for state in self.saved:
            try:
                UNIT.fmu.freeFMUState(state)
            except FMICallException:
                break  # the instance is in a phase that frees nothing: freeInstance does
        UNIT.free()

    # -- the checked call ------------------------------------------------------------
    def call(self, function, *arguments):
        """Call ``function``; a failure must be Discard/Error with a logged reason.

        Returns what the call returned, or FAILED."""
        logged = len(UNIT.messages)
        try:
            result = function(*arguments)
        except FMICallException as failure:
            assert failure.status in (DISCARD, ERROR), f"status {failure.status}"
            new = UNIT.messages[logged:]
            assert any(status == failure.status for status, _ in new), (
                f"{function.__name__} returned status {failure.status} without a message: {new}"
            )
            return FAILED
        return result

    @staticmethod
    def assert_finite(numbers, what: str) -> None:
        bad = [v for v in numbers if not math.isfinite(v)]
        assert not bad, f"{what} returned non-finite values {bad} with status OK"

    # -- life cycle ------------------------------------------------------------------
    @rule(start=st.one_of(st.just(0.0), values), tolerance=st.one_of(st.none(), values))
    def setup_experiment(self, start: float, tolerance: float | None) -> None:
        if self.call(UNIT.fmu.setupExperiment, tolerance, start) is not FAILED:
            self.time = start

    @rule()
    def start_legally(self) -> None:
        """Set-up and initialization in one go, so that many sequences reach stepping."""
        if self.call(UNIT.fmu.setupExperiment, None, 0.0) is not FAILED:
            self.time = 0.0
        self.call(UNIT.fmu.enterInitializationMode)
        self.call(UNIT.fmu.exitInitializationMode)

    @rule()
    def enter_initialization(self) -> None:
        self.call(UNIT.fmu.enterInitializationMode)

    @rule()
    def exit_initialization(self) -> None:
        self.call(UNIT.fmu.exitInitializationMode)

    @rule()
    def terminate(self) -> None:
        self.call(UNIT.fmu.terminate)

    @rule()
    def reset(self) -> None:
        if self.call(UNIT.fmu.reset) is not FAILED:
            self.time = 0.0

    @rule()
    def reset_then_legal_run_matches_a_fresh_instance(self) -> None:
        if self.call(UNIT.fmu.reset) is FAILED:
            return
        assert UNIT.legal_run(fresh=False) == UNIT.fresh_run
        UNIT.fmu.reset()
        self.time = 0.0

    @rule(on=st.booleans(), categories=st.lists(st.sampled_from(("logSolver", "logCalls", "x"))))
    def debug_logging(self, on: bool, categories: list[str]) -> None:
        self.call(UNIT.fmu.setDebugLogging, on, categories)

    # -- values ------------------------------------------------------------------------
    @rule(reference=references, value=values)
    def set_real(self, reference: tuple[str, int], value: float) -> None:
        self.call(UNIT.fmu.setReal, [UNIT.value_reference(reference)], [value])

    @rule(index=st.integers(0, 1000), value=values)
    def set_settable(self, index: int, value: float) -> None:
        if UNIT.settable:
            name = UNIT.settable[index % len(UNIT.settable)]
            self.call(UNIT.fmu.setReal, [UNIT.vr[name]], [value])

    @rule(name=st.sampled_from(SOLVER_INTEGERS), value=integers)
    def set_integer(self, name: str, value: int) -> None:
        if name == "solver.max_steps":
            value = max(min(value, 500), -1)
        self.call(UNIT.fmu.setInteger, [UNIT.vr[name]], [value])

    @rule(value=max_steps)
    def limit_steps(self, value: int) -> None:
        self.call(UNIT.fmu.setInteger, [UNIT.vr["solver.max_steps"]], [value])

    @rule(reference=references)
    def get_real(self, reference: tuple[str, int]) -> None:
        result = self.call(UNIT.fmu.getReal, [UNIT.value_reference(reference)])
        if result is not FAILED:
            self.assert_finite(result, "fmi2GetReal")

    @rule()
    def get_every_real(self) -> None:
        result = self.call(UNIT.fmu.getReal, [UNIT.vr[n] for n in UNIT.real_names])
        if result is not FAILED:
            self.assert_finite(result, "fmi2GetReal")

    @rule(reference=references)
    def other_types(self, reference: tuple[str, int]) -> None:
        reference = UNIT.value_reference(reference)
        self.call(UNIT.fmu.getInteger, [reference])
        self.call(UNIT.fmu.getBoolean, [reference])
        self.call(UNIT.fmu.setBoolean, [reference], [True])
        self.call(UNIT.fmu.getString, [reference])

    @rule(seed=values, known=references, unknown=references)
    def directional_derivative(self, seed: float, known, unknown) -> None:
        result = self.call(
            UNIT.fmu.getDirectionalDerivative,
            [UNIT.value_reference(unknown)],
            [UNIT.value_reference(known)],
            [seed],
        )
        if result is not FAILED:
            self.assert_finite(result, "fmi2GetDirectionalDerivative")

    # -- FMU state -----------------------------------------------------------------------
    @rule()
    def get_state(self) -> None:
        state = self.call(UNIT.fmu.getFMUState)
        if state is not FAILED:
            self.saved.append(state)

    @precondition(lambda self: self.saved)
    @rule(index=st.integers(0, 100))
    def set_state(self, index: int) -> None:
        self.call(UNIT.fmu.setFMUState, self.saved[index % len(self.saved)])

    @precondition(lambda self: self.saved)
    @rule(index=st.integers(0, 100), flips=st.lists(byte_flips, max_size=4))
    def serialize_damage_and_restore(self, index: int, flips) -> None:
        data = self.call(UNIT.fmu.serializeFMUState, self.saved[index % len(self.saved)])
        if data is FAILED:
            return
        damaged = bytearray(data)
        for position, mask in flips:
            damaged[position % len(damaged)] ^= mask
        self.restore(bytes(damaged))

    @precondition(lambda self: self.saved)
    @rule(index=st.integers(0, 100), position=st.integers(0, 10**6), word=damage_words)
    def serialize_overwrite_and_restore(self, index: int, position: int, word: bytes) -> None:
        data = self.call(UNIT.fmu.serializeFMUState, self.saved[index % len(self.saved)])
        if data is FAILED:
            return
        damaged = bytearray(data)
        offset = 8 * (position % (len(damaged) // 8))
        damaged[offset : offset + 8] = word
        self.restore(bytes(damaged))

    def restore(self, data: bytes) -> None:
        """Deserialize ``data`` and set it: if the unit takes it, it must be a sane state."""
        state = self.call(UNIT.fmu.deSerializeFMUstate, data)
        if state is FAILED:
            return
        self.saved.append(state)
        if self.call(UNIT.fmu.setFMUState, state) is not FAILED:
            values = self.call(UNIT.fmu.getReal, [UNIT.vr[n] for n in UNIT.real_names])
            if values is not FAILED:
                self.assert_finite(values, "fmi2GetReal after restoring a state")

    # -- Co-Simulation -------------------------------------------------------------------
    @precondition(lambda self: UNIT.fmi_type == "CoSimulation")
    @rule(h=step_sizes, on_time=st.booleans(), other=values)
    def do_step(self, h: float, on_time: bool, other: float) -> None:
        t0 = self.time if on_time else other
        if self.call(UNIT.fmu.doStep, t0, h) is not FAILED:
            self.time = t0 + h

    @precondition(lambda self: UNIT.fmi_type == "CoSimulation")
    @rule(kind=st.integers(-1, 6))
    def status(self, kind: int) -> None:
        for function in (UNIT.fmu.getRealStatus, UNIT.fmu.getBooleanStatus):
            result = self.call(function, kind)
            if isinstance(result, float):
                assert math.isfinite(result)
        self.call(UNIT.fmu.cancelStep)

    # -- Model Exchange ------------------------------------------------------------------
    @precondition(lambda self: UNIT.fmi_type == "ModelExchange")
    @rule()
    def event_and_continuous_modes(self) -> None:
        self.call(UNIT.fmu.enterEventMode)
        self.call(UNIT.fmu.newDiscreteStates)
        self.call(UNIT.fmu.enterContinuousTimeMode)

    @precondition(lambda self: UNIT.fmi_type == "ModelExchange")
    @rule(time=values)
    def set_time(self, time: float) -> None:
        self.call(UNIT.fmu.setTime, time)

    @precondition(lambda self: UNIT.fmi_type == "ModelExchange")
    @rule(value=values, index=st.integers(0, 100))
    def set_continuous_states(self, value: float, index: int) -> None:
        states = self.call(UNIT.vector, UNIT.fmu.getContinuousStates)
        if states is FAILED or UNIT.state_count == 0:
            return
        self.assert_finite(states, "fmi2GetContinuousStates")
        x = (ctypes.c_double * UNIT.state_count)(*states)
        x[index % UNIT.state_count] = value
        self.call(UNIT.fmu.setContinuousStates, x, UNIT.state_count)

    @precondition(lambda self: UNIT.fmi_type == "ModelExchange")
    @rule(count=st.sampled_from((None, 0, 1, 1000)))
    def derivatives(self, count: int | None) -> None:
        for function, what in (
            (UNIT.fmu.getDerivatives, "fmi2GetDerivatives"),
            (UNIT.fmu.getNominalsOfContinuousStates, "fmi2GetNominalsOfContinuousStates"),
        ):
            if count is None:
                result = self.call(UNIT.vector, function)
                if result is not FAILED:
                    self.assert_finite(result, what)
            else:  # a wrong array length: refused, never read or written beyond the array
                array = (ctypes.c_double * max(count, UNIT.state_count, 1))()
                if count != UNIT.state_count:
                    assert self.call(function, array, count) is FAILED
        self.call(UNIT.fmu.completedIntegratorStep)


def main() -> int:
    global UNIT
    directory, fmi_type, examples = sys.argv[1], sys.argv[2], int(sys.argv[3])
    UNIT = Unit(directory, fmi_type)
    UnitMachine.TestCase.settings = settings(
        max_examples=examples,
        stateful_step_count=40,
        deadline=None,
        suppress_health_check=list(HealthCheck),
        derandomize=True,
        database=None,
    )
    UnitMachine.TestCase().runTest()
    print(f"fuzzed {UNIT.description.modelName} ({fmi_type}): {examples} examples passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
