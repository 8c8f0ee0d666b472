"""Inputs over a communication step: a rate follows its derivative input, the derivative
input the slope the pair's samples imply, a jump is held, FMI 2.0 input derivatives are
used; and Kane's spin-up fed as inputs through FMPy matches the prescribed one."""

from __future__ import annotations

from pathlib import Path

import casadi as ca
import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave

from fmubeam.fmu import build_fmu
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.assembly import build_model
from fmubeam.model.contract import Model, Variable
from fmubeam.model.hub import HubMotion, kane_spinup
from fmubeam.model.modes import Modes

TIGHT = SolverSettings(method=SolverMethod.DOPRI5, rtol=1e-12, atol=1e-12)


def integrator_model() -> Model:
    """theta' = omega, x' = u: the integrals of a rate input (its derivative input alpha)
    and of a plain input u."""
    t, x, u, p = ca.MX.sym("t"), ca.MX.sym("x", 2), ca.MX.sym("u", 3), ca.MX.sym("p", 0)
    return Model(
        name="integrator", description="integrals of inputs", t=t, x=x, u=u, p=p,
        xdot=ca.vertcat(u[0], u[2]), y=ca.MX(0, 1),
        states=(Variable("theta"), Variable("x")),
        inputs=(Variable("omega"), Variable("alpha", derivative_of="omega"), Variable("u")),
        parameters=(), outputs=(),
    )  # fmt: skip


@pytest.fixture(scope="module")
def integrator_fmu(fmu_cache_dir: Path) -> Path:
    return build_fmu(integrator_model(), cache_dir=fmu_cache_dir, solver=TIGHT)


def run_rate(path: Path, h: float, omega, alpha, stop: float = 5.0) -> np.ndarray:
    """theta at the communication points, omega and alpha sampled there (FMPy's input)."""
    t = np.arange(0.0, stop + h / 2, h)
    signal = np.zeros(t.size, dtype=[("time", float), ("omega", float), ("alpha", float)])
    signal["time"], signal["omega"], signal["alpha"] = t, omega(t), alpha(t)
    result = fmpy.simulate_fmu(path, stop_time=stop, output_interval=h, input=signal,
                               output=["theta"])  # fmt: skip
    return result["time"], result["theta"]


def test_a_sampled_rate_and_its_derivative_integrate_at_third_order(integrator_fmu) -> None:
    """omega = 1 - cos t, alpha = sin t (from rest) sampled every h: the rate's course over
    a step (its derivative input, and that input's slope from the cubic through the last
    two points) integrates to theta = t - sin t with an error of order h^3 (a held rate:
    order 1). Halving h must divide the error by about 8; at h = 0.1 it is near T h^3 / 24."""
    errors = []
    for h in (0.1, 0.05):
        t, theta = run_rate(integrator_fmu, h, lambda s: 1 - np.cos(s), np.sin)
        errors.append(np.max(np.abs(theta - (t - np.sin(t)))))
    assert errors[0] < 5.0 * 0.1**3 / 24 * 5.0
    assert errors[0] / errors[1] > 6.0


def test_a_jump_of_the_derivative_input_is_held_not_extrapolated(integrator_fmu) -> None:
    """alpha jumps from 0 to 1 at t = 1 with omega = max(t - 1, 0): the slope the last two
    points would imply is 4/h, so extrapolating it would overshoot. The unit holds the pair
    over the step after the jump (the rate's change no longer matches its derivative) and
    follows it again from the next point: theta = (t - 1)^2 / 2 - h^2 / 2 after t = 1 + h
    (the held step's lag, h^2 / 2), to the solver's tolerance."""
    h = 0.1
    t, theta = run_rate(integrator_fmu, h, lambda s: np.maximum(s - 1.0, 0.0),
                        lambda s: (s >= 1.0 - 1e-9).astype(float))  # fmt: skip
    after = t >= 1.0 + h - 1e-9
    np.testing.assert_allclose(theta[t <= 1.0 + 1e-9], 0.0, atol=1e-9)
    np.testing.assert_allclose(theta[after], 0.5 * (t[after] - 1.0) ** 2 - h**2 / 2, atol=1e-9)


def test_fmi2_input_derivatives_give_the_input_its_taylor_course(integrator_fmu) -> None:
    """u = 1 with du/dt = 2 and d2u/dt2 = 6 at t = 0: over one step of 1 s, x' = u
    integrates to 1 + 1 + 1 = 3, and u has moved along its course to 1 + 2 + 3 = 6."""
    description = fmpy.read_model_description(integrator_fmu)
    assert description.coSimulation.canInterpolateInputs
    vr = {v.name: v.valueReference for v in description.modelVariables}
    unzipped = fmpy.extract(integrator_fmu)
    fmu = FMU2Slave(guid=description.guid, unzipDirectory=unzipped,
                    modelIdentifier=description.coSimulation.modelIdentifier)  # fmt: skip
    fmu.instantiate()
    fmu.setupExperiment(startTime=0.0)
    fmu.enterInitializationMode()
    fmu.exitInitializationMode()
    fmu.setReal([vr["u"]], [1.0])
    fmu.setRealInputDerivatives([vr["u"], vr["u"]], [1, 2], [2.0, 6.0])
    fmu.doStep(0.0, 1.0)
    x, u = fmu.getReal([vr["x"], vr["u"]])
    fmu.terminate()
    fmu.freeInstance()
    assert x == pytest.approx(3.0, abs=1e-10)
    assert u == pytest.approx(6.0, abs=1e-12)


def spinup_table(names: list[str], t: np.ndarray) -> np.ndarray:
    """Kane's spin-up (4 rad/s in 15 s) as rate ``names[0]`` and derivative ``names[1]``;
    every other name zero."""
    _, omega, alpha = kane_spinup(t, 4.0, 15.0)
    table = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in names])
    table["time"], table[names[0]], table[names[1]] = t, omega, alpha
    return table


@pytest.mark.slow
@pytest.mark.parametrize("kind", ["input", "input3d"])
def test_spinup_fed_as_inputs_matches_the_prescribed_one(fmu_cache_dir, kind: str) -> None:
    """exact 4 + 3 on Kane's beam, Radau5 at rtol 1e-8, 20 s at a 10 ms step through FMPy:
    the unit fed hub.omega and hub.alpha sampled at the communication points stays within
    1e-5 m (tip.v, peak about 0.05 m) of the unit that computes the same motion itself.
    Held inputs lag half a step: 4.7e-4 m."""
    solver = SolverSettings(method=SolverMethod.RADAU5, rtol=1e-8, atol=1e-8)
    modes = Modes(inplane=4, axial=3)

    def unit(hub: str) -> Path:
        model = build_model("exact", "kane1987", HubMotion(kind=hub), modes, outputs=("tip.v",))
        return build_fmu(model, cache_dir=fmu_cache_dir, solver=solver)

    h, stop = 0.01, 20.0
    prescribed = fmpy.simulate_fmu(unit("spinup"), stop_time=stop, output_interval=h,
                                   output=["tip.v"])  # fmt: skip
    t = np.arange(0.0, stop + h / 2, h)
    if kind == "input":
        names = ["hub.omega", "hub.alpha"]
    else:
        names = ["hub.omega[3]", "hub.alpha[3]"] + [
            f"hub.{n}[{i}]" for n in ("omega", "alpha", "accel") for i in (1, 2, 3)
            if not (n in ("omega", "alpha") and i == 3)
        ]  # fmt: skip
    driven = fmpy.simulate_fmu(unit(kind), stop_time=stop, output_interval=h,
                               input=spinup_table(names, t), output=["tip.v"])  # fmt: skip
    assert np.max(np.abs(prescribed["tip.v"])) > 1e-2  # the case deflects the beam
    assert np.max(np.abs(driven["tip.v"] - prescribed["tip.v"])) < 1e-5
