"""Model Exchange against Co-Simulation: every formulation's unit under FMPy's defaults.

Each formulation is built as the unit of Kane's spin-up (Kane's beam, 4 rad/s in 15 s,
4 bending modes; the axial field with 1 rod mode, or 3 strain functions for the strain
basis of ``exact``, ``hanagud_sarkar`` and ``nonlinear``) in two forms where it has an axial
field: as its default (axial coordinates as states: stiff) and with the axial field
quasi-static (``axial_field = "quasi_static"``: algebraic unknowns solved inside the unit,
no stiff states). Each unit runs 30 s through FMPy's ``simulate_fmu`` with its default
options (output interval 30 s / 500), as Co-Simulation (the unit's own solver and
settings) and as Model Exchange (FMPy's CVode, its defaults). The error is the largest
|tip.v − reference| at the output times against the converged reference
(``load_converged("kane_4")``, estimated errors below 1e-8 m); CPU is ``time.process_time``
of the ``simulate_fmu`` call, the shorter of two runs.

    python -m benchmarks model_exchange # writes benchmarks/results/model_exchange.md
"""

from __future__ import annotations

import time

import fmpy
import numpy as np

from benchmarks.common import axial_modes_for
from benchmarks.outputs import RESULTS_DIR
from fmubeam.fmu import build_fmu
from fmubeam.model.assembly import build_model
from fmubeam.model.formulations.base import REGISTRY
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.studies.reference import load_converged

STOP = 30.0


def run(path: str, fmi_type: str, reference) -> tuple[float, float | None, str]:
    """CPU seconds (shorter of two runs), the largest tip.v error (None if it failed) and
    what went wrong."""
    best, error, problem = np.inf, None, ""
    for _ in range(2):
        started = time.process_time()
        try:
            result = fmpy.simulate_fmu(path, stop_time=STOP, fmi_type=fmi_type, output=["tip.v"])
        except Exception as failure:  # FMPy raises plain Exceptions
            return time.process_time() - started, None, str(failure).splitlines()[0][:80]
        best = min(best, time.process_time() - started)
        if result["time"][-1] < STOP - 1e-9:
            return best, None, f"stopped at t = {result['time'][-1]:.3g} s"
        exact = np.interp(result["time"], reference.t, reference.tip_v)
        error = float(np.max(np.abs(result["tip.v"] - exact)))
    return best, error, problem


def main() -> None:
    reference = load_converged("kane_4")
    rows = []
    for key, formulation in REGISTRY.items():
        fields = ["auto", "quasi_static"] if formulation.has_axial_field else ["auto"]
        for field in fields:
            modes = Modes(inplane=4, axial=axial_modes_for(key), axial_field=field)
            model = build_model(key, "kane1987", HubMotion(kind="spinup"), modes,
                                outputs=("tip.v",))  # fmt: skip
            path = str(build_fmu(model))
            cs = run(path, "CoSimulation", reference)
            me = run(path, "ModelExchange", reference)
            label = "states" if field == "auto" and formulation.has_axial_field else field
            label = label if formulation.has_axial_field else "none"
            rows.append((key, label, len(model.states), cs, me))
            print(rows[-1], flush=True)

    def error_text(run: tuple[float, float | None, str]) -> str:
        return f"{run[1]:.2e}" if run[1] is not None else f"failed: {run[2]}"

    lines = [
        "# Model Exchange (FMPy's CVode, defaults) against Co-Simulation (the unit's solver)",
        "",
        "Written by `benchmarks/model_exchange.py` (see its docstring for the case): Kane's "
        "spin-up, 30 s, FMPy's default options; errors of tip.v against the converged "
        "reference.",
        "",
        "| formulation | axial field | states | CS CPU (s) | CS error (m) | ME CPU (s) "
        "| ME error (m) | ME / CS CPU |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for key, label, states, cs, me in rows:
        ratio = f"{me[0] / cs[0]:.1f}" if me[1] is not None and cs[1] is not None else "–"
        lines.append(f"| {key} | {label} | {states} | {cs[0]:.3f} | {error_text(cs)} | "
                     f"{me[0]:.3f} | {error_text(me)} | {ratio} |")  # fmt: skip
    (RESULTS_DIR / "model_exchange.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
