"""The shipped SSP files run as written in libcosim and in FMPy's simulate_ssp.

For the planar slew (``slew``) and the three-axis eigen-axis slew (``slew3d``): the SSP
file fmubeam writes, run by libcosim (``CosimExecution.from_ssp_file`` with the file
alone) and by ``fmpy.ssp.simulation.simulate_ssp`` (the file, a stop time and the file's
explicit step, no parameter set), against fmubeam's own master with the same explicit
scheme (Jacobi, inputs held over a step) and against an accurate reference (slew3d: the
monolithic unit; slew: Gauss-Seidel with linear extrapolation at the same step). The
attitude error is the angle to the commanded attitude (slew3d) or |θ − 0.5 rad| (slew).
Needs libcosimpy (the test extra).

    PYTHONPATH=$PWD python -m benchmarks ssp_other_tools

Writes benchmarks/results/ssp_other_tools.md and ssp_other_tools.png.
"""

from __future__ import annotations

import os
import tempfile
import time
from pathlib import Path

import matplotlib

from benchmarks.outputs import RESULTS_DIR

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fmubeam.runtime.simulate import simulate
from fmubeam.studies import metrics, spacecraft
from fmubeam.studies.cosim import cosimulate, monolithic_start_values, write_ssp
from fmubeam.studies.spacecraft.pointing import (
    attitude,
    build_study_units,
    slew3d_study,
    study_system,
)
from tests.ssp_tools import run_fmpy, run_libcosim

RESULTS = RESULTS_DIR  # benchmarks.outputs: untracked unless --update-results
QUATERNION = [f"bus.q[{i}]" for i in (1, 2, 3, 4)]
PLANAR_STOP_TIME = 40.0
DELAYS = 4  # a run taken as starting 0..3 steps late: FMPy starts connected inputs at 0


def timed(run):
    started = time.perf_counter()
    result = run()
    return result, time.perf_counter() - started


def slew3d(folder: Path) -> tuple[list[dict], dict]:
    """The three-axis slew: pointing error of each run against the monolithic unit's."""
    study = slew3d_study()
    units = build_study_units(study, cache_dir=os.environ.get("FMUBEAM_CACHE"))
    system = study_system(study, units)
    path = write_ssp(system, folder / "slew3d.ssp")
    step = system.explicit_step_size
    present = study.design.models(flexible=True)
    values = {k: v for k, v in study.unit_start_values().items() if k in present}
    mono = simulate(
        units.monolithic,
        start_values=monolithic_start_values(values),
        stop_time=study.stop_time,
        output_interval=step,
    )

    def error(result: np.ndarray) -> np.ndarray:
        return metrics.pointing_error(attitude(result), study.commanded)

    runs = {
        "fmubeam, Jacobi constant": timed(
            lambda: cosimulate(
                system,
                step_size=step,
                method="jacobi",
                extrapolation="constant",
                record={"bus": QUATERNION},
            )
        ),
        "libcosim": timed(lambda: run_libcosim(path, study.stop_time, {"bus": QUATERNION})),
        "fmpy.ssp": timed(lambda: run_fmpy(path, study.stop_time, step)),
    }
    own = runs["fmubeam, Jacobi constant"][0]
    rows, curves = [], {"monolithic": (mono["time"], error(mono))}
    for label, (result, seconds) in runs.items():
        curves[label] = (result["time"], error(result))
        inside = mono["time"] <= result["time"][-1]
        rows.append(
            {
                "system": "slew3d",
                "run": label,
                "final": float(error(result)[-1]),
                "reference": metrics.max_difference(
                    result["time"], error(result), mono["time"][inside], error(mono)[inside]
                ),
                "delayed": min(
                    metrics.max_difference(
                        result["time"] - lag * step, error(result), mono["time"], error(mono)
                    )
                    for lag in range(DELAYS)
                ),
                "own": metrics.max_difference(
                    result["time"], error(result), own["time"], error(own)
                ),
                "seconds": seconds,
            }
        )
    return rows, curves


def planar(folder: Path) -> list[dict]:
    """The planar slew: attitude of each run against Gauss-Seidel, linear, same step."""
    cache = os.environ.get("FMUBEAM_CACHE")
    system = spacecraft.slew_system(spacecraft.build_units(appendages=2, cache_dir=cache))
    system.stop_time = PLANAR_STOP_TIME
    path = write_ssp(system, folder / "slew.ssp")
    step, record = system.explicit_step_size, {"bus": ["bus.theta"]}
    accurate = cosimulate(
        system, step_size=step, method="gauss-seidel", extrapolation="linear", record=record
    )
    runs = {
        "fmubeam, Jacobi constant": timed(
            lambda: cosimulate(
                system, step_size=step, method="jacobi", extrapolation="constant", record=record
            )
        ),
        "libcosim": timed(lambda: run_libcosim(path, PLANAR_STOP_TIME, record)),
        "fmpy.ssp": timed(lambda: run_fmpy(path, PLANAR_STOP_TIME, step)),
    }
    own = runs["fmubeam, Jacobi constant"][0]
    rows = []
    for label, (result, seconds) in runs.items():
        theta = result["bus.bus.theta"]
        rows.append(
            {
                "system": "slew",
                "run": label,
                "final": float(abs(theta[-1] - 0.5)),
                "reference": metrics.max_difference(
                    result["time"], theta, accurate["time"], accurate["bus.bus.theta"]
                ),
                "delayed": min(
                    metrics.max_difference(
                        result["time"] - lag * step,
                        theta,
                        accurate["time"],
                        accurate["bus.bus.theta"],
                    )
                    for lag in range(DELAYS)
                ),
                "own": metrics.max_difference(
                    result["time"], theta, own["time"], own["bus.bus.theta"]
                ),
                "seconds": seconds,
            }
        )
    return rows


def plot(curves: dict, path: Path) -> None:
    figure, (top, bottom) = plt.subplots(2, 1, figsize=(8, 6), sharex=True)
    reference_t, reference = curves["monolithic"]
    for label, (t, error) in curves.items():
        style = {"lw": 2.5, "alpha": 0.35, "color": "k"} if label == "monolithic" else {"lw": 1}
        top.semilogy(t, np.maximum(error, 1e-12), label=label, **style)
        if label != "monolithic":
            inside = t <= reference_t[-1]
            gap = np.abs(error[inside] - np.interp(t[inside], reference_t, reference))
            bottom.semilogy(t[inside], np.maximum(gap, 1e-14), lw=1, label=label)
    top.set_ylabel("pointing error (rad)")
    bottom.set_ylabel("|error − monolithic| (rad)")
    bottom.set_xlabel("time (s)")
    for ax in (top, bottom):
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize=8)
    top.set_title("slew3d.ssp as written: fmubeam (explicit), libcosim, fmpy.ssp", fontsize=9)
    figure.tight_layout()
    figure.savefig(path, dpi=110)


def main() -> None:
    RESULTS.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as folder:
        rows, curves = slew3d(Path(folder))
        rows += planar(Path(folder))
    plot(curves, RESULTS / "ssp_other_tools.png")
    lines = [
        "| system | run | final attitude error (rad) | largest difference from the "
        "reference (rad) | the same, best of delays 0-3 steps (rad) | from fmubeam's explicit "
        "run (rad) | wall time (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    lines += [
        f"| {r['system']} | {r['run']} | {r['final']:.2e} | {r['reference']:.2e} | "
        f"{r['delayed']:.2e} | {r['own']:.2e} | {r['seconds']:.1f} |"
        for r in rows
    ]
    load = os.getloadavg()[0]
    lines.append(f"\n(load average {load:.1f} on the machine while measured)")
    (RESULTS / "ssp_other_tools.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
