"""What a communication step costs through an FMI 2.0 and an FMI 3.0 unit of one model.

    python -m benchmarks fmi_versions            # about a minute on 2 cores
    python -m benchmarks fmi_versions --steps 10000 --repeats 2   # to check the script

The same model (x' = -a x, one state, so that the FMI layer rather than the model
dominates; and Kane's spin-up beam with 2 in-plane and 1 axial mode) is built as both
versions and run by ``fmubeam.runtime.UnitRunner`` in Co-Simulation with RK4, one solver
step per communication step, for ``--steps`` steps; the best of ``--repeats`` runs is
reported as the wall time per communication step (get outputs + do step), with the CPU
time and the load average so that a busy machine can be told from a slow unit.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import casadi as ca

from fmubeam.fmu import SolverMethod, SolverSettings, build_fmu
from fmubeam.model.contract import Model, Variable
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.scenes import load_scene


def decay_model() -> Model:
    """x' = -a x: one state, one output, one parameter."""
    x, p = ca.MX.sym("x", 1), ca.MX.sym("p", 1)
    return Model(
        name="decay",
        description="exponential decay",
        t=ca.MX.sym("t"),
        x=x,
        u=ca.MX.sym("u", 0),
        p=p,
        xdot=-p[0] * x,
        y=ca.vertcat(2 * x),
        states=(Variable("x", 1.0),),
        inputs=(),
        parameters=(Variable("a", 1e-3, "1/s", variability="tunable"),),
        outputs=(Variable("y"),),
        stop_time=1.0,
        output_interval=0.1,
    )


def per_step(path: Path, output: str, steps: int, repeats: int) -> tuple[float, float]:
    """Best wall and CPU time per communication step over ``repeats`` runs."""
    best_wall = best_cpu = float("inf")
    with UnitRunner(path) as unit:
        for _ in range(repeats):
            wall, cpu = time.perf_counter(), time.process_time()
            unit.simulate(stop_time=steps * 1e-3, output_interval=1e-3, output=[output])
            best_wall = min(best_wall, (time.perf_counter() - wall) / steps)
            best_cpu = min(best_cpu, (time.process_time() - cpu) / steps)
    return best_wall, best_cpu


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--steps", type=int, default=100_000)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    rk4 = SolverSettings(method=SolverMethod.RK4, step=0.0, substeps=1)
    scene = replace(load_scene("kane_spinup"), modes=Modes(inplane=2, axial=1))
    cases = (("decay, 1 state", decay_model(), "y"),
             ("kane, 2 + 1 modes", scene.model("kane"), "tip.v"))  # fmt: skip
    print(f"load average at the start: {os.getloadavg()[0]:.1f}")
    with tempfile.TemporaryDirectory() as cache:
        for label, model, output in cases:
            for version in (2, 3):
                path = build_fmu(model, cache_dir=Path(cache), solver=rk4, fmi_version=version)
                wall, cpu = per_step(path, output, args.steps, args.repeats)
                print(f"{label}, FMI {version}.0: {wall * 1e6:.2f} µs wall, "
                      f"{cpu * 1e6:.2f} µs CPU per communication step")  # fmt: skip
    print(f"load average at the end: {os.getloadavg()[0]:.1f}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
