"""Cost of Radau5 with and without keeping its work across communication steps.

Wu & Haug's spin-up (the shipped scene ``wu_haug_spinup``: 30 s, output every 10 ms, Radau5 at
rtol = atol = 1e-8) for ``kane`` with 4 in-plane + 1 axial modes and ``nonlinear`` with
4 + 4. Each unit runs with ``solver.reuse = 0`` (the solver restarts at every communication
step: new Jacobian, new factorisations, no predictor, steps end at the communication
point), ``solver.reuse = 1`` (Jacobian, factorisations, step size and predictor kept;
steps pass communication points, which are interpolated from the collocation
polynomial), and ``solver.reuse = 1`` at a tighter tolerance (to compare at about the
error of the run without reuse). For each it reports:

- the solver statistics of one run, summed from the unit's ``logSolver`` messages;
- the CPU time of the pure C loop (``benchmarks/common.py``'s driver) and of a whole run
  through FMPy with a reused instance, shortest of ``--repeats``;
- the largest difference of ``tip.v`` and ``tip.u`` from the same unit run at
  rtol = atol = 1e-12 without reuse, on the 10 ms grid.

A unit built without ``solver.reuse`` (an older wrapper) is run once, labelled
``baseline``. Writes ``results/solver_reuse.csv`` and ``results/solver_reuse.md``.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import os
import platform
import re
import shutil
import time
from pathlib import Path

import fmpy
import numpy as np
from fmpy.fmi2 import (
    FMU2Slave,
    fmi2CallbackAllocateMemoryTYPE,
    fmi2CallbackFreeMemoryTYPE,
    fmi2CallbackFunctions,
    fmi2CallbackLoggerTYPE,
)

from benchmarks.common import RESULTS_DIR, CUnit, time_fmpy, write_markdown_table
from fmubeam.fmu import build_fmu
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.scenes import load_scene

SCENE = "wu_haug_spinup"
# formulation, axial modes, a tighter tolerance at which the run with reuse has about the
# error of the run without (nonlinear 4 + 4: Newton often fails below about 3e-9 and the
# run takes 10^5 steps at 1e-9, with or without reuse)
CASES = (("kane", 1, 1e-10), ("nonlinear", 4, 3e-9))
STATISTICS = re.compile(
    r"(\d+) steps, (\d+) rejected, (\d+) f, (\d+) J, (\d+) LU"
)  # one logSolver line per fmi2DoStep
OUTPUTS = ("tip.v", "tip.u")


def scene_unit(formulation: str, axial: int) -> tuple[Path, dict[str, float], float, float]:
    """The scene's unit of one formulation with ``axial`` axial modes, its start values,
    stop time and output interval."""
    scene = load_scene(SCENE).only([formulation])
    scene = dataclasses.replace(scene, modes=dataclasses.replace(scene.modes, axial=axial))
    model = scene.model(formulation)
    path = build_fmu(model, solver=scene.solver)
    return path, scene.start_values_for(model), scene.stop_time, scene.output_interval


def solver_statistics(
    path: Path, start_values: dict[str, float], stop_time: float, interval: float
) -> dict[str, int]:
    """Steps, rejected steps, rhs calls, Jacobians and LU pairs of one run, summed from the
    logSolver message of every communication step."""
    directory = fmpy.extract(str(path))
    description = fmpy.read_model_description(directory)
    vr = {v.name: (v.valueReference, v.type) for v in description.modelVariables}
    totals = dict.fromkeys(("steps", "rejected", "f", "J", "LU"), 0)

    def logger(environment, name, status, category, message) -> None:
        text = message.decode()
        found = STATISTICS.search(text)
        if category.decode() == "logSolver" and found and text.startswith("fmi2DoStep"):
            for key, value in zip(totals, found.groups(), strict=True):
                totals[key] += int(value)

    callbacks = fmi2CallbackFunctions()
    callbacks.logger = fmi2CallbackLoggerTYPE(logger)
    callbacks.allocateMemory = fmi2CallbackAllocateMemoryTYPE(fmpy.calloc)
    callbacks.freeMemory = fmi2CallbackFreeMemoryTYPE(fmpy.free)
    unit = FMU2Slave(
        guid=description.guid,
        unzipDirectory=directory,
        modelIdentifier=description.coSimulation.modelIdentifier,
        instanceName="statistics",
    )
    unit.instantiate(callbacks=callbacks)
    unit.setDebugLogging(True, ["logSolver"])
    for name, value in start_values.items():
        reference, kind = vr[name]
        if kind == "Integer":
            unit.setInteger([reference], [int(value)])
        else:
            unit.setReal([reference], [float(value)])
    unit.setupExperiment(startTime=0.0, stopTime=stop_time)
    unit.enterInitializationMode()
    unit.exitInitializationMode()
    steps = round(stop_time / interval)
    for k in range(steps):
        unit.doStep(k * interval, interval)
    unit.terminate()
    unit.freeInstance()
    shutil.rmtree(directory, ignore_errors=True)
    return totals


def run_case(formulation: str, axial: int, tighter_tolerance: float, repeats: int) -> list[dict]:
    path, start_values, stop_time, interval = scene_unit(formulation, axial)
    c_unit = CUnit.load(path)
    has_reuse = "solver.reuse" in c_unit.value_references
    tight = {**start_values, "solver.rtol": 1e-12, "solver.atol": 1e-12}
    if has_reuse:
        tight["solver.reuse"] = 0
    reference = c_unit.run(tight, stop_time, interval, outputs=OUTPUTS)
    if not reference.ok:
        raise RuntimeError(f"{formulation}: the tight run failed: {reference.message}")
    tighter = {
        "solver.reuse": 1,
        "solver.rtol": tighter_tolerance,
        "solver.atol": tighter_tolerance,
    }
    settings = [
        ("off", {"solver.reuse": 0}),
        ("on", {"solver.reuse": 1}),
        (f"on, rtol {tighter_tolerance:g}", tighter),
    ]
    rows = []
    with UnitRunner(path) as runner:
        for label, extra in settings if has_reuse else [("baseline", {})]:
            values = {**start_values, **extra}
            c_run = c_unit.run(values, stop_time, interval, outputs=OUTPUTS, repeats=repeats)
            if not c_run.ok:
                raise RuntimeError(f"{formulation} reuse {label}: {c_run.message}")
            _, fmpy_cpu, _, failure = time_fmpy(
                runner, values, stop_time, interval, output=OUTPUTS, repeats=repeats
            )
            if failure:
                raise RuntimeError(f"{formulation} reuse {label} through FMPy: {failure}")
            statistics = solver_statistics(path, values, stop_time, interval)
            errors = {
                name: float(np.max(np.abs(c_run.outputs[name] - reference.outputs[name])))
                for name in OUTPUTS
            }
            rows.append(
                {
                    "unit": f"{formulation} 4 + {axial}",
                    "reuse": label,
                    "communication_steps": round(stop_time / interval),
                    **statistics,
                    "c_loop_ms": 1e3 * c_run.cpu_seconds,
                    "fmpy_ms": 1e3 * fmpy_cpu,
                    "tip_v_error_m": errors["tip.v"],
                    "tip_u_error_m": errors["tip.u"],
                }
            )
            print(rows[-1], flush=True)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timing repeats (shortest kept)")
    parser.add_argument("--suffix", default="", help="appended to the result file names")
    arguments = parser.parse_args()
    load_start = os.getloadavg()
    started = time.time()
    rows = [row for case in CASES for row in run_case(*case, arguments.repeats)]
    load_end = os.getloadavg()
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    stem = RESULTS_DIR / f"solver_reuse{arguments.suffix}"
    with open(stem.with_suffix(".csv"), "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    columns = list(rows[0])
    formats = {"c_loop_ms": ".1f", "fmpy_ms": ".1f", "tip_v_error_m": ".1e", "tip_u_error_m": ".1e"}
    header = (
        f"Machine: {platform.platform()}, {os.cpu_count()} cores, Python "
        f"{platform.python_version()}; {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime(started))}"
        f"; 1-minute load average {load_start[0]:.1f} at the start, {load_end[0]:.1f} at the end."
        f"\nTimes: CPU time of this thread, shortest of {arguments.repeats} runs.\n\n"
    )
    stem.with_suffix(".md").write_text(header + write_markdown_table(rows, columns, formats))
    print(stem.with_suffix(".md").read_text())


if __name__ == "__main__":
    main()
