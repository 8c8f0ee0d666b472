"""FMI 3.0 units called as the standard's state machine allows, and as it does not: the
whole table (every function in every phase an instance can be in), the early-return and
event-mode rules of Co-Simulation the unit declares, and Model Exchange driven by FMPy's
own solver against the closed form (docs/robustness.md, G8-G10)."""

from __future__ import annotations

import ctypes
import math
from collections.abc import Callable
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi1 import FMICallException

from fmubeam.fmu import build_fmu
from tests.test_fmi3 import ERROR, Harness, _double, _logged
from tests.test_fmu_units import oscillator_model

CS_PHASES = ("instantiated", "initialization", "step", "terminated", "error")
ME_PHASES = ("me instantiated", "me initialization", "me event", "me continuous",
             "me terminated", "me error")  # fmt: skip
EVERY = frozenset((*CS_PHASES, *ME_PHASES))

# Where the FMI 3.0 state machine allows each function (Co-Simulation without event mode,
# which the unit does not offer, so Step Mode follows Initialization Mode; Model
# Exchange). "error": an instance after a call that returned fmi3Error; it answers
# inquiries (getters, model values, output derivatives), FMU-state functions, logging,
# reset and free, as FMI 2.0's error state does, and refuses the rest.
COMMON = {
    "fmi3SetDebugLogging": EVERY,
    "fmi3Reset": EVERY,
    "fmi3GetFMUState": EVERY,
    "fmi3EnterInitializationMode": {"instantiated", "me instantiated"},
    "fmi3ExitInitializationMode": {"initialization", "me initialization"},
    "fmi3Terminate": {"step", "me event", "me continuous"},
    "fmi3GetFloat64": {"initialization", "step", "terminated", "error", "me initialization",
                       "me event", "me continuous", "me terminated", "me error"},
    "fmi3GetInt32": {"initialization", "step", "terminated", "error", "me initialization",
                     "me event", "me continuous", "me terminated", "me error"},
    # a continuous-time input may change in Continuous-Time Mode, an Int32 only at events
    "fmi3SetFloat64": {"instantiated", "initialization", "step", "me instantiated",
                       "me initialization", "me event", "me continuous"},
    "fmi3SetInt32": {"instantiated", "initialization", "step", "me instantiated",
                     "me initialization", "me event"},
    "fmi3GetDirectionalDerivative": {"initialization", "step", "terminated", "error",
                                     "me initialization", "me event", "me continuous",
                                     "me terminated", "me error"},
    # no structural parameters: refused as "not provided" where the sequence allows it
    "fmi3EnterConfigurationMode": {"instantiated", "step", "me instantiated", "me event"},
    "fmi3ExitConfigurationMode": set(),  # the unit is never in Configuration Mode
}  # fmt: skip
CO_SIMULATION = {
    "fmi3EnterEventMode": set(),  # Step Mode enters Event Mode only with eventModeUsed
    "fmi3EnterStepMode": set(),  # from Event Mode only, which needs eventModeUsed
    "fmi3DoStep": {"step"},
    "fmi3GetOutputDerivatives": {"step", "terminated", "error"},
}
MODEL_EXCHANGE = {
    "fmi3EnterEventMode": {"me continuous"},
    "fmi3UpdateDiscreteStates": {"me event"},
    "fmi3EnterContinuousTimeMode": {"me event"},
    "fmi3CompletedIntegratorStep": {"me continuous"},
    "fmi3SetTime": {"me event", "me continuous"},
    "fmi3SetContinuousStates": {"me continuous"},
    "fmi3GetContinuousStateDerivatives": {"me initialization", "me event", "me continuous",
                                          "me terminated", "me error"},
    "fmi3GetContinuousStates": {"me initialization", "me event", "me continuous",
                                "me terminated", "me error"},
    # the nominals are constants of the unit: answered from instantiation on, as the
    # FMI 2.0 table allows fmi2GetNominalsOfContinuousStates in its instantiated state
    "fmi3GetNominalsOfContinuousStates": {"me instantiated", "me initialization", "me event",
                                          "me continuous", "me terminated", "me error"},
    "fmi3GetEventIndicators": {"me initialization", "me event", "me continuous",
                               "me terminated", "me error"},
    "fmi3GetNumberOfContinuousStates": set(ME_PHASES),
}  # fmt: skip

Call = Callable[[Harness, object], object]
CALLS: dict[str, Call] = {
    "fmi3SetDebugLogging": lambda h, f: f.setDebugLogging(False, []),
    "fmi3Reset": lambda h, f: f.reset(),
    "fmi3GetFMUState": lambda h, f: f.getFMUState(),
    "fmi3EnterInitializationMode": lambda h, f: f.enterInitializationMode(startTime=0.0),
    "fmi3ExitInitializationMode": lambda h, f: f.exitInitializationMode(),
    "fmi3Terminate": lambda h, f: f.terminate(),
    "fmi3GetFloat64": lambda h, f: f.getFloat64([h.vr["mass.x"]]),
    "fmi3GetInt32": lambda h, f: f.getInt32([h.vr["solver.method"]]),
    "fmi3SetFloat64": lambda h, f: f.setFloat64([h.vr["force"]], [0.5]),
    "fmi3SetInt32": lambda h, f: f.setInt32([h.vr["solver.substeps"]], [1]),
    "fmi3GetDirectionalDerivative": lambda h, f: f.getDirectionalDerivative(
        [h.vr["energy"]], [h.vr["mass.x"]], [1.0]
    ),
    "fmi3EnterConfigurationMode": lambda h, f: f.enterConfigurationMode(),
    "fmi3ExitConfigurationMode": lambda h, f: f.exitConfigurationMode(),
    "fmi3EnterEventMode": lambda h, f: f.enterEventMode(),
    "fmi3EnterStepMode": lambda h, f: f.enterStepMode(),
    "fmi3DoStep": lambda h, f: f.doStep(0.0, 0.05),
    "fmi3GetOutputDerivatives": lambda h, f: f.getOutputDerivatives([h.vr["energy"]], [1]),
    "fmi3UpdateDiscreteStates": lambda h, f: f.updateDiscreteStates(),
    "fmi3EnterContinuousTimeMode": lambda h, f: f.enterContinuousTimeMode(),
    "fmi3CompletedIntegratorStep": lambda h, f: f.completedIntegratorStep(),
    "fmi3SetTime": lambda h, f: f.setTime(0.0),
    "fmi3SetContinuousStates": lambda h, f: f.setContinuousStates(
        (ctypes.c_double * 2)(1.0, 0.0), 2
    ),
    "fmi3GetContinuousStateDerivatives": lambda h, f: f.getContinuousStateDerivatives(
        _double(2), 2
    ),
    "fmi3GetContinuousStates": lambda h, f: f.getContinuousStates(_double(2), 2),
    "fmi3GetNominalsOfContinuousStates": lambda h, f: f.getNominalsOfContinuousStates(
        _double(2), 2
    ),
    "fmi3GetEventIndicators": lambda h, f: f.getEventIndicators(_double(1), 0),
    "fmi3GetNumberOfContinuousStates": lambda h, f: f.getNumberOfContinuousStates(),
}

CELLS = [
    (function, phase, phase in allowed)
    for table, phases in ((COMMON, EVERY), (CO_SIMULATION, CS_PHASES), (MODEL_EXCHANGE, ME_PHASES))
    for function, allowed in table.items()
    for phase in sorted(phases)
]


@pytest.fixture(scope="module")
def derivative_oscillator3(fmu_cache_dir: Path) -> Path:
    """The oscillator as an FMI 3.0 unit with derivative code (so directional derivatives
    answer where the sequence allows them)."""
    return build_fmu(oscillator_model(), cache_dir=fmu_cache_dir, fmi_version=3, derivatives=True)


@pytest.fixture(scope="module")
def harness(derivative_oscillator3: Path) -> Harness:
    return Harness(derivative_oscillator3)


def in_phase(harness: Harness, phase: str):
    """A new instance in ``phase`` ("error" and "me error": after a refused call)."""
    if phase.endswith("error"):
        unit, fmu = harness.instance(phase.replace("error", "instantiated").strip())
        with pytest.raises(FMICallException):
            fmu.exitInitializationMode()  # not allowed before initialization: the error phase
        return unit, fmu
    return harness.instance(phase)


def test_the_table_covers_every_function_of_both_interfaces_in_every_phase() -> None:
    assert set(CALLS) == {*COMMON, *CO_SIMULATION, *MODEL_EXCHANGE}
    assert len(CELLS) == len(COMMON) * 11 + len(CO_SIMULATION) * 5 + len(MODEL_EXCHANGE) * 6


@pytest.mark.slow  # 229 instances, 10 to 30 s
@pytest.mark.parametrize(("function", "phase", "allowed"), CELLS,
                         ids=[f"{f}-{p.replace(' ', '_')}" for f, p, _ in CELLS])  # fmt: skip
def test_every_function_in_every_phase(
    harness: Harness, function: str, phase: str, allowed: bool
) -> None:
    unit, fmu = in_phase(harness, phase)
    before = len(unit.log.records)
    status = 0
    try:
        CALLS[function](harness, fmu)
    except FMICallException as failure:
        status = failure.status
    messages = _logged(list(unit.log.records)[before:])
    illegal = [m for m in messages if f"{function}: illegal call sequence" in m]
    if allowed:
        assert not illegal, messages
    else:
        assert status == ERROR and illegal, (status, messages)
        assert "not allowed in phase '" in illegal[0]
    unit.close()


def test_co_simulation_never_returns_early_and_has_no_event_mode(
    derivative_oscillator3: Path,
) -> None:
    """The unit declares no event mode and no early return: with earlyReturnAllowed a step
    still ends at t + h, without an event or a request to terminate; the oscillator
    x'' = -4 x from x = 1 is cos(2 t) there."""
    directory = fmpy.extract(str(derivative_oscillator3))
    description = fmpy.read_model_description(directory)
    cs = description.coSimulation
    assert cs.hasEventMode is False and cs.canReturnEarlyAfterIntermediateUpdate is False
    fmu = fmpy.fmi3.FMU3Slave(
        guid=description.guid, unzipDirectory=directory, modelIdentifier=cs.modelIdentifier
    )
    fmu.instantiate(earlyReturnAllowed=True)
    fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    vr = {v.name: v.valueReference for v in description.modelVariables}
    time, h = 0.0, 0.05
    for _ in range(20):
        event, terminate, early, last = fmu.doStep(time, h)
        assert (event, terminate, early) == (False, False, False) and last == time + h
        time += h
    # Radau IIA at the unit's default tolerance: far below the step's scale
    assert fmu.getFloat64([vr["mass.x"]])[0] == pytest.approx(math.cos(2 * time), abs=1e-5)
    fmu.terminate()
    fmu.freeInstance()


def test_model_exchange_with_fmpy_solver_follows_the_closed_form(
    derivative_oscillator3: Path,
) -> None:
    """FMPy's CVode integrates the FMI 3.0 unit's derivatives: x = cos(2 t) and the energy
    2 (k x² / 2 with k = 4 at x = 1) conserved, to CVode's tolerance."""
    result = fmpy.simulate_fmu(
        str(derivative_oscillator3),
        fmi_type="ModelExchange",
        solver="CVode",
        relative_tolerance=1e-8,
        stop_time=5.0,
        output_interval=0.01,
        output=["mass.x", "energy"],
    )
    time = result["time"]
    assert time[-1] == pytest.approx(5.0)
    np.testing.assert_allclose(result["mass.x"], np.cos(2 * time), atol=1e-5)
    np.testing.assert_allclose(result["energy"], 2.0, rtol=1e-5)


# -- the bad-input rows of the FMI 2.0 unit (docs/robustness.md, section 4), for FMI 3.0 --

NAN, INF, DISCARD = math.nan, math.inf, 2
BAD_CALL_ROWS = [
    ("F3 unknown vr", lambda h, f: f.setInt32([999], [1]), "unknown value reference"),
    ("F3 huge vr", lambda h, f: f.getFloat64([2**32 - 1]), "unknown value reference 4294967295"),
    ("F4 infinite input", lambda h, f: f.setFloat64([h.vr["force"]], [-INF]), "not finite"),
    ("F4 NaN solver.atol", lambda h, f: f.setFloat64([h.vr["solver.atol"]], [NAN]), "not finite"),
    ("F7 solver.step < 0", lambda h, f: f.setFloat64([h.vr["solver.step"]], [-1.0]),
     "solver.step"),
    ("F7 solver.max_steps 0", lambda h, f: f.setInt32([h.vr["solver.max_steps"]], [0]),
     "solver.max_steps"),
    ("F8 h = NaN", lambda h, f: f.doStep(0.0, NAN), "must be > 0"),
    ("F8 h = inf", lambda h, f: f.doStep(0.0, INF), "must be > 0"),
    ("F11 t = NaN", lambda h, f: f.doStep(NAN, 0.1), "differs from the unit's time"),
    ("F11 t in the past", lambda h, f: f.doStep(-0.1, 0.1), "differs from the unit's time"),
    ("F13 known that is no known", lambda h, f: f.getDirectionalDerivative(
        [h.vr["energy"]], [h.vr["x_plus_force"]], [1.0]), "is not a known"),
    ("F13 NaN seed", lambda h, f: f.getDirectionalDerivative(
        [h.vr["energy"]], [h.vr["mass.x"]], [NAN]), "not finite"),
    ("F14 derivative overflow", lambda h, f: f.getDirectionalDerivative(
        [h.vr["energy"]], [h.vr["mass.x"]], [1e308]), "is not finite"),
    ("F20 state too short", lambda h, f: f.deserializeFMUState(b"\0" * 16), "bytes given"),
    ("F21 damaged state", lambda h, f: f.deserializeFMUState(_damaged(f)), "damaged"),
]  # fmt: skip


def _damaged(fmu) -> bytes:
    """A serialized state of this unit with its time made NaN (the first double after the
    header: the header's magic, version, size and GUID are kept, so only the content check
    can refuse it)."""
    state = fmu.getFMUState()
    data = bytearray(fmu.serializeFMUState(state))
    fmu.freeFMUState(state)
    clean = bytes(data)
    for offset in range(88, len(data) - 8, 8):  # the first double that is the time, 0.0
        if data[offset : offset + 8] == bytes(8):
            data[offset : offset + 8] = np.float64(np.nan).tobytes()
            break
    assert bytes(data) != clean
    return bytes(data)


@pytest.mark.parametrize(
    ("case", "call", "words"), BAD_CALL_ROWS, ids=[r[0] for r in BAD_CALL_ROWS]
)
def test_the_fmi2_bad_input_rows_hold_for_fmi3(harness: Harness, case: str, call, words) -> None:
    unit, fmu = harness.instance("step")
    with pytest.raises(FMICallException) as caught:
        call(harness, fmu)
    assert caught.value.status == (DISCARD if "overflow" in case else ERROR)
    assert any(words in m for _, _, m in unit.log.records), list(unit.log.records)
    unit.close()


def test_the_fmi2_model_exchange_rows_hold_for_fmi3(harness: Harness) -> None:
    """F12: NaN time, non-finite states and a wrong number of states are refused."""
    for call, words in (
        (lambda f: f.setTime(NAN), "not finite"),
        (lambda f: f.setContinuousStates((ctypes.c_double * 2)(1.0, INF), 2), "not finite"),
        (lambda f: f.setContinuousStates(_double(3), 3), "nx = 3"),
    ):
        unit, fmu = harness.instance("me continuous")
        with pytest.raises(FMICallException) as caught:
            call(fmu)
        assert caught.value.status == ERROR
        assert any(words in m for m in _logged(unit.log.records)), list(unit.log.records)
        unit.close()
