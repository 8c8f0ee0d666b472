"""Run time and error of `exact` against its number of bending functions.

`exact` with N bending functions (N = 2 … 24) and 3 axial strain functions, built as
shipped (the solver its defaults choose: Radau IIA at rtol 1e-6 for these stiff units),
run for 30 s with outputs every 0.01 s in fmubeam's own loop (``UnitRunner``) on two of
the converged benchmark cases, Kane's beam spun up to 4 rad/s (``kane_4``) and Wu & Haug's
to 10 rad/s (``wu_haug_10``), both along Kane's profile (T_s = 15 s). Per unit and case:
the run's CPU time (``time.process_time``, the least of five runs, so other load on the
machine inflates it less), the unit's solver counts (steps, right-hand sides, Jacobians,
LU factorisations, from its ``logSolver`` messages) and the largest |tip.v error| against
the converged reference (the model's error and the solver's together).

    python -m benchmarks functions_cost   # writes functions_cost.csv/.md, functions_cost.png
"""

from __future__ import annotations

import csv
import os
import re
import time

import matplotlib
import numpy as np

from benchmarks.outputs import DOCS_DIR, RESULTS_DIR, machine
from fmubeam.fmu import build_fmu
from fmubeam.model.assembly import build_model
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.reference.converged import CASES, load_converged

matplotlib.use("Agg")
import matplotlib.pyplot as plt

FUNCTIONS = (2, 4, 6, 8, 12, 16, 20, 24)
STRAIN_FUNCTIONS = 3
CASE_NAMES = ("kane_4", "wu_haug_10")
REPEATS = 5
COUNTS = re.compile(r"(\d+) steps, (\d+) rejected, (\d+) f, (\d+) J, (\d+) LU")
FIELDS = ("case", "functions", "states", "cpu_s", "steps", "rejected", "rhs", "jacobians",
          "factorizations", "error_m")  # fmt: skip


def measure(case: str, functions: int) -> dict[str, float | int | str]:
    """One unit on one case: CPU, solver counts and error (module docstring)."""
    spec = CASES[case]
    modes = Modes(inplane=functions, axial=STRAIN_FUNCTIONS)
    model = build_model("exact", spec.beam_preset, spec.hub, modes, outputs=["tip.v"])
    reference = load_converged(case)
    with UnitRunner(str(build_fmu(model)), logging_on=True, keep_log=None) as runner:
        runner.fmu.setDebugLogging(True, ["logSolver"])
        result = runner.simulate(stop_time=30.0, output_interval=0.01)
        runner.fmu.setDebugLogging(False, [])
        counts = np.zeros(5, dtype=int)
        for record in runner.log.records:
            found = COUNTS.search(record.message)
            if found and "totals" not in record.message:
                counts += np.array([int(g) for g in found.groups()])
        cpu = np.inf
        for _ in range(REPEATS):
            began = time.process_time()
            runner.simulate(stop_time=30.0, output_interval=0.01)
            cpu = min(cpu, time.process_time() - began)
    error = float(np.max(np.abs(np.asarray(result["tip.v"]) - reference.tip_v)))
    steps, rejected, rhs, jacobians, factorizations = (int(c) for c in counts)
    return {"case": case, "functions": functions, "states": len(model.states), "cpu_s": cpu,
            "steps": steps, "rejected": rejected, "rhs": rhs, "jacobians": jacobians,
            "factorizations": factorizations, "error_m": error}  # fmt: skip


def figure(rows: list[dict], path: os.PathLike) -> None:
    """CPU time and error against the number of bending functions, one line per case."""
    fig, (cost, error) = plt.subplots(1, 2, figsize=(10, 4))
    for case in CASE_NAMES:
        mine = [r for r in rows if r["case"] == case]
        n = [r["functions"] for r in mine]
        cost.plot(n, [r["cpu_s"] for r in mine], "o-", label=CASES[case].title)
        error.semilogy(n, [r["error_m"] for r in mine], "o-", label=CASES[case].title)
    cost.axhline(0.4, color="grey", linestyle=":", label="0.4 s")
    cost.set(xlabel="bending functions (+ 3 strain functions)", ylabel="CPU of a 30 s run (s)",
             title="run time (Radau5 at its default tolerances)")  # fmt: skip
    error.set(xlabel="bending functions (+ 3 strain functions)", ylabel="max |tip.v error| (m)",
              title="error against the converged reference")  # fmt: skip
    for axis in (cost, error):
        axis.grid(True, alpha=0.3)
        axis.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    load = os.getloadavg()[0]
    began = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    rows = []
    for case in CASE_NAMES:
        for functions in FUNCTIONS:
            rows.append(measure(case, functions))
            print(rows[-1], flush=True)
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    DOCS_DIR.mkdir(parents=True, exist_ok=True)
    with open(RESULTS_DIR / "functions_cost.csv", "w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        writer.writerows(rows)
    lines = [
        "# `exact`: run time and error against the number of bending functions",
        "",
        f"Written by `benchmarks/functions_cost.py` (see its docstring): 30 s, Radau5 at the "
        f"unit's defaults, 3 strain functions. {machine()}, load average {load:.1f} at the "
        f"start ({began}); CPU the least of {REPEATS} runs.",
        "",
        "| case | functions | states | CPU (s) | steps | f | J | LU | max \\|tip.v error\\| (m) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|---:|",
    ]
    lines += [f"| {r['case']} | {r['functions']} | {r['states']} | {r['cpu_s']:.3f} | "
              f"{r['steps']} | {r['rhs']} | {r['jacobians']} | {r['factorizations']} | "
              f"{r['error_m']:.2e} |" for r in rows]  # fmt: skip
    (RESULTS_DIR / "functions_cost.md").write_text("\n".join(lines) + "\n")
    figure(rows, DOCS_DIR / "functions_cost.png")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
