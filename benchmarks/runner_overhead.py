"""What fmubeam's own runners cost per communication step above the pure C loop.

    python -m benchmarks runner_overhead            # 30 s runs, output every 10 ms
    python -m benchmarks runner_overhead --quick    # 10 s runs

The same unit (Kane's beam, ``vigneron``, 4 in-plane modes, RK4 with one substep per
10 ms: a cheap step, so that the runner's own cost shows) is run

- by the C driver of ``benchmarks/common.py`` (``fmi2DoStep`` and ``fmi2GetReal`` in a C
  loop: the pure C cost),
- by ``fmubeam.simulate`` on a reused instance (``UnitRunner.simulate``),
- by the batch worker (``UnitSession.run``, what every run of a sweep costs: the run loop,
  the block checks of the outputs, the summary values),
- by the co-simulation master (``CoSimulation.run``, Gauss-Seidel, constant extrapolation;
  loading the units is not timed) on the spin-up system of a rigid bus and one appendage,
  against the C loops of its two units (their inputs set at every step, as the master
  does).

Times are thread CPU times (what other load on the machine inflates least), shortest of
``--repeats``; the cost above C is (runner − C) / communication steps (for the master:
per unit step). Prints the table with the ratio runner / C and writes
``results/runner_overhead.{csv,md}`` (``--python-loops``: the runners' Python loops, which
run where no C compiler is, ``results/runner_overhead_python.*``).
"""

from __future__ import annotations

import argparse
import csv
import math
import os
import time

import numpy as np

from benchmarks.common import RESULTS_DIR, CUnit
from fmubeam.fmu import build_fmu
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.runtime.stepper import PYTHON_LOOPS_ENV
from fmubeam.studies.batch.executors import UnitSession
from fmubeam.studies.batch.plan import RunSettings
from fmubeam.studies.cosim.master import CoSimulation
from fmubeam.studies.spacecraft.systems import build_units, spinup_system

INTERVAL = 0.01
RK4 = SolverSettings(method=SolverMethod.RK4, substeps=1, step=0.0)
OUTPUTS = ["tip.v", "hub.torque"]


def best_cpu(call, repeats: int) -> float:
    best = math.inf
    for _ in range(repeats):
        started = time.thread_time()
        call()
        best = min(best, time.thread_time() - started)
    return best


def single_unit_rows(stop_time: float, repeats: int) -> list[dict]:
    model = build_model("vigneron", "kane1987", HubMotion(kind="spinup"), Modes(inplane=4),
                        outputs=OUTPUTS)  # fmt: skip
    path = build_fmu(model, solver=RK4)
    steps = round(stop_time / INTERVAL)
    c_run = CUnit.load(path).run({}, stop_time, INTERVAL, outputs=OUTPUTS, repeats=repeats)
    assert c_run.ok, c_run.message
    rows = [{"runner": "C loop", "steps": steps, "cpu_s": c_run.cpu_seconds}]
    with UnitRunner(path) as runner:
        result = runner.simulate(stop_time=stop_time, output_interval=INTERVAL, output=OUTPUTS)
        np.testing.assert_allclose(result["tip.v"], c_run.outputs["tip.v"], rtol=0, atol=1e-12)
        cpu = best_cpu(lambda: runner.simulate(stop_time=stop_time, output_interval=INTERVAL,
                                               output=OUTPUTS), repeats)  # fmt: skip
    rows.append({"runner": "simulate (UnitRunner)", "steps": steps, "cpu_s": cpu})
    session = UnitSession(path)
    settings = RunSettings(stop_time=stop_time, output_interval=INTERVAL)
    try:
        assert session.run({}, settings)["status"] == "ok"
        cpu = best_cpu(lambda: session.run({}, settings), repeats)
    finally:
        session.close()
    rows.append({"runner": "batch worker (UnitSession.run)", "steps": steps, "cpu_s": cpu})
    for row in rows:
        row["c_cpu_s"] = c_run.cpu_seconds
    return rows


def cosimulation_rows(stop_time: float, repeats: int) -> list[dict]:
    units = build_units(appendages=1, solver=RK4)
    system = spinup_system(units, stop_time=stop_time, step_size=INTERVAL)
    steps = round(stop_time / INTERVAL)

    def run() -> tuple[np.ndarray, float]:
        """One run and the CPU time of ``run`` alone (loading the units is not a step)."""
        with CoSimulation(system) as master:
            started = time.thread_time()
            result = master.run(method="gauss-seidel", extrapolation="constant")
            return result, time.thread_time() - started

    result, cpu = run()
    cpu = min(cpu, *(run()[1] for _ in range(repeats - 1)))
    # the two units alone in C, their inputs taken from the co-simulation's own record
    bus = CUnit.load(system.units["bus"])
    appendage = CUnit.load(system.units["appendage_a"])
    bus_inputs = {"appendage[1].moment": result["appendage_a.root.moment[3]"][:-1]}
    appendage_inputs = {"hub.omega": result["bus.bus.omega"][:-1],
                        "hub.alpha": result["bus.bus.alpha"][:-1]}  # fmt: skip
    start = system.start_values.get("bus", {})
    c_bus = bus.run(start, stop_time, INTERVAL, outputs=["bus.omega", "bus.alpha"],
                    inputs=bus_inputs, repeats=repeats)  # fmt: skip
    c_appendage = appendage.run({}, stop_time, INTERVAL, outputs=["root.moment[3]"],
                                inputs=appendage_inputs, repeats=repeats)  # fmt: skip
    assert c_bus.ok and c_appendage.ok, (c_bus.message, c_appendage.message)
    c_cpu = c_bus.cpu_seconds + c_appendage.cpu_seconds
    return [
        {"runner": "C loops of bus + appendage", "steps": 2 * steps, "cpu_s": c_cpu,
         "c_cpu_s": c_cpu},
        {"runner": "co-simulation master (Gauss-Seidel)", "steps": 2 * steps, "cpu_s": cpu,
         "c_cpu_s": c_cpu},
    ]  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="10 s runs")
    parser.add_argument("--repeats", type=int, default=7, help="repeats (shortest counts)")
    parser.add_argument("--python-loops", action="store_true",
                        help="the runners' Python loops instead of their C loops")  # fmt: skip
    args = parser.parse_args()
    if args.python_loops:
        os.environ[PYTHON_LOOPS_ENV] = "1"
    stop_time = 10.0 if args.quick else 30.0
    rows = single_unit_rows(stop_time, args.repeats) + cosimulation_rows(stop_time, args.repeats)
    for row in rows:
        row["above_c_us_per_step"] = (row["cpu_s"] - row["c_cpu_s"]) / row["steps"] * 1e6
        row["ratio_to_c"] = row["cpu_s"] / row["c_cpu_s"]
    load = os.getloadavg()
    lines = [
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {stop_time:g} s runs, "
        f"output every {INTERVAL:g} s, thread CPU, shortest of {args.repeats}; load average "
        f"{load[0]:.1f} at the end; "
        f"{'Python' if os.environ.get(PYTHON_LOOPS_ENV) else 'C'} stepping loops.",
        "",
        "| runner | steps | CPU (ms) | C loop (ms) | above C (µs per step) | runner / C |",
        "|---|---:|---:|---:|---:|---:|",
    ]
    for row in rows:
        lines.append(
            f"| {row['runner']} | {row['steps']} | {row['cpu_s'] * 1e3:.2f} | "
            f"{row['c_cpu_s'] * 1e3:.2f} | {row['above_c_us_per_step']:.2f} | "
            f"{row['ratio_to_c']:.2f} |"
        )
    text = "\n".join(lines) + "\n"
    print(text)
    name = "runner_overhead" + ("_python" if args.python_loops else "")
    name += "_quick" if args.quick else ""
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    (RESULTS_DIR / f"{name}.md").write_text(text)
    with (RESULTS_DIR / f"{name}.csv").open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)


if __name__ == "__main__":
    main()
