"""FMI 2.0 units built from small toy models: validity, solvers, state, errors.

The toy models have closed-form solutions:
- oscillator: x'' = -k x - c x' + F, x(0) = 1; for c = 0 and constant F,
  x = F/k + (1 - F/k) cos(sqrt(k) t). Outputs: energy and x + F (direct feedthrough).
- stiff: x' = A x with A = [[-1, 1], [0, -lam]], eigenvalues -1 and -lam = -1e4.
- clock: theta' = omega cos(t) (explicit time dependence); theta = omega sin(t).
"""

from __future__ import annotations

import ctypes
import datetime as dt
import itertools
import json
import math
import re
import subprocess
import sys
import textwrap
import xml.etree.ElementTree as ET
from pathlib import Path

import casadi as ca
import fmpy
import numpy as np
import pytest
import scipy.linalg
from fmpy.fmi1 import FMICallException
from fmpy.fmi2 import (
    FMU2Model,
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
    fmi2Error,
)
from fmpy.validation import validate_fmu
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from fmubeam.fmu import build_fmu
from fmubeam.model.contract import Model, Variable
from fmubeam.runtime.instance import UnitInstance
from fmubeam.runtime.simulate import UnitRunner, simulate

DISCARD = 2
ERROR = 3

# -- toy models ------------------------------------------------------------------------


def oscillator_model() -> Model:
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 2)
    u = ca.MX.sym("u", 1)
    p = ca.MX.sym("p", 2)
    k, c = p[0], p[1]
    xdot = ca.vertcat(x[1], -k * x[0] - c * x[1] + u[0])
    y = ca.vertcat(0.5 * x[1] ** 2 + 0.5 * k * x[0] ** 2, x[0] + u[0])
    return Model(
        name="oscillator",
        description="harmonic oscillator with a force input",
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=y,
        states=(
            Variable("mass.x", 1.0, "m", "position", nominal=1.0),
            Variable("mass.v", 0.0, "m/s", "velocity", nominal=2.0),
        ),
        inputs=(Variable("force", 0.0, "N", "applied force"),),
        parameters=(
            Variable("k", 4.0, "N/m", "stiffness per unit mass", variability="fixed"),
            Variable("c", 0.0, "N.s/m", "damping per unit mass", variability="tunable"),
        ),
        outputs=(
            Variable("energy", unit="J", description="energy per unit mass"),
            Variable("x_plus_force", unit="m", description="direct feedthrough of the input"),
        ),
        stop_time=5.0,
        output_interval=0.01,
    )


def stiff_model() -> Model:
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 2)
    u = ca.MX.sym("u", 0)
    p = ca.MX.sym("p", 1)
    xdot = ca.vertcat(-x[0] + x[1], -p[0] * x[1])
    return Model(
        name="stiff",
        description="linear system with eigenvalues -1 and -lam",
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=ca.vertcat(x[0] + x[1]),
        states=(Variable("a", 1.0, nominal=1.0), Variable("b", 1.0, nominal=1.0)),
        inputs=(),
        parameters=(Variable("lam", 1e4, "1/s", variability="tunable"),),
        outputs=(Variable("sum"),),
        stop_time=2.0,
        output_interval=0.01,
    )


def clock_model() -> Model:
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 1)
    u = ca.MX.sym("u", 0)
    p = ca.MX.sym("p", 1)
    return Model(
        name="clock",
        description="angle driven by an explicit function of time",
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=p[0] * ca.cos(t),
        y=p[0] * ca.cos(t),
        states=(Variable("hub.theta", 0.0, "rad", "spin angle"),),
        inputs=(),
        parameters=(Variable("hub.Omega", 2.0, "rad/s", variability="fixed"),),
        outputs=(Variable("hub.omega", unit="rad/s"),),
        stop_time=3.0,
        output_interval=0.05,
    )


def linear_model() -> Model:
    """x' = A x with the entries of A as tunable parameters, x(0) = (1, 0)."""
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 2)
    p = ca.MX.sym("p", 4)
    a = ca.reshape(p, 2, 2).T
    return Model(
        name="linear",
        description="linear system with a parameter matrix",
        t=t,
        x=x,
        u=ca.MX.sym("u", 0),
        p=p,
        xdot=a @ x,
        y=ca.MX(0, 1),
        states=(Variable("x1", 1.0), Variable("x2", 0.0)),
        inputs=(),
        parameters=tuple(
            Variable(f"A[{i}]", value, variability="tunable")
            for i, value in enumerate((-1.0, 0.0, 0.0, -1.0), start=1)
        ),
        outputs=(),
    )


def pendulum_model() -> Model:
    """A pendulum driven by a torque, with a stiff follower: theta'' = -g sin(theta) + torque,
    z' = -lam (z - sin(theta)). Nonlinear and stiff (lam = 1e3): its Jacobian changes along
    the motion, so a Jacobian kept too long slows Newton down."""
    t = ca.MX.sym("t")
    x = ca.MX.sym("x", 3)
    u = ca.MX.sym("u", 1)
    p = ca.MX.sym("p", 2)
    theta, omega, z = x[0], x[1], x[2]
    g, lam = p[0], p[1]
    xdot = ca.vertcat(omega, -g * ca.sin(theta) + u[0], -lam * (z - ca.sin(theta)))
    return Model(
        name="pendulum",
        description="driven pendulum with a stiff follower",
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=xdot,
        y=ca.vertcat(0.5 * omega**2 - g * ca.cos(theta)),
        states=(Variable("theta", 1.0, "rad"), Variable("omega", 0.0, "rad/s"),
                Variable("z", 0.0)),
        inputs=(Variable("torque", 0.0, "1/s2"),),
        parameters=(Variable("g", 9.81, "1/s2", variability="tunable"),
                    Variable("lam", 1e3, "1/s", variability="tunable")),
        outputs=(Variable("energy", unit="1/s2"),),
        stop_time=4.0,
        output_interval=0.01,
    )  # fmt: skip


def pendulum_solution(times: np.ndarray, changes: list[tuple[float, str, float]]) -> np.ndarray:
    """States of the pendulum at ``times`` by SciPy's Radau at rtol 1e-12, with ``changes``
    (time, name of the torque or a parameter, new value) applied at those times."""
    from scipy.integrate import solve_ivp

    values = {"torque": 0.0, "g": 9.81, "lam": 1e3}

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return np.array([x[1], -values["g"] * np.sin(x[0]) + values["torque"],
                         -values["lam"] * (x[2] - np.sin(x[0]))])  # fmt: skip

    def jacobian(t: float, x: np.ndarray) -> np.ndarray:
        c = np.cos(x[0])
        return np.array([[0, 1, 0], [-values["g"] * c, 0, 0],
                         [values["lam"] * c, 0, -values["lam"]]])  # fmt: skip

    bounds = [0.0, *[c[0] for c in changes], float(times[-1])]
    state, rows = np.array([1.0, 0.0, 0.0]), []
    for k, (start, end) in enumerate(itertools.pairwise(bounds)):
        if k > 0:
            _, name, value = changes[k - 1]
            values[name] = value
        solution = solve_ivp(f, (start, end), state, method="Radau", jac=jacobian,
                             dense_output=True, rtol=1e-12, atol=1e-14)  # fmt: skip
        inside = (times > start) & (times <= end) if k > 0 else (times <= end)
        rows.append(solution.sol(times[inside]).T)
        state = solution.y[:, -1]
    return np.vstack(rows)


def stiff_solution(t: np.ndarray, lam: float = 1e4) -> np.ndarray:
    a = np.array([[-1.0, 1.0], [0.0, -lam]])
    return np.array([scipy.linalg.expm(a * ti) @ np.array([1.0, 1.0]) for ti in t])


# -- fixtures and helpers ---------------------------------------------------------------


@pytest.fixture(scope="module")
def oscillator_fmu(fmu_cache_dir: Path) -> Path:
    return build_fmu(oscillator_model(), cache_dir=fmu_cache_dir, derivatives=True)


@pytest.fixture(scope="module")
def stiff_fmu(fmu_cache_dir: Path) -> Path:
    return build_fmu(stiff_model(), cache_dir=fmu_cache_dir)


@pytest.fixture(scope="module")
def linear_runner(fmu_cache_dir: Path):
    with UnitRunner(build_fmu(linear_model(), cache_dir=fmu_cache_dir)) as runner:
        yield runner


@pytest.fixture(scope="module")
def pendulum_fmu(fmu_cache_dir: Path) -> Path:
    return build_fmu(pendulum_model(), cache_dir=fmu_cache_dir)


@pytest.fixture(scope="module")
def clock_fmu(fmu_cache_dir: Path) -> Path:
    return build_fmu(clock_model(), cache_dir=fmu_cache_dir, derivatives=True)


def recording_callbacks() -> tuple[fmi2CallbackFunctions, list[tuple[int, str, str]]]:
    """FMI callbacks whose logger records (status, category, message)."""
    messages: list[tuple[int, str, str]] = []

    def logger(environment, name, status, category, message) -> None:
        messages.append((status, category.decode(), message.decode()))

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    return callbacks, messages


INSTANCES = itertools.count()


class Unit:
    """An extracted unit with helpers to instantiate it and capture its log."""

    def __init__(self, fmu_path: Path) -> None:
        self.path = fmu_path
        self.directory = fmpy.extract(str(fmu_path))
        self.description = fmpy.read_model_description(self.directory)
        self.vr = {v.name: v.valueReference for v in self.description.modelVariables}
        self.types = {v.name: v.type for v in self.description.modelVariables}

    def instantiate(
        self, kind: str = "CoSimulation", guid: str | None = None
    ) -> tuple[FMU2Slave | FMU2Model, list[tuple[int, str, str]]]:
        """FMPy's instance and the unit's log (status, category, message), kept in full."""
        name = f"test{next(INSTANCES)}"
        unit = UnitInstance(self.directory, kind, instance_name=name, guid=guid, keep_log=None)
        return unit.fmu, unit.log.records

    def started(
        self, kind: str = "CoSimulation", values: dict[str, float] | None = None
    ) -> tuple[FMU2Slave | FMU2Model, list[tuple[int, str, str]]]:
        """An instance after initialization, with ``values`` set before it."""
        fmu, messages = self.instantiate(kind)
        fmu.setupExperiment(startTime=0.0)
        self.set(fmu, values or {})
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        return fmu, messages

    def set(self, fmu, values: dict[str, float]) -> None:
        for name, value in values.items():
            if self.types[name] == "Integer":
                fmu.setInteger([self.vr[name]], [int(value)])
            else:
                fmu.setReal([self.vr[name]], [float(value)])

    def get(self, fmu, *names: str) -> list[float]:
        return fmu.getReal([self.vr[n] for n in names])


def run_steps(unit: Unit, fmu, t0: float, h: float, count: int, names: list[str]) -> np.ndarray:
    rows = []
    t = t0
    for _ in range(count):
        fmu.doStep(t, h)
        t += h
        rows.append(unit.get(fmu, *names))
    return np.array(rows)


def expect_error(
    call, messages: list[tuple[int, str, str]], words: str, status: int = ERROR
) -> None:
    """``call`` fails with ``status`` and the unit logs a message containing ``words``."""
    with pytest.raises(FMICallException) as caught:
        call()
    assert caught.value.status == status
    logged = [m for s, _, m in messages if s == status]
    assert any(words in m for m in logged), f"no logged message with {words!r}: {messages}"


# -- validity and model description ----------------------------------------------------


@pytest.mark.parametrize("which", ["oscillator_fmu", "stiff_fmu", "clock_fmu"])
def test_validate_fmu_reports_nothing(which: str, request: pytest.FixtureRequest) -> None:
    assert validate_fmu(str(request.getfixturevalue(which))) == []


def test_model_description(oscillator_fmu: Path, clock_fmu: Path) -> None:
    description = fmpy.read_model_description(str(oscillator_fmu))
    assert description.fmiVersion == "2.0"
    assert description.variableNamingConvention == "structured"
    assert description.modelExchange is not None and description.coSimulation is not None
    assert description.coSimulation.canHandleVariableCommunicationStepSize
    assert description.coSimulation.canGetAndSetFMUstate
    assert description.coSimulation.canSerializeFMUstate
    assert description.coSimulation.providesDirectionalDerivative
    assert float(description.defaultExperiment.stopTime) == 5.0
    assert float(description.defaultExperiment.stepSize) == 0.01
    dt.datetime.strptime(description.generationDateAndTime, "%Y-%m-%dT%H:%M:%SZ")
    variables = {v.name: v for v in description.modelVariables}
    state = variables["mass.x"]
    assert (state.causality, state.variability, state.initial) == ("output", "continuous", "exact")
    assert state.unit == "m" and state.start == "1.0"
    assert variables["mass.v"].nominal == "2.0"
    derivative = variables["der(mass.v)"]
    assert derivative.causality == "local" and derivative.derivative is variables["mass.v"]
    assert derivative.unit == "m/s2"
    assert variables["force"].causality == "input" and variables["force"].start == "0.0"
    assert variables["k"].variability == "fixed" and variables["c"].variability == "tunable"
    for name in ("solver.method", "solver.substeps", "solver.max_steps"):
        assert variables[name].type == "Integer" and variables[name].causality == "parameter"
    for name in ("solver.step", "solver.rtol", "solver.atol"):
        assert variables[name].type == "Real" and variables[name].variability == "tunable"

    def dependencies(unknowns, name):
        unknown = next(u for u in unknowns if u.variable.name == name)
        return sorted(v.name for v in unknown.dependencies)

    assert dependencies(description.outputs, "energy") == ["mass.v", "mass.x"]
    assert dependencies(description.outputs, "x_plus_force") == ["force", "mass.x"]
    assert dependencies(description.outputs, "mass.x") == []
    assert dependencies(description.derivatives, "der(mass.x)") == ["mass.v"]
    assert dependencies(description.derivatives, "der(mass.v)") == ["force", "mass.v", "mass.x"]
    assert dependencies(description.initialUnknowns, "energy") == ["k", "mass.v", "mass.x"]

    clock = fmpy.read_model_description(str(clock_fmu))
    units = {u.name: u for u in clock.unitDefinitions}
    assert [d.name for d in units["rad"].displayUnits] == ["deg"]
    assert units["rad"].displayUnits[0].factor == pytest.approx(180 / math.pi)
    assert units["rad/s"].baseUnit.rad == 1 and units["rad/s"].baseUnit.s == -1
    assert dependencies(clock.outputs, "hub.omega") == ["time"]
    categories = [c.name for c in clock.logCategories]
    assert {"logStatusError", "logCalls", "logSolver"} <= set(categories)


# -- simulation in FMPy ------------------------------------------------------------------


@pytest.mark.parametrize("fmi_type", ["CoSimulation", "ModelExchange"])
def test_fmpy_simulates_cs_and_me(oscillator_fmu: Path, fmi_type: str) -> None:
    result = fmpy.simulate_fmu(str(oscillator_fmu), fmi_type=fmi_type, stop_time=3.0)
    t = result["time"]
    assert t[-1] == pytest.approx(3.0)
    tolerance = 1e-6 if fmi_type == "CoSimulation" else 1e-3
    np.testing.assert_allclose(result["mass.x"], np.cos(2 * t), atol=tolerance)
    np.testing.assert_allclose(result["energy"], 2.0, atol=10 * tolerance)


@pytest.mark.parametrize(
    ("method", "settings", "tolerance"),
    [
        (0, {"solver.substeps": 20}, 1e-8),
        (1, {"solver.rtol": 1e-9, "solver.atol": 1e-12}, 1e-8),
        (2, {"solver.rtol": 1e-9, "solver.atol": 1e-12}, 1e-8),
    ],
)
def test_each_solver_against_the_analytic_solution(
    oscillator_fmu: Path, method: int, settings: dict, tolerance: float
) -> None:
    # a communication step of 0.1 makes the solvers take several internal steps
    result = simulate(
        oscillator_fmu,
        start_values={"solver.method": method, **settings},
        stop_time=5.0,
        output_interval=0.1,
    )
    t = result["time"]
    np.testing.assert_allclose(result["mass.x"], np.cos(2 * t), atol=tolerance)
    np.testing.assert_allclose(result["mass.v"], -2 * np.sin(2 * t), atol=2 * tolerance)


def test_rk4_is_fourth_order_and_honours_the_step_limit(oscillator_fmu: Path) -> None:
    def error(settings: dict) -> tuple[float, np.ndarray]:
        result = simulate(oscillator_fmu, start_values={"solver.method": 0, **settings},
                          stop_time=5.0, output_interval=0.1)  # fmt: skip
        return np.max(np.abs(result["mass.x"] - np.cos(2 * result["time"]))), result["mass.x"]

    # (solver.step 0: no step limit, the substeps alone; the unit's default RK4 has one)
    coarse, _ = error({"solver.substeps": 4, "solver.step": 0.0})
    fine, by_substeps = error({"solver.substeps": 8, "solver.step": 0.0})
    assert 12 < coarse / fine < 20
    _, by_step = error({"solver.step": 0.1 / 8})  # 8 steps per communication step
    np.testing.assert_array_equal(by_step, by_substeps)


@pytest.mark.parametrize("method", [1, 2])
def test_adaptive_solvers_land_on_irregular_communication_points(
    oscillator_fmu: Path, method: int
) -> None:
    unit = Unit(oscillator_fmu)
    fmu, _ = unit.started(values={"solver.method": method, "solver.rtol": 1e-10})
    t = 0.0
    for h in (0.3, 1e-4, 0.77, 0.013, 1.0):
        fmu.doStep(t, h)
        t += h
        (x,) = unit.get(fmu, "mass.x")
        assert x == pytest.approx(math.cos(2 * t), abs=1e-8)
        assert unit.get(fmu, "time")[0] == t
    fmu.terminate()
    fmu.freeInstance()


def test_input_signal_and_direct_feedthrough(oscillator_fmu: Path) -> None:
    signal = np.array([(0.0, 0.0), (1.0, 0.0), (1.0, 2.0), (4.0, 2.0)],
                      dtype=[("time", np.float64), ("force", np.float64)])  # fmt: skip
    result = simulate(oscillator_fmu, stop_time=3.0, output_interval=0.01, input=signal,
                      start_values={"solver.rtol": 1e-10, "solver.atol": 1e-12})  # fmt: skip
    t = result["time"]
    before = t <= 1.0 - 1e-9
    after = t >= 1.0 + 1e-9
    x = np.where(before, np.cos(2 * t), 0.0)
    # after the step: x = 0.5 + A cos(2(t-1)) + B sin(2(t-1)) matching x(1), v(1)
    x1, v1 = math.cos(2.0), -2 * math.sin(2.0)
    tau = t - 1.0
    x_after = 0.5 + (x1 - 0.5) * np.cos(2 * tau) + v1 / 2 * np.sin(2 * tau)
    x = np.where(after, x_after, x)
    np.testing.assert_allclose(result["mass.x"][before | after], x[before | after], atol=1e-8)

    unit = Unit(oscillator_fmu)
    fmu, _ = unit.started()
    unit.set(fmu, {"force": 0.25})  # visible at once, without a step
    assert unit.get(fmu, "x_plus_force") == [pytest.approx(1.25)]
    fmu.freeInstance()


def test_explicit_time_dependence(clock_fmu: Path) -> None:
    result = simulate(clock_fmu, output_interval=0.05, start_values={"solver.rtol": 1e-10})
    t = result["time"]
    np.testing.assert_allclose(result["hub.theta"], 2 * np.sin(t), atol=1e-8)
    np.testing.assert_allclose(result["hub.omega"], 2 * np.cos(t), atol=1e-12)


def test_model_exchange_interface(oscillator_fmu: Path) -> None:
    unit = Unit(oscillator_fmu)
    fmu, _ = unit.started("ModelExchange", {"c": 0.5, "force": 1.0})
    fmu.enterContinuousTimeMode()
    fmu.setTime(0.3)
    x = np.array([0.2, -0.4])
    fmu.setContinuousStates(x.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 2)
    derivatives = np.zeros(2)
    fmu.getDerivatives(derivatives.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 2)
    np.testing.assert_allclose(derivatives, [-0.4, -4 * 0.2 - 0.5 * -0.4 + 1.0])
    assert unit.get(fmu, "der(mass.v)") == [pytest.approx(derivatives[1])]
    nominals = np.zeros(2)
    fmu.getNominalsOfContinuousStates(nominals.ctypes.data_as(ctypes.POINTER(ctypes.c_double)), 2)
    np.testing.assert_array_equal(nominals, [1.0, 2.0])
    fmu.terminate()
    fmu.freeInstance()


def test_directional_derivatives_match_the_jacobian(oscillator_fmu: Path) -> None:
    """Knowns are states, inputs and parameters (InitialUnknowns declares the parameters),
    in Initialization Mode as after it; solver.* parameters are knowns the equations do not
    read (derivative 0)."""
    k, c, x, v = 4.0, 0.5, 0.3, -0.7
    unit = Unit(oscillator_fmu)
    vr = unit.vr
    unknowns = [vr["der(mass.x)"], vr["der(mass.v)"], vr["energy"], vr["x_plus_force"]]
    expected = {  # xdot = (v, -k x - c v + F), y = (v^2/2 + k x^2/2, x + F)
        "mass.x": [0.0, -k, k * x, 1.0],
        "mass.v": [1.0, -c, v, 0.0],
        "force": [0.0, 1.0, 0.0, 1.0],
        "k": [0.0, -x, 0.5 * x * x, 0.0],
        "c": [0.0, -v, 0.0, 0.0],
        "solver.rtol": [0.0, 0.0, 0.0, 0.0],
    }
    values = {"c": c, "mass.x": x, "mass.v": v}
    for kind, initialization in (("CoSimulation", True), ("CoSimulation", False),
                                 ("ModelExchange", False)):  # fmt: skip
        fmu, messages = unit.instantiate(kind)
        fmu.setupExperiment(startTime=0.0)
        unit.set(fmu, values)
        fmu.enterInitializationMode()
        if not initialization:
            fmu.exitInitializationMode()
        for known, column in expected.items():
            derivative = fmu.getDirectionalDerivative(unknowns, [vr[known]], [1.0])
            np.testing.assert_allclose(derivative, column, atol=1e-14)
        seeds = [0.5, -2.0, 3.0]  # a combination of knowns: the same combination of columns
        combined = fmu.getDirectionalDerivative(unknowns, [vr["mass.x"], vr["k"], vr["force"]],
                                                seeds)  # fmt: skip
        columns = np.array([expected["mass.x"], expected["k"], expected["force"]])
        np.testing.assert_allclose(combined, np.array(seeds) @ columns, atol=1e-14)
        assert not [m for status, _, m in messages if status >= DISCARD]
        fmu.freeInstance()


def test_directional_derivative_with_respect_to_time(clock_fmu: Path) -> None:
    """theta' = omega cos(t), output omega cos(t): both have the partial -omega sin(t)."""
    unit = Unit(clock_fmu)
    fmu, _ = unit.started()
    fmu.doStep(0.0, 0.7)
    unknowns = [unit.vr["der(hub.theta)"], unit.vr["hub.omega"]]
    derivative = fmu.getDirectionalDerivative(unknowns, [unit.vr["time"]], [1.0])
    np.testing.assert_allclose(derivative, [-2.0 * math.sin(0.7)] * 2, rtol=1e-12)
    fmu.freeInstance()


# -- stiff system and solver failure ---------------------------------------------------


def test_implicit_solver_is_stable_where_rk4_diverges(stiff_fmu: Path) -> None:
    unit = Unit(stiff_fmu)
    h = 0.01  # lam * h = 100: far outside RK4's stability region
    radau, _ = unit.started(values={"solver.method": 2, "solver.rtol": 1e-8})
    states = run_steps(unit, radau, 0.0, h, 100, ["a", "b"])
    expected = stiff_solution(h * np.arange(1, 101))
    np.testing.assert_allclose(states, expected, atol=1e-7)
    radau.freeInstance()

    rk4, messages = unit.started(values={"solver.method": 0, "solver.substeps": 1})
    start = rk4.getFMUState()
    t = 0.0
    with pytest.raises(FMICallException) as caught:
        for _ in range(1000):
            rk4.doStep(t, h)
            t += h
    assert caught.value.status == DISCARD
    assert any(s == DISCARD and "rolled back" in m for s, _, m in messages), messages
    # the state is rolled back to the last communication point and is finite
    assert rk4.getRealStatus(fmpy.fmi2.fmi2LastSuccessfulTime) == pytest.approx(t)
    values = unit.get(rk4, "a", "b", "sum", "time")
    assert all(math.isfinite(v) for v in values) and values[3] == pytest.approx(t)
    # a master recovers: restore a saved state, switch to the implicit solver, go on
    rk4.setFMUState(start)
    unit.set(rk4, {"solver.method": 2})
    states = run_steps(unit, rk4, 0.0, h, 10, ["a", "b"])
    np.testing.assert_allclose(states, expected[:10], atol=1e-6)
    rk4.freeInstance()


def test_too_many_steps_is_discarded(stiff_fmu: Path) -> None:
    unit = Unit(stiff_fmu)
    fmu, messages = unit.started(values={"solver.method": 1, "solver.max_steps": 3})
    expect_error(lambda: fmu.doStep(0.0, 0.5), messages, "solver.max_steps", status=DISCARD)
    assert unit.get(fmu, "a", "b") == [1.0, 1.0]
    fmu.freeInstance()


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    entries=st.lists(st.floats(-300.0, 300.0), min_size=4, max_size=4),
    method=st.sampled_from([1, 2]),
    step=st.floats(0.01, 0.7),
)
def test_adaptive_solvers_on_random_linear_systems(
    linear_runner: UnitRunner, entries: list[float], method: int, step: float
) -> None:
    a = np.array(entries).reshape(2, 2)
    assume(np.max(np.linalg.eigvals(a).real) < 0.5)
    values = {f"A[{i + 1}]": v for i, v in enumerate(entries)}
    result = linear_runner.simulate(
        start_values={**values, "solver.method": method, "solver.rtol": 1e-9,
                      "solver.atol": 1e-12},
        stop_time=2.0, output_interval=step,
    )  # fmt: skip
    exact = np.array([scipy.linalg.expm(a * t) @ [1.0, 0.0] for t in result["time"]])
    scale = 1.0 + np.max(np.abs(exact))
    np.testing.assert_allclose(result["x1"], exact[:, 0], atol=1e-6 * scale)
    np.testing.assert_allclose(result["x2"], exact[:, 1], atol=1e-6 * scale)


# -- the solver keeps its work across communication steps -----------------------------

STATISTICS = re.compile(r"(\d+) steps, (\d+) rejected, (\d+) f, (\d+) J, (\d+) LU")


def step_statistics(messages: list[tuple[int, str, str]]) -> np.ndarray:
    """(steps, rejected, f, J, LU) of every fmi2DoStep logged under logSolver, one row each."""
    rows = [
        [int(v) for v in STATISTICS.search(m).groups()]
        for _, category, m in messages
        if category == "logSolver" and m.startswith("fmi2DoStep")
    ]
    return np.array(rows, dtype=int).reshape(-1, 5)


def run_logged(
    unit: Unit,
    values: dict[str, float],
    h: float,
    count: int,
    names: list[str],
    changes: dict[int, dict[str, float]] | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """``count`` steps of ``h`` with logSolver on; ``changes[k]`` is set before step k.
    Returns the values of ``names`` after each step and the statistics of each step."""
    fmu, messages = unit.started(values=values)
    fmu.setDebugLogging(True, ["logSolver"])
    rows = []
    for k in range(count):
        unit.set(fmu, (changes or {}).get(k, {}))
        fmu.doStep(k * h, h)
        rows.append(unit.get(fmu, *names))
    fmu.freeInstance()
    return np.array(rows), step_statistics(messages)


PENDULUM_STATES = ["theta", "omega", "z"]


def test_radau_keeps_its_jacobian_and_steps_past_communication_points(
    pendulum_fmu: Path,
) -> None:
    """Without reuse every communication step costs a Jacobian; with it one Jacobian and a
    few factorisations serve the whole run, steps pass the 10 ms communication points, and
    the results stay within the tolerance of a tight independent solution."""
    unit = Unit(pendulum_fmu)
    times = 0.01 * np.arange(401)
    exact = pendulum_solution(times, [])[1:]
    tight = {"solver.method": 2, "solver.rtol": 1e-8, "solver.atol": 1e-8}
    for reuse in (0, 1):
        states, statistics = run_logged(unit, {**tight, "solver.reuse": reuse}, 0.01, 400,
                                        PENDULUM_STATES)  # fmt: skip
        np.testing.assert_allclose(states, exact, atol=1e-7)
        steps, _, _, jacobians, factorizations = statistics.sum(axis=0)
        if reuse:
            assert jacobians * 20 <= steps and factorizations * 4 <= steps, statistics.sum(0)
        else:
            assert jacobians >= 400 and factorizations >= 400, statistics.sum(axis=0)
    _, loose = run_logged(unit, {**tight, "solver.rtol": 1e-6, "solver.atol": 1e-6}, 0.01, 400,
                          PENDULUM_STATES)  # fmt: skip
    assert loose[:, 0].sum() < 200  # fewer solver steps than communication steps
    assert (loose[:, 0] == 0).sum() > 200  # most communication points are interpolated


def test_dopri5_interpolates_communication_points_from_its_dense_output(
    oscillator_fmu: Path,
) -> None:
    unit = Unit(oscillator_fmu)
    tight = {"solver.method": 1, "solver.rtol": 1e-10, "solver.atol": 1e-12}
    for reuse in (0, 1):
        states, statistics = run_logged(unit, {**tight, "solver.reuse": reuse}, 0.001, 2000,
                                        ["mass.x", "mass.v"])  # fmt: skip
        t = 0.001 * np.arange(1, 2001)
        np.testing.assert_allclose(states[:, 0], np.cos(2 * t), atol=1e-8)
        np.testing.assert_allclose(states[:, 1], -2 * np.sin(2 * t), atol=2e-8)
        steps = statistics[:, 0].sum()
        assert steps < 500 if reuse else steps >= 2000


@pytest.mark.parametrize("method", [1, 2])
def test_input_and_parameter_changes_end_the_step_and_refresh_the_solver(
    pendulum_fmu: Path, method: int
) -> None:
    """The solver may be ahead of the communication point: a new torque (at 1 s) or g (at
    2.5 s) must not reach back into a step computed with the old value. Radau5 takes a new
    Jacobian for the parameter and keeps its Jacobian for the input (the torque does not
    enter it; Newton's own rate test would renew it). Setting an input to its current value
    changes nothing."""
    unit = Unit(pendulum_fmu)
    values = {"solver.method": method, "solver.rtol": 1e-8, "solver.atol": 1e-8}
    changes = {100: {"torque": 2.0}, 250: {"g": 5.0}}
    changes.update({k: {"torque": 2.0} for k in range(101, 250)})  # the same value again
    states, statistics = run_logged(unit, values, 0.01, 400, PENDULUM_STATES, changes)
    exact = pendulum_solution(0.01 * np.arange(401), [(1.0, "torque", 2.0), (2.5, "g", 5.0)])
    np.testing.assert_allclose(states, exact[1:], atol=1e-7)
    if method == 2:  # (DOPRI5 takes several steps per communication step here: stiff)
        assert (statistics[101:250, 0] == 0).sum() > 5  # unchanged inputs: steps pass again
        assert statistics[100, 3] == 0 and statistics[250, 3] >= 1  # kept, then new
        assert statistics[:100, 3].sum() <= 2


def test_restored_state_carries_the_solver_memory(pendulum_fmu: Path) -> None:
    """Jacobian, factorisations, dense output and the solution the solver reached beyond
    the communication point belong to the FMU state: restoring it (in the same instance
    after the run went on, or in a fresh instance) replays the steps bit for bit with the
    same solver statistics; a reset starts afresh, as a new instance does."""
    unit = Unit(pendulum_fmu)
    values = {"solver.method": 2, "solver.rtol": 1e-6, "solver.atol": 1e-6}
    fmu, messages = unit.started(values=values)
    fmu.setDebugLogging(True, ["logSolver"])
    run_steps(unit, fmu, 0.0, 0.01, 137, PENDULUM_STATES)
    saved = fmu.getFMUState()
    serialized = fmu.serializeFMUState(saved)

    def go_on(instance) -> np.ndarray:
        """From 1.37 s: 50 steps, then g = 5 (a new Jacobian), 100 steps, g back to 9.81."""
        rows = [run_steps(unit, instance, 1.37, 0.01, 50, PENDULUM_STATES)]
        unit.set(instance, {"g": 5.0})
        rows.append(run_steps(unit, instance, 1.87, 0.01, 100, PENDULUM_STATES))
        unit.set(instance, {"g": 9.81})
        return np.vstack(rows)

    messages.clear()
    first = go_on(fmu)
    first_statistics = step_statistics(messages)
    assert first_statistics[50, 3] >= 1  # the solver's memory differs from the saved one
    fmu.setFMUState(saved)
    messages.clear()
    np.testing.assert_array_equal(go_on(fmu), first)
    np.testing.assert_array_equal(step_statistics(messages), first_statistics)

    other, other_messages = unit.instantiate()
    other.setDebugLogging(True, ["logSolver"])
    other.setFMUState(other.deSerializeFMUstate(serialized))
    np.testing.assert_array_equal(go_on(other), first)
    np.testing.assert_array_equal(step_statistics(other_messages), first_statistics)
    other.freeInstance()

    new, new_messages = unit.started(values=values)
    new.setDebugLogging(True, ["logSolver"])
    fresh = (run_steps(unit, new, 0.0, 0.01, 20, PENDULUM_STATES), step_statistics(new_messages))
    new.freeInstance()
    fmu.reset()
    fmu.setupExperiment(startTime=0.0)
    unit.set(fmu, values)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    messages.clear()
    np.testing.assert_array_equal(run_steps(unit, fmu, 0.0, 0.01, 20, PENDULUM_STATES), fresh[0])
    np.testing.assert_array_equal(step_statistics(messages), fresh[1])
    assert fresh[1][0, 3] == 1  # a new start evaluates a Jacobian
    fmu.freeInstance()


def test_steps_never_pass_the_stop_time(fmu_cache_dir: Path) -> None:
    """With a stop time, the last step ends on it: nothing is evaluated beyond (here the
    equation is NaN after t = 1). x' = (1 - t)^2: x(1) = 1/3."""
    t, x = ca.MX.sym("t"), ca.MX.sym("x", 1)
    model = Model(
        name="ending", description="defined up to t = 1", t=t, x=x, u=ca.MX.sym("u", 0),
        p=ca.MX.sym("p", 0), xdot=ca.if_else(t <= 1, (1 - t) ** 2, math.nan), y=ca.MX(0, 1),
        states=(Variable("x", 0.0),), inputs=(), parameters=(), outputs=(), stop_time=1.0,
    )  # fmt: skip
    unit = Unit(build_fmu(model, cache_dir=fmu_cache_dir))
    for method in (1, 2):
        fmu, _ = unit.instantiate()
        fmu.setupExperiment(startTime=0.0, stopTime=1.0)
        unit.set(fmu, {"solver.method": method, "solver.rtol": 1e-10})
        fmu.enterInitializationMode()
        fmu.exitInitializationMode()
        for k in range(10):
            fmu.doStep(k / 10, 0.1)
        assert unit.get(fmu, "x") == [pytest.approx(1 / 3, abs=1e-9)]
        fmu.freeInstance()


# -- FMU state --------------------------------------------------------------------------


@pytest.mark.parametrize("method", [0, 1, 2])
def test_get_and_set_state_replays_bit_identically(oscillator_fmu: Path, method: int) -> None:
    unit = Unit(oscillator_fmu)
    fmu, _ = unit.started(values={"solver.method": method, "c": 0.1, "force": 0.3})
    names = ["mass.x", "mass.v", "energy"]
    run_steps(unit, fmu, 0.0, 0.05, 20, names)
    saved = fmu.getFMUState()
    first = run_steps(unit, fmu, 1.0, 0.05, 30, names)
    fmu.setFMUState(saved)
    assert unit.get(fmu, "time")[0] == pytest.approx(1.0, abs=1e-12)
    second = run_steps(unit, fmu, 1.0, 0.05, 30, names)
    np.testing.assert_array_equal(first, second)
    fmu.freeFMUState(saved)
    fmu.freeInstance()


def test_serialized_state_restores_in_another_process(oscillator_fmu: Path, tmp_path: Path) -> None:
    unit = Unit(oscillator_fmu)
    fmu, _ = unit.started(values={"solver.method": 2, "c": 0.2})
    run_steps(unit, fmu, 0.0, 0.1, 10, ["mass.x"])
    state = fmu.getFMUState()
    data = fmu.serializeFMUState(state)
    (tmp_path / "state.bin").write_bytes(bytes(data))
    here = run_steps(unit, fmu, 1.0, 0.1, 10, ["mass.x", "mass.v", "energy"])
    fmu.freeInstance()

    script = textwrap.dedent(
        f"""
        import json, fmpy
        from fmpy.fmi2 import FMU2Slave
        directory = fmpy.extract({str(oscillator_fmu)!r})
        description = fmpy.read_model_description(directory)
        vr = {{v.name: v.valueReference for v in description.modelVariables}}
        fmu = FMU2Slave(guid=description.guid, unzipDirectory=directory,
                        modelIdentifier=description.coSimulation.modelIdentifier,
                        instanceName="other")
        fmu.instantiate()
        data = open({str(tmp_path / "state.bin")!r}, "rb").read()
        state = fmu.deSerializeFMUstate(data)
        fmu.setFMUState(state)
        rows, t = [], 1.0
        for _ in range(10):
            fmu.doStep(t, 0.1)
            t += 0.1
            rows.append([v.hex() for v in fmu.getReal([vr["mass.x"], vr["mass.v"], vr["energy"]])])
        print(json.dumps(rows))
        """
    )
    completed = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert completed.returncode == 0, completed.stderr
    there = np.array([[float.fromhex(v) for v in row] for row in json.loads(completed.stdout)])
    np.testing.assert_array_equal(here, there)


def test_state_of_another_unit_is_refused(oscillator_fmu: Path, stiff_fmu: Path) -> None:
    stiff = Unit(stiff_fmu)
    other, _ = stiff.started()
    foreign = other.serializeFMUState(other.getFMUState())
    other.freeInstance()

    unit = Unit(oscillator_fmu)
    fmu, messages = unit.started()
    expect_error(lambda: fmu.deSerializeFMUstate(foreign), messages, "another unit")

    fmu, messages = unit.started()
    own = bytearray(fmu.serializeFMUState(fmu.getFMUState()))
    own[8] ^= 0xFF  # the format version
    expect_error(lambda: fmu.deSerializeFMUstate(bytes(own)), messages, "version")

    fmu, messages = unit.started()
    expect_error(lambda: fmu.deSerializeFMUstate(b"\0" * 10), messages, "bytes given")

    me, _ = unit.started("ModelExchange")
    me_state = me.serializeFMUState(me.getFMUState())
    fmu, messages = unit.started()
    expect_error(lambda: fmu.deSerializeFMUstate(me_state), messages, "interface type")


def test_two_instances_do_not_interfere(oscillator_fmu: Path) -> None:
    unit = Unit(oscillator_fmu)
    tight = {"solver.method": 1, "solver.rtol": 1e-10, "solver.atol": 1e-12}
    soft, _ = unit.started(values=tight)
    stiff, _ = unit.started(values={**tight, "k": 9.0})
    t = 0.0
    for _ in range(20):
        soft.doStep(t, 0.1)
        stiff.doStep(t, 0.1)
        t += 0.1
        assert unit.get(soft, "mass.x")[0] == pytest.approx(math.cos(2 * t), abs=1e-8)
        assert unit.get(stiff, "mass.x")[0] == pytest.approx(math.cos(3 * t), abs=1e-8)
    soft.freeInstance()
    stiff.freeInstance()


def test_reset_gives_the_same_as_a_fresh_instance(oscillator_fmu: Path) -> None:
    unit = Unit(oscillator_fmu)
    names = ["mass.x", "mass.v", "energy", "x_plus_force"]
    fresh, _ = unit.started()
    expected = run_steps(unit, fresh, 0.0, 0.1, 15, names)
    fresh.freeInstance()

    reused, _ = unit.started(values={"k": 2.0, "solver.method": 2, "force": 1.0})
    run_steps(unit, reused, 0.0, 0.1, 7, names)
    reused.reset()
    reused.setupExperiment(startTime=0.0)
    reused.enterInitializationMode()
    reused.exitInitializationMode()
    np.testing.assert_array_equal(run_steps(unit, reused, 0.0, 0.1, 15, names), expected)
    reused.freeInstance()


def test_tunable_parameter_changes_during_simulation(oscillator_fmu: Path) -> None:
    unit = Unit(oscillator_fmu)
    fmu, _ = unit.started()
    run_steps(unit, fmu, 0.0, 0.1, 5, ["mass.x"])
    unit.set(fmu, {"c": 1.0, "solver.method": 2})  # tunable: allowed between steps
    energy_before = unit.get(fmu, "energy")[0]
    run_steps(unit, fmu, 0.5, 0.1, 20, ["mass.x"])
    assert unit.get(fmu, "energy")[0] < 0.5 * energy_before  # damping took effect
    fmu.freeInstance()


# -- error paths ------------------------------------------------------------------------


def test_wrong_guid_is_refused(oscillator_fmu: Path) -> None:
    unit = Unit(oscillator_fmu)
    callbacks, messages = recording_callbacks()
    fmu = FMU2Slave(
        guid="{00000000-0000-0000-0000-000000000001}",
        unzipDirectory=unit.directory,
        modelIdentifier="oscillator",
    )
    with pytest.raises(Exception, match="Failed to instantiate"):
        fmu.instantiate(callbacks=callbacks)
    assert any(s == ERROR and "wrong GUID" in m for s, _, m in messages), messages


def test_null_callbacks_are_refused(oscillator_fmu: Path) -> None:
    unit = Unit(oscillator_fmu)
    binary = f"oscillator{fmpy.sharedLibraryExtension}"
    library = ctypes.CDLL(str(Path(unit.directory, "binaries", fmpy.platform, binary)))
    library.fmi2Instantiate.restype = ctypes.c_void_p
    guid = unit.description.guid.encode()
    assert library.fmi2Instantiate(b"x", 1, guid, b"", None, 0, 0) is None
    captured: list[str] = []
    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(lambda e, n, s, c, m: captured.append(m.decode()))
    assert library.fmi2Instantiate(b"x", 1, guid, b"", ctypes.byref(callbacks), 0, 0) is None
    assert any("allocateMemory" in m for m in captured)


@pytest.mark.parametrize(
    ("action", "words"),
    [
        (lambda u, f: f.doStep(0.5, 0.1), "differs from the unit's time"),
        (lambda u, f: f.doStep(0.0, 0.0), "must be > 0"),
        (lambda u, f: f.doStep(0.0, -0.1), "must be > 0"),
        (lambda u, f: f.getReal([999]), "unknown value reference 999"),
        (lambda u, f: f.setReal([999], [1.0]), "unknown value reference 999"),
        (lambda u, f: f.getInteger([999]), "unknown value reference 999"),
        (lambda u, f: f.setReal([u.vr["force"]], [float("nan")]), "not finite"),
        (lambda u, f: f.setReal([u.vr["c"]], [float("inf")]), "not finite"),
        (lambda u, f: f.setReal([u.vr["k"]], [5.0]), "is fixed"),
        (lambda u, f: f.setReal([u.vr["energy"]], [1.0]), "calculated"),
        (lambda u, f: f.setReal([u.vr["der(mass.x)"]], [1.0]), "calculated"),
        (lambda u, f: f.setReal([u.vr["mass.x"]], [1.0]), "before the end of initialization"),
        (lambda u, f: f.setReal([u.vr["solver.rtol"]], [0.0]), "solver.rtol"),
        (lambda u, f: f.setInteger([u.vr["solver.method"]], [7]), "solver.method"),
        (lambda u, f: f.setInteger([u.vr["solver.substeps"]], [0]), "solver.substeps"),
        (
            lambda u, f: f.setInteger([u.vr["solver.reuse"]], [2]),
            "solver.reuse must be an integer >= 0 and <= 1",
        ),
        (lambda u, f: f.enterInitializationMode(), "illegal call sequence"),
        (lambda u, f: f.setDebugLogging(True, ["noSuchCategory"]), "unknown log category"),
        (
            lambda u, f: f.setRealInputDerivatives([u.vr["force"]], [3], [1.0]),
            "allowed are 1 and 2",
        ),
        (lambda u, f: f.setRealInputDerivatives([u.vr["energy"]], [1], [1.0]), "is not an input"),
    ],
)
def test_error_paths_return_error_with_a_message(oscillator_fmu: Path, action, words: str) -> None:
    unit = Unit(oscillator_fmu)
    fmu, messages = unit.started()
    expect_error(lambda: action(unit, fmu), messages, words)
    # the instance is now in the error state: only inquiry, reset and free are allowed
    expect_error(lambda: fmu.doStep(0.0, 0.1), messages, "illegal call sequence")
    fmu.reset()
    fmu.freeInstance()


def test_call_sequence_is_checked(oscillator_fmu: Path) -> None:
    unit = Unit(oscillator_fmu)
    fmu, messages = unit.instantiate()
    expect_error(lambda: fmu.doStep(0.0, 0.1), messages, "illegal call sequence")
    fmu.freeInstance()

    fmu, messages = unit.instantiate()
    expect_error(lambda: fmu.getReal([unit.vr["mass.x"]]), messages, "phase 'instantiated'")
    fmu.freeInstance()

    me, messages = unit.started("ModelExchange")  # in event mode
    x = (ctypes.c_double * 2)()
    expect_error(lambda: me.setContinuousStates(x, 2), messages, "illegal call sequence")
    me.freeInstance()

    me, messages = unit.started("ModelExchange")
    me.enterContinuousTimeMode()
    expect_error(lambda: me.setContinuousStates(x, 3), messages, "nx = 3")
    me.freeInstance()

    me, messages = unit.started("ModelExchange")
    me.enterContinuousTimeMode()
    expect_error(lambda: me.setReal([unit.vr["c"]], [1.0]), messages, "continuous-time mode")
    me.freeInstance()


def test_debug_logging_reports_solver_statistics(stiff_fmu: Path) -> None:
    unit = Unit(stiff_fmu)
    fmu, messages = unit.started(values={"solver.method": 2})
    fmu.setDebugLogging(True, ["logSolver"])
    fmu.doStep(0.0, 0.1)
    solver_lines = [m for s, c, m in messages if c == "logSolver"]
    assert solver_lines and "steps" in solver_lines[0] and "LU" in solver_lines[0]
    assert not [m for s, c, m in messages if c == "logCalls"]
    fmu.setDebugLogging(True, [])  # every category
    fmu.doStep(0.1, 0.1)
    assert "fmi2DoStep" in [m for s, c, m in messages if c == "logCalls"]
    fmu.setDebugLogging(False, [])
    count = len(messages)
    fmu.doStep(0.2, 0.1)
    assert len(messages) == count
    fmu.freeInstance()


# -- runner ----------------------------------------------------------------------------


def test_unit_runner_reuses_one_instance(oscillator_fmu: Path) -> None:
    with UnitRunner(oscillator_fmu) as runner:
        first = runner.simulate(stop_time=1.0, start_values={"k": 9.0})
        second = runner.simulate(stop_time=1.0)
        third = simulate(runner, stop_time=1.0, start_values={"k": 9.0})
        assert runner.fmu is not None
    np.testing.assert_allclose(first["mass.x"], np.cos(3 * first["time"]), atol=1e-6)
    np.testing.assert_allclose(second["mass.x"], np.cos(2 * second["time"]), atol=1e-6)
    np.testing.assert_array_equal(first["mass.x"], third["mass.x"])
    fresh = simulate(oscillator_fmu, stop_time=1.0)
    np.testing.assert_array_equal(fresh["mass.x"], second["mass.x"])

    with UnitRunner(oscillator_fmu, "ModelExchange") as runner:
        result = runner.simulate(stop_time=1.0)
    np.testing.assert_allclose(result["mass.x"], np.cos(2 * result["time"]), atol=1e-3)


def test_model_description_xml_is_well_formed(oscillator_fmu: Path) -> None:
    import zipfile

    with zipfile.ZipFile(oscillator_fmu) as archive:
        names = set(archive.namelist())
        root = ET.fromstring(archive.read("modelDescription.xml"))
    assert f"binaries/{fmpy.platform}/oscillator{fmpy.sharedLibraryExtension}" in names
    assert {"sources/fmi2_unit.c", "sources/ode_solvers.c", "sources/model_equations.c",
            "sources/unit_config.h", "sources/BUILD.txt"} <= names  # fmt: skip
    assert root.get("guid", "").startswith("{")
    assert fmi2Error == ERROR


def test_a_unit_without_states_is_valid(fmu_cache_dir: Path) -> None:
    """A purely algebraic unit (a gain) has no Derivatives list at all: the schema wants
    at least one Unknown in each list that is present."""
    t, x, u, p = ca.MX.sym("t"), ca.MX.sym("x", 0), ca.MX.sym("u"), ca.MX.sym("p")
    model = Model(
        name="gain",
        description="out = k · in",
        t=t,
        x=x,
        u=u,
        p=p,
        xdot=ca.MX.zeros(0),
        y=p * u,
        states=(),
        inputs=(Variable("signal.in", 0.0),),
        parameters=(Variable("k", 2.0, variability="fixed"),),
        outputs=(Variable("signal.out"),),
    )
    fmu = build_fmu(model, cache_dir=fmu_cache_dir)
    assert validate_fmu(str(fmu)) == []
    signal = np.array([(0.0, 1.5), (1.0, 1.5)], dtype=[("time", float), ("signal.in", float)])
    result = simulate(fmu, stop_time=1.0, output_interval=0.5, input=signal)
    assert np.allclose(result["signal.out"], 3.0)
