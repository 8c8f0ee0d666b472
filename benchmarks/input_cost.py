"""Inputs as cheap and as accurate as a prescribed motion: Kane's spin-up fed as inputs.

``exact`` with 4 bending functions and 3 strain functions on Kane's beam, Radau IIA at
rtol = atol = 1e-8, 20 s, output every 0.01 s, run through FMPy's ``simulate_fmu`` two ways:

- ``prescribed``: hub kind ``spinup`` (the unit computes Kane's ω(t), ω̇(t) itself);
- ``input``: hub kind ``input`` fed ``hub.omega`` and ``hub.alpha`` sampled at the
  communication points (``simulate_fmu(input=...)``), and the same with hub kind
  ``input3d`` (``hub.omega[3]``, ``hub.alpha[3]``; the other seven inputs zero);
  with FMI 2.0 input derivatives (``set_input_derivatives=True``) too where FMPy can set
  them (its buffer holds nine: ``input3d`` only).

CPU time is the shortest of three runs (``time.process_time``: what other load on the
machine cannot inflate); the difference is the largest |Δ tip.v| against the prescribed run.
Each run is timed twice: through FMPy (whose Python loop, and for inputs its
interpolation of the table at every step, is part of the cost) and in fmubeam's own C loop
(``UnitRunner``: the unit's cost alone, the same input table), side by side.

    python -m benchmarks input_cost # writes benchmarks/results/input_cost.md
"""

from __future__ import annotations

import os
import time

import fmpy
import numpy as np

from benchmarks.outputs import RESULTS_DIR
from fmubeam.fmu import build_fmu
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion, kane_spinup
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner

STOP, INTERVAL, REPEATS = 20.0, 0.01, 3
SOLVER = SolverSettings(method=SolverMethod.RADAU5, rtol=1e-8, atol=1e-8)
MODES = Modes(inplane=4, axial=3)


def unit(kind: str) -> str:
    """The cached unit of ``exact`` 4 + 3 on Kane's beam with hub kind ``kind``."""
    model = build_model("exact", "kane1987", HubMotion(kind=kind), MODES, outputs=("tip.v",))
    return str(build_fmu(model, solver=SOLVER))


def spinup_signal(kind: str) -> np.ndarray:
    """Kane's ω and ω̇ at the communication points, as FMPy's input table for ``kind``."""
    t = np.arange(0.0, STOP + INTERVAL / 2, INTERVAL)
    _, omega, alpha = kane_spinup(t, 4.0, 15.0)
    if kind == "input":
        columns = {"hub.omega": omega, "hub.alpha": alpha}
    else:
        zero = np.zeros_like(t)
        columns = {f"hub.{name}[{i}]": zero for name in ("omega", "alpha", "accel")
                   for i in (1, 2, 3)}  # fmt: skip
        columns["hub.omega[3]"], columns["hub.alpha[3]"] = omega, alpha
    table = np.zeros(t.size, dtype=[("time", float)] + [(n, float) for n in columns])
    table["time"] = t
    for name, values in columns.items():
        table[name] = values
    return table


def run(path: str, **options) -> tuple[np.ndarray, float]:
    """tip.v of the shortest of REPEATS runs and its CPU seconds."""
    best, result = np.inf, None
    for _ in range(REPEATS):
        started = time.process_time()
        result = fmpy.simulate_fmu(path, stop_time=STOP, output_interval=INTERVAL,
                                   output=["tip.v"], **options)  # fmt: skip
        best = min(best, time.process_time() - started)
    return result["tip.v"], best


def run_loop(path: str, **options) -> float:
    """CPU seconds of the shortest of REPEATS runs in fmubeam's C loop."""
    best = np.inf
    with UnitRunner(path) as runner:
        for _ in range(REPEATS):
            started = time.process_time()
            runner.simulate(stop_time=STOP, output_interval=INTERVAL, **options)
            best = min(best, time.process_time() - started)
    return best


def cell(value: float, spec: str) -> str:
    """A table cell: the value, or – where it was not measured (FMPy-only options)."""
    return "–" if np.isnan(value) else format(value, spec)


def main() -> None:
    reference, reference_cpu = run(unit("spinup"))
    reference_loop = run_loop(unit("spinup"))
    rows = [("prescribed (spinup)", "", reference_cpu, 1.0, reference_loop, 1.0, 0.0)]
    for kind in ("input", "input3d"):
        path = unit(kind)
        variants = [("sampled", {})]
        if kind == "input3d":
            variants.append(("sampled + input derivatives", {"set_input_derivatives": True}))
        loop = run_loop(path, input=spinup_signal(kind))
        for label, options in variants:
            tip_v, cpu = run(path, input=spinup_signal(kind), **options)
            difference = float(np.max(np.abs(tip_v - reference)))
            in_loop = (loop, loop / reference_loop) if not options else (np.nan, np.nan)
            rows.append((kind, label, cpu, cpu / reference_cpu, *in_loop, difference))
            print(rows[-1], flush=True)
    lines = [
        "# Inputs against the prescribed motion: Kane's spin-up through FMPy",
        "",
        "Written by `benchmarks/input_cost.py` (see its docstring for the case): `exact` "
        "4 + 3, Radau5 rtol 1e-8, 20 s, communication step 0.01 s.",
        "",
        f"Load average {os.getloadavg()[0]:.1f} at the end.",
        "",
        "| hub kind | inputs | FMPy CPU (s) | FMPy CPU / prescribed | C loop CPU (s) "
        "| C loop CPU / prescribed | max \\|Δ tip.v\\| (m) |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [f"| {k} | {how} | {cpu:.4f} | {ratio:.2f} | {cell(loop, '.4f')} "
              f"| {cell(loop_ratio, '.2f')} | {diff:.2e} |"
              for k, how, cpu, ratio, loop, loop_ratio, diff in rows]  # fmt: skip
    (RESULTS_DIR / "input_cost.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
