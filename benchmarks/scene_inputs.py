"""How a scene's input signal reaches a unit that holds its inputs over each step.

Kane's beam on a free hub (``kane_free_hub``: J = 40 kg·m², the rigid spin-up torque to
4 rad/s in 15 s, zero after), formulation ``kane`` with the scene's 4 in-plane and 4
axial modes and Radau IIA at rtol = atol = 1e-8, output every 0.01 s for 30 s, against the
converged reference of the same case (``load_converged("kane_free_hub")``, driven by the
continuous torque; estimated errors below 1e-8). Three ways to give the unit the torque:

- ``point samples``: the signal's value at each communication point, held over the step
  (what scenes fed before: half a step late);
- ``step averages``: the mean of the signal over each step (what scenes feed now);
- ``unit's own drive``: the unit computes the torque itself from its parameters at every
  solver stage (``[hub] drive = "spinup"``, what the shipped scene uses).

    python -m benchmarks scene_inputs        # writes benchmarks/results/scene_inputs.md

The errors are the largest differences over the run (hub rate and tip deflection), and
the hub-angle difference at 30 s.
"""

from __future__ import annotations

import os
import time
from dataclasses import replace

import numpy as np

from benchmarks.outputs import RESULTS_DIR
from fmubeam.fmu import build_fmu
from fmubeam.runtime.simulate import simulate
from fmubeam.runtime.timegrid import time_grid
from fmubeam.studies import metrics
from fmubeam.studies.reference import load_converged
from fmubeam.studies.scenes import Signal, load_scene

RESULTS = str(RESULTS_DIR)  # benchmarks.outputs: untracked unless --update-results


def main() -> None:
    reference = load_converged("kane_free_hub")
    shipped = load_scene("kane_free_hub").only(["kane"])
    torque = Signal(
        "spinup",
        (("Omega_s", 4.0), ("T_s", 15.0), ("derivative", 1), ("scale", 440.0)),
    )
    table_scene = replace(shipped, hub=replace(shipped.hub, drive="input"),
                          inputs={"hub.torque": torque})  # fmt: skip
    outputs = ["hub.theta", "hub.omega", "tip.v"]
    rows = []
    for label, scene, held in (
        ("point samples", table_scene, False),
        ("step averages", table_scene, True),
        ("unit's own drive", shipped, True),
    ):
        model = scene.model("kane")
        unit = build_fmu(model, solver=scene.solver)
        started = time.perf_counter()
        result = simulate(unit, stop_time=scene.stop_time, output_interval=scene.output_interval,
                          input=scene.input_table(model, held=held), output=outputs)  # fmt: skip
        seconds = time.perf_counter() - started
        t = result["time"]
        rows.append(
            (
                label,
                metrics.max_difference(t, result["hub.omega"], reference.t, reference.omega),
                abs(result["hub.theta"][-1] - np.interp(t[-1], reference.t, reference.theta)),
                metrics.max_difference(t, result["tip.v"], reference.t, reference.tip_v),
                seconds,
            )
        )
        print(rows[-1], flush=True)
    grid = time_grid(0.0, 30.0, 0.01)
    lines = [
        "# Scene inputs of a held-input unit: Kane's free hub against the converged reference",
        "",
        "Written by `benchmarks/scene_inputs.py` (see its docstring for the case): "
        f"{grid.size - 1} communication steps of 0.01 s; errors against "
        '`load_converged("kane_free_hub")`.',
        "",
        "| torque given as | max \\|Δ hub.omega\\| (rad/s) | \\|Δ hub.theta\\| at 30 s (rad) "
        "| max \\|Δ tip.v\\| (m) | run (s) |",
        "|---|---:|---:|---:|---:|",
    ]
    for label, rate, angle, tip, seconds in rows:
        lines.append(f"| {label} | {rate:.2e} | {angle:.2e} | {tip:.2e} | {seconds:.2f} |")
    lines += ["", f"Machine load while running (1-minute average): {os.getloadavg()[0]:.1f}.", ""]
    path = os.path.join(RESULTS, "scene_inputs.md")
    with open(path, "w", encoding="utf-8") as stream:
        stream.write("\n".join(lines))
    print(path)


if __name__ == "__main__":
    main()
