"""Build and run cost of the units: cold and cached builds, run time, per-step overhead.

    python -m benchmarks fmu_build            # every formulation, 2, 4 and 10 bending modes
    python -m benchmarks fmu_build --quick    # three formulations, 2 and 4 modes
    python -m benchmarks fmu_build --options  # -O1/-O2 and derivative code on a few units

Build times are the wall time and the CPU time (this process and the compilers it ran:
what one core spends) of ``build_fmu`` into an empty cache; the cached build is a second
``build_fmu`` of the same model. ``--options`` compiles the same units at -O1 and -O2,
with and without the forward derivatives, and runs each for 30 s in C (the driver of
``benchmarks/common.py``), so that the choice of flags rests on compile and run time.

Writes benchmarks/results/fmu_build.{csv,md,png}. The per-step overhead of fmi2DoStep is
measured in C, without Python: a driver loads the unit with dlopen and calls fmi2DoStep
with one RK4 substep per step, and a second loop calls the generated right-hand side four
times per step; the difference is what the FMI layer and the solver bookkeeping cost.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import resource
import subprocess
import tempfile
import time
import zipfile
from pathlib import Path

import fmpy
import matplotlib

from benchmarks.outputs import RESULTS_DIR

matplotlib.use("Agg")
import matplotlib.pyplot as plt

from fmubeam.fmu import build_fmu, fmi_headers_dir
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner

RESULTS = RESULTS_DIR  # benchmarks.outputs: untracked unless --update-results
RADAU = SolverSettings(method=SolverMethod.RADAU5, rtol=1e-8, atol=1e-8)

DRIVER = r"""
#include <dlfcn.h>
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "fmi2Functions.h"

static void logger(fmi2ComponentEnvironment e, fmi2String n, fmi2Status s, fmi2String c,
                   fmi2String m, ...) {
    (void)e; (void)n; (void)c;
    if (s != fmi2OK) fprintf(stderr, "%s\n", m);
}

static double now(void) {
    struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
    /* argv: library, guid, resource uri, vr of solver.method, vr of solver.substeps, steps */
    if (argc != 7) return 2;
    void *lib = dlopen(argv[1], RTLD_NOW);
    if (!lib) { fprintf(stderr, "%s\n", dlerror()); return 1; }
    fmi2InstantiateTYPE *instantiate = (fmi2InstantiateTYPE *)dlsym(lib, "fmi2Instantiate");
    fmi2SetIntegerTYPE *set_integer = (fmi2SetIntegerTYPE *)dlsym(lib, "fmi2SetInteger");
    fmi2SetupExperimentTYPE *setup = (fmi2SetupExperimentTYPE *)dlsym(lib, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        (fmi2EnterInitializationModeTYPE *)dlsym(lib, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave =
        (fmi2ExitInitializationModeTYPE *)dlsym(lib, "fmi2ExitInitializationMode");
    fmi2DoStepTYPE *do_step = (fmi2DoStepTYPE *)dlsym(lib, "fmi2DoStep");
    fmi2FreeInstanceTYPE *free_instance = (fmi2FreeInstanceTYPE *)dlsym(lib, "fmi2FreeInstance");
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    fmi2Component c = instantiate("bench", fmi2CoSimulation, argv[2], argv[3], &callbacks,
                                  fmi2False, fmi2False);
    if (!c) return 1;
    fmi2ValueReference refs[2] = {(fmi2ValueReference)atoi(argv[4]),
                                  (fmi2ValueReference)atoi(argv[5])};
    fmi2Integer values[2] = {0, 1};
    long steps = atol(argv[6]);
    double h = 0.01;
    if (set_integer(c, refs, 2, values) != fmi2OK) return 1;
    if (setup(c, fmi2False, 0.0, 0.0, fmi2False, 0.0) != fmi2OK) return 1;
    if (enter(c) != fmi2OK || leave(c) != fmi2OK) return 1;
    double start = now();
    for (long i = 0; i < steps; i++) {
        if (do_step(c, i * h, h, fmi2True) != fmi2OK) return 1;
    }
    printf("%.9e\n", (now() - start) / steps);
    free_instance(c);
    return 0;
}
"""

RHS_LOOP = r"""
#include <stdio.h>
#include <stdlib.h>
#include <time.h>
#include "model_equations.h"
#define F(name) PREFIX##name
#define G(p, name) F2(p, name)
#define F2(p, name) p##name

static double now(void) {
    struct timespec t; clock_gettime(CLOCK_MONOTONIC, &t); return t.tv_sec + 1e-9 * t.tv_nsec;
}

int main(int argc, char **argv) {
    long calls = argc > 1 ? atol(argv[1]) : 100000;
    casadi_real x[NX], u[NU + 1] = {0}, p[NP] = {PARAMS}, xdot[NX], t = 1.0;
    for (int i = 0; i < NX; i++) x[i] = 1e-3 / (1 + i); /* a deflected beam, not all zeros */
    const casadi_real *arg[G(ODE, _SZ_ARG)] = {&t, x, u, p};
    casadi_real *res[G(ODE, _SZ_RES)] = {xdot};
    casadi_int iw[G(ODE, _SZ_IW) + 1];
    casadi_real w[G(ODE, _SZ_W) + 1];
    double start = now();
    for (long i = 0; i < calls; i++) {
        t = 1.0 + 1e-9 * i;
        G(ODE, )(arg, res, iw, w, 0);
        x[0] += 1e-12 * xdot[0]; /* keep the calls dependent, so none is optimised away */
    }
    printf("%.9e\n", (now() - start) / calls + 0.0 * xdot[0]);
    return 0;
}
"""


def instruction_count(model) -> int:
    """SX instructions of the mass matrix and forces: the bulk of what gcc compiles."""
    return model.mechanics.instructions


def cpu_seconds() -> float:
    """CPU time of this process and of the children it waited for (the compilers)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed_build(model, cache: str, **options) -> tuple[Path, float, float]:
    """build_fmu with its wall and CPU time."""
    wall, cpu = time.perf_counter(), cpu_seconds()
    fmu = build_fmu(model, cache_dir=cache, **options)
    return fmu, time.perf_counter() - wall, cpu_seconds() - cpu


def time_runs(fmu: Path, repeats: int = 3) -> float:
    """Best wall time of a 30 s Kane run through FMPy with a reused instance."""
    with UnitRunner(fmu) as runner:
        best = float("inf")
        for _ in range(repeats):
            start = time.perf_counter()
            runner.simulate(start_values=RADAU.values(), stop_time=30.0, output_interval=0.01)
            best = min(best, time.perf_counter() - start)
    return best


def step_overhead(fmu: Path, model, workdir: Path) -> tuple[float, float]:
    """(seconds per fmi2DoStep with one RK4 step, seconds per right-hand side call), in C."""
    folder = workdir / fmu.stem
    with zipfile.ZipFile(fmu) as archive:
        archive.extractall(folder)
    description = fmpy.read_model_description(str(folder))
    refs = {v.name: v.valueReference for v in description.modelVariables}
    identifier = description.coSimulation.modelIdentifier
    library = folder / "binaries" / fmpy.platform / f"{identifier}{fmpy.sharedLibraryExtension}"
    driver = workdir / "driver"
    (workdir / "driver.c").write_text(DRIVER)
    subprocess.run(
        [
            "gcc",
            "-O2",
            "-std=gnu99",
            f"-I{fmi_headers_dir()}",
            str(workdir / "driver.c"),
            "-o",
            str(driver),
            "-ldl",
        ],
        check=True,
    )
    steps = 20000
    per_step = subprocess.run(
        [
            str(driver),
            str(library),
            description.guid,
            (folder / "resources").as_uri(),
            str(refs["solver.method"]),
            str(refs["solver.substeps"]),
            str(steps),
        ],
        capture_output=True,
        text=True,
        check=False,
    )
    if per_step.returncode:
        raise RuntimeError(f"step driver failed: {per_step.stderr}")
    per_step = float(per_step.stdout)

    identifier = description.coSimulation.modelIdentifier
    sources = folder / "sources"
    params = ", ".join(repr(v) for v in model.parameter_values())
    loop = workdir / "rhs_loop"
    (workdir / "rhs_loop.c").write_text(RHS_LOOP)
    subprocess.run(
        [
            "gcc",
            "-O2",
            "-std=gnu99",
            f"-I{sources}",
            f"-DODE={identifier}_ode",
            f"-DNX={len(model.states)}",
            f"-DNU={len(model.inputs)}",
            f"-DNP={len(model.parameters)}",
            f"-DPARAMS={params}",
            str(workdir / "rhs_loop.c"),
            str(sources / "model_equations.c"),
            "-o",
            str(loop),
            "-lm",
        ],
        check=True,
    )
    per_call = float(
        subprocess.run([str(loop), "200000"], check=True, capture_output=True, text=True).stdout
    )
    return per_step, per_call


OPTION_UNITS = (("kane", 4, 1), ("nonlinear", 4, 4), ("hanagud_sarkar", 10, 3))


def compare_options() -> None:
    """Compile time and C run time at -O1 and -O2, with and without derivative code."""
    import fmubeam.fmu.build as build
    from benchmarks.common import CUnit

    rows = []
    for key, count, axial in OPTION_UNITS:
        model = build_model(key, hub=HubMotion(), modes=Modes(inplane=count, axial=axial),
                            outputs=("tip.v",))  # fmt: skip
        for level in ("-O1", "-O2"):
            for derivatives in (False, True):
                build.COMPILE_FLAGS = (level, *build.COMPILE_FLAGS[1:])
                with tempfile.TemporaryDirectory() as cache:
                    fmu, wall, cpu = timed_build(model, cache, solver=RADAU,
                                                 derivatives=derivatives)  # fmt: skip
                    unit = CUnit.load(fmu)
                    run = unit.run(RADAU.values(), 30.0, 0.01, outputs=["tip.v"], repeats=3)
                rows.append({"formulation": key, "bending modes": count, "axial modes": axial,
                             "flags": level, "derivatives": derivatives,
                             "build s": round(wall, 2), "build CPU s": round(cpu, 2),
                             "run 30 s C CPU ms": round(run.cpu_seconds * 1e3, 2),
                             "tip.v min": run.outputs["tip.v"].min()})  # fmt: skip
                print(rows[-1], flush=True)
    with (RESULTS / "fmu_build_options.csv").open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    load = os.getloadavg()
    print(f"load average at the end: {load[0]:.1f} {load[1]:.1f} {load[2]:.1f}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="fewer formulations and modes")
    parser.add_argument("--options", action="store_true", help="compare compiler options")
    args = parser.parse_args()
    if args.options:
        compare_options()
        return
    keys = ("kane", "hanagud_sarkar", "vigneron") if args.quick else formulations.KEYS
    mode_counts = (2, 4) if args.quick else (2, 4, 10)
    RESULTS.mkdir(parents=True, exist_ok=True)
    rows = []
    with tempfile.TemporaryDirectory() as cold_cache:
        for key in keys:
            for count in mode_counts:
                axial = 3 if formulations.get(key).has_axial_field else 0
                start = time.perf_counter()
                model = build_model(key, hub=HubMotion(), modes=Modes(inplane=count, axial=axial))
                derive = time.perf_counter() - start
                fmu, cold, cold_cpu = timed_build(model, cold_cache, solver=RADAU)
                _, cached, _ = timed_build(model, cold_cache, solver=RADAU)
                run = time_runs(fmu)
                rows.append(
                    {
                        "formulation": key,
                        "bending modes": count,
                        "axial modes": axial,
                        "states": len(model.states),
                        "instructions": instruction_count(model),
                        "derive s": round(derive, 3),
                        "cold build s": round(cold, 2),
                        "cold build CPU s": round(cold_cpu, 2),
                        "cached build s": round(cached, 4),
                        "run 30 s (Radau) s": round(run, 4),
                    }
                )
                print(rows[-1], flush=True)
        unit_model = build_model("vigneron", hub=HubMotion(), modes=Modes(inplane=4))
        with tempfile.TemporaryDirectory() as workdir:
            per_step, per_call = step_overhead(
                build_fmu(unit_model, cache_dir=cold_cache), unit_model, Path(workdir)
            )

    with (RESULTS / "fmu_build.csv").open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    header = "| " + " | ".join(rows[0]) + " |\n|" + "---|" * len(rows[0]) + "\n"
    table = header + "".join("| " + " | ".join(str(v) for v in r.values()) + " |\n" for r in rows)
    overhead = per_step - 4 * per_call
    summary = (
        f"Machine: {platform.node()}, {platform.processor() or platform.machine()}, "
        f"Python {platform.python_version()}, {time.strftime('%Y-%m-%d')}\n\n{table}\n"
        f"Per-step cost (vigneron, 4 modes, RK4 with one substep, in C): fmi2DoStep "
        f"{per_step * 1e6:.2f} µs; right-hand side {per_call * 1e6:.3f} µs per call, "
        f"4 calls {4 * per_call * 1e6:.2f} µs; overhead of the FMI layer and solver "
        f"{overhead * 1e6:.2f} µs per step ({overhead / per_step:.0%}).\n"
    )
    (RESULTS / "fmu_build.md").write_text(summary)
    print(summary)

    figure, axis = plt.subplots(figsize=(7, 4.5))
    for key in keys:
        points = [r for r in rows if r["formulation"] == key]
        axis.plot(
            [r["bending modes"] for r in points],
            [r["cold build CPU s"] for r in points],
            marker="o",
            label=key,
        )
    axis.axhline(15.0, color="0.5", linestyle="--", linewidth=1)
    axis.text(mode_counts[0], 15.3, "goal: 15 s", color="0.4", fontsize=8)
    axis.set_xlabel("in-plane bending modes")
    axis.set_ylabel("cold build CPU time (s)")
    axis.set_title("Unit build CPU time (axial-field formulations with 3 axial modes)")
    axis.legend(fontsize=8, ncol=2)
    axis.grid(alpha=0.3)
    figure.tight_layout()
    figure.savefig(RESULTS / "fmu_build.png", dpi=120)


if __name__ == "__main__":
    main()
