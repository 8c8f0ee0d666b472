"""Largest stable macro step of each coupling method as the appendage-to-bus inertia grows.

The system is the spin-up of tests/test_cosim.py: a rigid bus and one flexible appendage
(Kane's beam, rigid inertia 400 kg·m² about the hub) under a constant torque that would
bring the rigid system to 1 rad/s in 10 s. The bus inertia sets the ratio
J_appendage / J_bus. For each method the macro step is lowered along a fixed ladder. A
run is *stable* when it finishes, its bus rate stays within half the rate range of the
monolithic free-hub unit's and its tip deflection never exceeds twice the monolithic
unit's largest (an unstable coupling grows without bound; a stable but coarse one is
merely inaccurate, e.g. out of phase). It is *accurate* when the bus-rate error stays
below 1 % of the rate range.

    python -m benchmarks cosim_stability           # the full map
    python -m benchmarks cosim_stability --quick   # three ratios

Writes benchmarks/results/cosim_stability.csv, cosim_stability.md, cosim_stability.png.
"""

from __future__ import annotations

import argparse
import csv
import time
from dataclasses import dataclass
from pathlib import Path

import matplotlib

from benchmarks.outputs import RESULTS_DIR

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fmubeam.runtime.simulate import simulate
from fmubeam.studies import spacecraft
from fmubeam.studies.cosim import CoSimulation, CoSimulationError

RESULTS = RESULTS_DIR  # benchmarks.outputs: untracked unless --update-results
RATIOS = (0.1, 0.3, 1.0, 3.0, 10.0, 30.0)
QUICK_RATIOS = (0.3, 3.0, 30.0)
STEPS = (1.0, 0.5, 0.2, 0.1, 0.05, 0.02, 0.01, 0.005, 0.002, 0.001)
REFERENCE_INTERVAL = 0.001
STOP_TIME = 10.0
APPENDAGE_INERTIA = spacecraft.AppendageDesign().rigid_inertia()


@dataclass(frozen=True)
class Method:
    label: str
    method: str
    extrapolation: str
    acceleration: str = "anderson"


METHODS = (
    Method("Jacobi, constant", "jacobi", "constant"),
    Method("Jacobi, linear", "jacobi", "linear"),
    Method("Gauss-Seidel, constant", "gauss-seidel", "constant"),
    Method("Gauss-Seidel, linear", "gauss-seidel", "linear"),
    Method("iterative, fixed-point", "iterative", "constant", "fixed-point"),
    Method("iterative, Anderson", "iterative", "constant", "anderson"),
)


def reference_run(units: dict, bus_inertia: float, torque: float) -> np.ndarray:
    return simulate(
        units["monolithic"],
        start_values={"hub.J": bus_inertia, "hub.torque": torque},
        stop_time=STOP_TIME,
        output_interval=REFERENCE_INTERVAL,
    )


def run_once(
    units: dict,
    method: Method,
    step: float,
    bus_inertia: float,
    torque: float,
    reference: np.ndarray,
) -> tuple[bool, float, float]:
    """Run once: (stable, largest rate error / rate range, iterations per step)."""
    system = spacecraft.spinup_system(units, torque, STOP_TIME, step)
    start = {"bus": {"bus.J": bus_inertia}, "appendage_a": {"solver.max_steps": 20000}}
    record = {"bus": ["bus.omega"], "appendage_a": ["tip.v"]}
    try:
        with CoSimulation(system, start_values=start) as master:
            result = master.run(
                method=method.method,
                extrapolation=method.extrapolation,
                acceleration=method.acceleration,
                record=record,
            )
            iterations = master.statistics.iterations / master.statistics.macro_steps
    except CoSimulationError:
        return False, float("inf"), float("nan")
    index = np.round(result["time"] / REFERENCE_INTERVAL).astype(int)
    rate, tip = reference["hub.omega"][index], reference["tip.v"][index]
    rate_error = float(np.max(np.abs(result["bus.bus.omega"] - rate)) / np.ptp(rate))
    tip_growth = float(np.max(np.abs(result["appendage_a.tip.v"])) / np.max(np.abs(tip)))
    stable = bool(np.isfinite(rate_error) and rate_error <= 0.5 and tip_growth <= 2.0)
    return stable, rate_error, iterations


def scan(units, method, bus_inertia, torque, reference) -> dict[str, float]:
    """Down the ladder: the largest stable step (error, iterations), then the largest accurate."""
    found = {
        "largest_stable_step": float("nan"),
        "relative_rate_error": float("nan"),
        "iterations_per_step": float("nan"),
        "largest_accurate_step": float("nan"),
    }
    for step in STEPS:
        stable, error, iterations = run_once(units, method, step, bus_inertia, torque, reference)
        if stable and np.isnan(found["largest_stable_step"]):
            found["largest_stable_step"] = step
            found["relative_rate_error"] = error
            found["iterations_per_step"] = iterations
        if stable and error < 0.01:
            found["largest_accurate_step"] = step
            break
    return found


def markdown_table(rows: list[dict], ratios, key: str) -> str:
    header = "| J_appendage / J_bus | " + " | ".join(m.label for m in METHODS) + " |"
    lines = [header, "|" + "---|" * (len(METHODS) + 1)]
    for ratio in ratios:
        cells = []
        for method in METHODS:
            (row,) = [r for r in rows if r["ratio"] == ratio and r["method"] == method.label]
            cells.append("none" if np.isnan(row[key]) else f"{row[key]:g}")
        lines.append(f"| {ratio:g} | " + " | ".join(cells) + " |")
    return "\n".join(lines)


def plot(rows: list[dict], ratios, path: Path) -> None:
    figure, panels = plt.subplots(1, 2, figsize=(11, 4.5), sharey=True)
    keys = ("largest_stable_step", "largest_accurate_step")
    titles = ("largest stable macro step", "largest macro step with < 1 % rate error")
    for axes, key, title in zip(panels, keys, titles, strict=True):
        for method, marker in zip(METHODS, "osD^vx", strict=True):
            steps = [r[key] for r in rows if r["method"] == method.label]
            axes.plot(ratios, steps, marker=marker, label=method.label)
        axes.set_xscale("log")
        axes.set_yscale("log")
        axes.set_xlabel("appendage-to-bus inertia ratio J_appendage / J_bus")
        axes.set_title(title)
        axes.grid(True, which="both", alpha=0.3)
    panels[0].set_ylabel("macro step (s); missing point: none on the ladder")
    panels[0].legend(fontsize=8)
    figure.suptitle("Bus + flexible appendage spin-up: co-simulation stability and accuracy")
    figure.tight_layout()
    figure.savefig(path, dpi=120)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="three inertia ratios only")
    arguments = parser.parse_args()
    ratios = QUICK_RATIOS if arguments.quick else RATIOS
    units = spacecraft.build_units(appendages=1)
    RESULTS.mkdir(parents=True, exist_ok=True)
    rows = []
    started = time.perf_counter()
    for ratio in ratios:
        bus_inertia = APPENDAGE_INERTIA / ratio
        torque = (bus_inertia + APPENDAGE_INERTIA) * 1.0 / STOP_TIME
        reference = reference_run(units, bus_inertia, torque)
        for method in METHODS:
            found = scan(units, method, bus_inertia, torque, reference)
            rows.append(
                {"ratio": ratio, "bus_inertia": bus_inertia, "method": method.label, **found}
            )
            print(
                f"ratio {ratio:5.1f}  {method.label:24s}  "
                f"stable to {found['largest_stable_step']:6.3f} s "
                f"(error {found['relative_rate_error']:.1%}, "
                f"{found['iterations_per_step']:.1f} it/step), "
                f"1 % accurate to {found['largest_accurate_step']:6.3f} s",
                flush=True,
            )
    elapsed = time.perf_counter() - started

    with open(RESULTS / "cosim_stability.csv", "w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    text = (
        "Macro steps (s) on the ladder "
        + ", ".join(f"{s:g}" for s in STEPS)
        + f"; spin-up over {STOP_TIME:g} s; {elapsed:.0f} s of computing.\n\n"
        + "Largest stable macro step:\n\n"
        + markdown_table(rows, ratios, "largest_stable_step")
        + "\n\nLargest macro step with the bus-rate error below 1 % of its range:\n\n"
        + markdown_table(rows, ratios, "largest_accurate_step")
        + "\n"
    )
    (RESULTS / "cosim_stability.md").write_text(text)
    print(text)
    plot(rows, ratios, RESULTS / "cosim_stability.png")


if __name__ == "__main__":
    main()
