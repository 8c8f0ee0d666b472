"""Model Exchange against Co-Simulation: every formulation's unit under FMPy's defaults.

Each formulation is built as the unit of Kane's spin-up (Kane's beam, 4 rad/s in 15 s,
4 bending modes; the axial field with 1 rod mode, or 3 strain functions for the strain
basis of ``exact``, ``hanagud_sarkar`` and ``nonlinear``) in the forms a user builds:

- the Co-Simulation unit as shipped (the default build: the axial field, where there is
  one, as states, stiff, integrated by the unit's own implicit solver);
- the Model Exchange form: the axial field quasi-static (``axial_field = "quasi_static"``:
  solved inside every evaluation of the derivatives, no stiff states), or the default unit
  for a formulation without an axial field;
- the default unit's Model Exchange interface (the stiff form, for comparison).

The Model Exchange form also runs under an explicit solver: SciPy's ``solve_ivp``
(Dormand-Prince 5(4), ``RK45``) on FMPy's ``FMU2Model``, at the unit's DefaultExperiment
tolerance with absolute tolerances of that times the state nominals, as FMPy gives CVode
(its CPU time is mostly SciPy's Python step loop).

Each unit runs 30 s through FMPy's ``simulate_fmu`` with its default options (output
interval 30 s / 500; the unit's DefaultExperiment tolerance), as Co-Simulation (the unit's
own solver) and as Model Exchange (FMPy's CVode). The error is the largest |tip.v −
reference| at the output times against the converged reference (``load_converged
("kane_4")``, estimated errors below 1e-8 m); CPU is ``time.process_time`` of the
``simulate_fmu`` call, the shortest of three runs. The ratio is the Model Exchange form's
CPU over the Co-Simulation unit's.

    python -m benchmarks model_exchange # writes benchmarks/results/model_exchange.md
"""

from __future__ import annotations

import time
from ctypes import POINTER, c_double

import fmpy
import numpy as np
from fmpy.fmi2 import FMU2Model
from scipy.integrate import solve_ivp

from benchmarks.common import axial_modes_for
from benchmarks.outputs import RESULTS_DIR
from fmubeam.fmu import build_fmu
from fmubeam.model.assembly import build_model
from fmubeam.model.formulations.base import REGISTRY
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.studies.reference import load_converged

STOP = 30.0


Run = tuple[float, float | None, str]  # CPU (s), largest tip.v error (None: failed), why


def run(path: str, fmi_type: str, reference) -> Run:
    """CPU seconds (shortest of three runs), the largest tip.v error (None if it failed)
    and what went wrong."""
    best, error = np.inf, None
    for _ in range(3):
        started = time.process_time()
        try:
            result = fmpy.simulate_fmu(path, stop_time=STOP, fmi_type=fmi_type, output=["tip.v"])
        except Exception as failure:  # FMPy raises plain Exceptions
            # CVode's message ends with what went wrong (after the file it was raised in)
            why = str(failure).splitlines()[0].rsplit(": ", 1)[-1]
            return time.process_time() - started, None, why[:80]
        best = min(best, time.process_time() - started)
        if result["time"][-1] < STOP - 1e-9:
            return best, None, f"stopped at t = {result['time'][-1]:.3g} s"
        exact = np.interp(result["time"], reference.t, reference.tip_v)
        error = float(np.max(np.abs(result["tip.v"] - exact)))
    return best, error, ""


def explicit_run(path: str, reference) -> tuple[Run, int]:
    """The Model Exchange interface of ``path`` under solve_ivp's RK45 (module text): CPU,
    largest tip.v error at FMPy's default output times, and the right-hand sides taken."""
    description = fmpy.read_model_description(path)
    unit = FMU2Model(
        guid=description.guid,
        unzipDirectory=fmpy.extract(path),
        modelIdentifier=description.modelExchange.modelIdentifier,
        instanceName="explicit",
    )
    tolerance = float(description.defaultExperiment.tolerance)
    tip = next(v.valueReference for v in description.modelVariables if v.name == "tip.v")
    started = time.process_time()
    unit.instantiate()
    unit.setupExperiment(tolerance=tolerance, startTime=0.0)
    unit.enterInitializationMode()
    unit.exitInitializationMode()
    unit.enterContinuousTimeMode()
    n = description.numberOfContinuousStates
    x0, nominals, state, rates = (np.zeros(n) for _ in range(4))
    pointer = {id(a): a.ctypes.data_as(POINTER(c_double)) for a in (x0, nominals, state, rates)}
    unit.getContinuousStates(pointer[id(x0)], n)
    unit.getNominalsOfContinuousStates(pointer[id(nominals)], n)

    def set_state(t: float, x: np.ndarray) -> None:
        unit.setTime(t)
        state[:] = x
        unit.setContinuousStates(pointer[id(state)], n)

    def derivatives(t: float, x: np.ndarray) -> np.ndarray:
        set_state(t, x)
        unit.getDerivatives(pointer[id(rates)], n)
        return rates.copy()

    grid = np.linspace(0.0, STOP, 501)
    solution = solve_ivp(derivatives, (0.0, STOP), x0, method="RK45", t_eval=grid,
                         rtol=tolerance, atol=tolerance * nominals)  # fmt: skip
    tip_v = []
    for t, x in zip(solution.t, solution.y.T, strict=True):
        set_state(t, x)
        tip_v.append(unit.getReal([tip])[0])
    cpu = time.process_time() - started
    unit.terminate()
    unit.freeInstance()
    if not solution.success or solution.t[-1] < STOP - 1e-9:
        return (cpu, None, solution.message[:80]), solution.nfev
    exact = np.interp(solution.t, reference.t, reference.tip_v)
    return (cpu, float(np.max(np.abs(np.array(tip_v) - exact))), ""), solution.nfev


def unit(key: str, field: str) -> str:
    """The unit of Kane's spin-up of formulation ``key`` with the axial field ``field``."""
    modes = Modes(inplane=4, axial=axial_modes_for(key), axial_field=field)
    model = build_model(key, "kane1987", HubMotion(kind="spinup"), modes, outputs=("tip.v",))
    return str(build_fmu(model))


def error_text(outcome: Run) -> str:
    return f"{outcome[1]:.2e}" if outcome[1] is not None else f"failed: {outcome[2]}"


def main() -> None:
    reference = load_converged("kane_4")
    rows = []
    for key, formulation in REGISTRY.items():
        shipped = unit(key, "auto")
        exchange = unit(key, "quasi_static") if formulation.has_axial_field else shipped
        cs = run(shipped, "CoSimulation", reference)
        me = run(exchange, "ModelExchange", reference)
        stiff = run(shipped, "ModelExchange", reference) if formulation.has_axial_field else None
        explicit, evaluations = explicit_run(exchange, reference)
        tolerance = float(fmpy.read_model_description(exchange).defaultExperiment.tolerance)
        form = "quasi-static axial field" if formulation.has_axial_field else "no axial field"
        rows.append((key, form, tolerance, cs, me, stiff, explicit, evaluations))
        print(rows[-1], flush=True)

    lines = [
        "# Model Exchange (FMPy's CVode, defaults) against Co-Simulation (the unit's solver)",
        "",
        "Written by `benchmarks/model_exchange.py` (see its docstring for the case): Kane's "
        "spin-up, 30 s, FMPy's default options; errors of tip.v against the converged "
        "reference. CS: the unit as shipped (axial field as states); ME: the Model Exchange "
        "form (its DefaultExperiment tolerance given), under CVode and under SciPy's RK45 "
        "(f: right-hand sides); last column: the shipped unit's own Model Exchange "
        "interface (stiff axial states) under CVode.",
        "",
        "| formulation | ME form | ME tolerance | CS CPU (s) | CS error (m) | ME CPU (s) "
        "| ME error (m) | ME / CS CPU | ME form, RK45: CPU (s), error (m), f "
        "| stiff form in ME: CPU (s), error (m) |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for key, form, tolerance, cs, me, stiff, explicit, evaluations in rows:
        ratio = f"{me[0] / cs[0]:.1f}" if me[1] is not None and cs[1] is not None else "–"
        other = "same unit" if stiff is None else f"{stiff[0]:.3f}, {error_text(stiff)}"
        rk45 = f"{explicit[0]:.2f}, {error_text(explicit)}, {evaluations}"
        lines.append(f"| {key} | {form} | {tolerance:g} | {cs[0]:.3f} | {error_text(cs)} | "
                     f"{me[0]:.3f} | {error_text(me)} | {ratio} | {rk45} | {other} |")  # fmt: skip
    (RESULTS_DIR / "model_exchange.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
