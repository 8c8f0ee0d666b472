"""Shared pieces of the benchmarks: units, the C driver, timing, the reference, errors.

Every benchmark runs a unit two ways:

- through FMPy with one reused instance (:class:`fmubeam.runtime.simulate.UnitRunner`), the way a
  Python user drives it;
- through a small C driver (compiled here, loaded with ctypes) that dlopens the unit's
  shared library and calls ``fmi2DoStep`` and ``fmi2GetReal`` in a loop: the pure C
  integration time, without Python in the loop.

Timings are the minimum of several repeats, because the machine is shared.
"""

from __future__ import annotations

import ctypes
import hashlib
import math
import os
import subprocess
import time
import zipfile
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import casadi as ca
import fmpy
import numpy as np

from benchmarks.outputs import RESULTS_DIR  # noqa: F401 (the benchmarks import it from here)
from fmubeam.fmu import build_fmu, default_cache_dir, fmi_headers_dir
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import BeamProperties
from fmubeam.model.contract import Model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.reference import load_converged

BENCHMARKS_DIR = Path(__file__).resolve().parent

METHOD_NAMES = {
    SolverMethod.RK4: "RK4",
    SolverMethod.DOPRI5: "DOPRI5",
    SolverMethod.RADAU5: "Radau5",
}
METHOD_CODES = {name: code for code, name in METHOD_NAMES.items()}

# The strain-basis axial fields of exact, hanagud_sarkar and nonlinear get 3 strain
# functions (their default: states), as in benchmarks/accuracy.py.
AXIAL_MODES_FOR_ACCURACY = {"hanagud_sarkar": 3, "nonlinear": 3, "exact": 3}


def axial_modes_for(formulation: str) -> int:
    """Axial modes used for ``formulation`` in the accuracy benchmarks."""
    return AXIAL_MODES_FOR_ACCURACY.get(formulation, 1)


# -- units -----------------------------------------------------------------------------


def build_unit(
    formulation: str,
    modes: Modes,
    hub: HubMotion,
    outputs: Sequence[str] = ("tip.v",),
    beam: BeamProperties | str = "kane1987",
) -> tuple[Model, Path, float]:
    """The model, its unit (content-hash cached) and the wall time the build took."""
    started = time.perf_counter()
    model = build_model(formulation, beam, hub, modes, outputs=tuple(outputs))
    path = build_fmu(model)
    return model, path, time.perf_counter() - started


def solver_start_values(method: str, setting: float) -> dict[str, float]:
    """Start values of a unit's solver.* parameters for one benchmark point.

    RK4: ``setting`` is the number of substeps per communication step. DOPRI5 and Radau5:
    ``setting`` is the relative tolerance; the absolute tolerance (scaled by each state's
    nominal) is set equal to it.
    """
    if method == "RK4":
        return SolverSettings(method=SolverMethod.RK4, substeps=int(setting), step=0.0).values()
    return SolverSettings(
        method=METHOD_CODES[method], rtol=float(setting), atol=float(setting), max_steps=1_000_000
    ).values()


# -- the C driver ----------------------------------------------------------------------

DRIVER_SOURCE = r"""
#define _POSIX_C_SOURCE 200809L
#include <dlfcn.h>
#include <math.h>
#include <stdarg.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "fmi2Functions.h"

static char last_message[1024];

static void logger(fmi2ComponentEnvironment env, fmi2String name, fmi2Status status,
                   fmi2String category, fmi2String message, ...) {
    (void)env; (void)name; (void)category;
    if (status < fmi2Discard) return;
    va_list args;
    va_start(args, message);
    vsnprintf(last_message, sizeof last_message, message, args);
    va_end(args);
}

static double clock_seconds(clockid_t clock) {
    struct timespec ts;
    clock_gettime(clock, &ts);
    return ts.tv_sec + 1e-9 * ts.tv_nsec;
}

/* Run a Co-Simulation unit `repeats` times from t = 0 to n_steps * interval.
   Returns the status of the last run (0 = all steps OK). outputs holds
   (n_steps + 1) x n_out values of the last run; failed_step the step that failed (or -1);
   best_seconds the shortest wall time of the doStep/GetReal loop over the repeats and
   best_cpu_seconds its shortest CPU time (of this thread: what other load cannot inflate). */
int run_unit(const char *library, const char *guid, int n_steps, double interval,
             int n_real, const unsigned *real_vr, const double *real_values,
             int n_int, const unsigned *int_vr, const int *int_values,
             int n_in, const unsigned *in_vr, const double *in_values,
             int n_out, const unsigned *out_vr, double *outputs,
             int repeats, double *best_seconds, double *best_cpu_seconds, int *failed_step,
             char *message) {
    void *handle = dlopen(library, RTLD_NOW | RTLD_LOCAL);
    if (!handle) { snprintf(message, 1024, "dlopen: %s", dlerror()); return 4; }
#define SYMBOL(type, name) (type *)dlsym(handle, name)
    fmi2InstantiateTYPE *instantiate = SYMBOL(fmi2InstantiateTYPE, "fmi2Instantiate");
    fmi2SetupExperimentTYPE *setup = SYMBOL(fmi2SetupExperimentTYPE, "fmi2SetupExperiment");
    fmi2EnterInitializationModeTYPE *enter =
        SYMBOL(fmi2EnterInitializationModeTYPE, "fmi2EnterInitializationMode");
    fmi2ExitInitializationModeTYPE *leave =
        SYMBOL(fmi2ExitInitializationModeTYPE, "fmi2ExitInitializationMode");
    fmi2SetRealTYPE *set_real = SYMBOL(fmi2SetRealTYPE, "fmi2SetReal");
    fmi2SetIntegerTYPE *set_integer = SYMBOL(fmi2SetIntegerTYPE, "fmi2SetInteger");
    fmi2GetRealTYPE *get_real = SYMBOL(fmi2GetRealTYPE, "fmi2GetReal");
    fmi2DoStepTYPE *do_step = SYMBOL(fmi2DoStepTYPE, "fmi2DoStep");
    fmi2FreeInstanceTYPE *free_instance = SYMBOL(fmi2FreeInstanceTYPE, "fmi2FreeInstance");
    fmi2CallbackFunctions callbacks = {logger, calloc, free, NULL, NULL};
    int status = 0;
    *best_seconds = INFINITY;
    *best_cpu_seconds = INFINITY;
    message[0] = 0;
    for (int r = 0; r < repeats; r++) {
        last_message[0] = 0;
        *failed_step = -1;
        status = 0;
        fmi2Component c = instantiate("bench", fmi2CoSimulation, guid, "file:///tmp",
                                      &callbacks, fmi2False, fmi2False);
        if (!c) { snprintf(message, 1024, "instantiate failed: %s", last_message); return 4; }
        int s = 0;
        if (n_real) s |= set_real(c, real_vr, n_real, real_values);
        if (n_int) s |= set_integer(c, int_vr, n_int, int_values);
        s |= setup(c, fmi2False, 0.0, 0.0, fmi2True, n_steps * interval);
        s |= enter(c);
        if (n_in) s |= set_real(c, in_vr, n_in, in_values);
        s |= leave(c);
        s |= get_real(c, out_vr, n_out, outputs);
        if (s > fmi2Warning) {
            snprintf(message, 1024, "initialisation failed: %s", last_message);
            free_instance(c);
            return 3;
        }
        const double started = clock_seconds(CLOCK_MONOTONIC);
        const double cpu_started = clock_seconds(CLOCK_THREAD_CPUTIME_ID);
        for (int k = 0; k < n_steps; k++) {
            if (n_in) set_real(c, in_vr, n_in, in_values + (size_t)k * n_in);
            const fmi2Status step = do_step(c, k * interval, interval, fmi2True);
            if (step > fmi2Warning) {
                status = step;
                *failed_step = k;
                snprintf(message, 1024, "%s", last_message);
                break;
            }
            get_real(c, out_vr, n_out, outputs + (size_t)(k + 1) * n_out);
        }
        const double elapsed = clock_seconds(CLOCK_MONOTONIC) - started;
        const double cpu = clock_seconds(CLOCK_THREAD_CPUTIME_ID) - cpu_started;
        if (elapsed < *best_seconds) *best_seconds = elapsed;
        if (cpu < *best_cpu_seconds) *best_cpu_seconds = cpu;
        free_instance(c);
        if (status) break;
    }
    return status;
}
"""


def _driver_library() -> ctypes.CDLL:
    """Compile the C driver once (cached by its source hash) and load it."""
    digest = hashlib.sha256(DRIVER_SOURCE.encode()).hexdigest()[:16]
    folder = default_cache_dir() / "bench-driver"
    library = folder / f"unit_driver_{digest}.so"
    if not library.exists():
        folder.mkdir(parents=True, exist_ok=True)
        source = folder / f"unit_driver_{digest}.c"
        source.write_text(DRIVER_SOURCE)
        partial = library.with_suffix(f".{os.getpid()}.tmp")
        subprocess.run(
            [
                "gcc",
                "-O2",
                "-shared",
                "-fPIC",
                f"-I{fmi_headers_dir()}",
                str(source),
                "-o",
                str(partial),
                "-ldl",
                "-lm",
            ],
            check=True,
        )
        partial.replace(library)
    driver = ctypes.CDLL(str(library))
    driver.run_unit.restype = ctypes.c_int
    return driver


_DRIVER: ctypes.CDLL | None = None


@dataclass
class DriverRun:
    """What one C-driven run returned."""

    status: int  # 0 = every step OK, 2 = fmi2Discard, 3 = fmi2Error
    seconds: float  # shortest wall time of the doStep loop over the repeats
    cpu_seconds: float  # shortest CPU time of that loop (this thread only)
    time: np.ndarray
    outputs: dict[str, np.ndarray]
    failed_step: int
    message: str

    @property
    def ok(self) -> bool:
        return self.status == 0

    @property
    def silent_nonfinite(self) -> list[str]:
        """Outputs with a non-finite value although every step reported success."""
        if not self.ok:
            return []
        return [name for name, values in self.outputs.items() if not np.all(np.isfinite(values))]


@dataclass
class CUnit:
    """A unit's shared library and value references, run by the C driver."""

    fmu_path: Path
    library: Path
    guid: str
    value_references: dict[str, int]
    types: dict[str, str]
    output_names: list[str] = field(default_factory=list)

    @staticmethod
    def load(fmu_path: Path) -> CUnit:
        description = fmpy.read_model_description(str(fmu_path), validate=False)
        identifier = description.coSimulation.modelIdentifier
        folder = default_cache_dir() / "bench-extracted" / fmu_path.stem
        library = folder / f"{identifier}{fmpy.sharedLibraryExtension}"
        if not library.exists():
            folder.mkdir(parents=True, exist_ok=True)
            with zipfile.ZipFile(fmu_path) as archive:
                member = f"binaries/{fmpy.platform}/{identifier}{fmpy.sharedLibraryExtension}"
                data = archive.read(member)
            partial = library.with_suffix(f".{os.getpid()}.tmp")
            partial.write_bytes(data)
            partial.replace(library)
        variables = description.modelVariables
        return CUnit(
            fmu_path=fmu_path,
            library=library,
            guid=description.guid,
            value_references={v.name: v.valueReference for v in variables},
            types={v.name: v.type for v in variables},
            output_names=[v.name for v in variables if v.causality == "output"],
        )

    def run(
        self,
        start_values: dict[str, float],
        stop_time: float,
        interval: float = 0.01,
        outputs: Sequence[str] | None = None,
        inputs: dict[str, np.ndarray] | None = None,
        repeats: int = 1,
    ) -> DriverRun:
        """Run from t = 0 to ``stop_time``; ``inputs`` gives each input's value per step."""
        global _DRIVER
        if _DRIVER is None:
            _DRIVER = _driver_library()
        outputs = list(outputs or self.output_names)
        n_steps = round(stop_time / interval)
        reals = {k: v for k, v in start_values.items() if self.types[k] == "Real"}
        integers = {k: v for k, v in start_values.items() if self.types[k] == "Integer"}
        inputs = inputs or {}

        def references(names: Sequence[str]) -> ctypes.Array:
            return (ctypes.c_uint * max(len(names), 1))(*[self.value_references[n] for n in names])

        def doubles(values: Sequence[float] | np.ndarray) -> ctypes.Array:
            array = np.ascontiguousarray(values, dtype=float).ravel()
            return (ctypes.c_double * max(array.size, 1))(*array)

        input_names = list(inputs)
        input_table = (
            np.column_stack([np.asarray(inputs[n], dtype=float)[:n_steps] for n in input_names])
            if input_names
            else np.zeros((0,))
        )
        result = np.full((n_steps + 1) * len(outputs), np.nan)
        result_buffer = result.ctypes.data_as(ctypes.POINTER(ctypes.c_double))
        seconds = ctypes.c_double()
        cpu_seconds = ctypes.c_double()
        failed_step = ctypes.c_int()
        message = ctypes.create_string_buffer(1024)
        status = _DRIVER.run_unit(
            str(self.library).encode(),
            self.guid.encode(),
            ctypes.c_int(n_steps),
            ctypes.c_double(interval),
            ctypes.c_int(len(reals)),
            references(list(reals)),
            doubles(list(reals.values())),
            ctypes.c_int(len(integers)),
            references(list(integers)),
            (ctypes.c_int * max(len(integers), 1))(*[int(v) for v in integers.values()]),
            ctypes.c_int(len(input_names)),
            references(input_names),
            doubles(input_table),
            ctypes.c_int(len(outputs)),
            references(outputs),
            result_buffer,
            ctypes.c_int(repeats),
            ctypes.byref(seconds),
            ctypes.byref(cpu_seconds),
            ctypes.byref(failed_step),
            message,
        )
        table = result.reshape(n_steps + 1, len(outputs))
        return DriverRun(
            status=int(status),
            seconds=float(seconds.value),
            cpu_seconds=float(cpu_seconds.value),
            time=np.arange(n_steps + 1) * interval,
            outputs={name: table[:, i] for i, name in enumerate(outputs)},
            failed_step=int(failed_step.value),
            message=message.value.decode(errors="replace"),
        )


def time_fmpy(
    runner: UnitRunner,
    start_values: dict[str, float],
    stop_time: float,
    interval: float = 0.01,
    output: Sequence[str] = ("tip.v",),
    repeats: int = 3,
) -> tuple[float, float, np.ndarray | None, str]:
    """Shortest wall and CPU time of ``repeats`` FMPy runs with a reused instance, the last
    result (None if the unit reported a failure) and the failure message."""
    best = best_cpu = math.inf
    result = None
    for _ in range(repeats):
        started, cpu_started = time.perf_counter(), time.thread_time()
        try:
            result = runner.simulate(
                start_values=start_values,
                stop_time=stop_time,
                output_interval=interval,
                output=list(output),
            )
        except Exception as error:  # the unit returned fmi2Discard/fmi2Error
            return math.inf, math.inf, None, str(error)
        best = min(best, time.perf_counter() - started)
        best_cpu = min(best_cpu, time.thread_time() - cpu_started)
    return best, best_cpu, result, ""


# -- the reference ---------------------------------------------------------------------


def reference_tip(omega_s: float, stop_time: float = 30.0) -> tuple[np.ndarray, np.ndarray]:
    """The in-plane tip deflection of Kane's spin-up to ``omega_s`` (4, 6 or 10 rad/s) on
    the 0.01 s grid up to ``stop_time``: the converged reference shipped with the package
    (``kane_4``, ``kane_6``, ``kane_10``; estimated error ≤ 2.3e-9 m), the one the error
    budgets of ``--error-budget`` are kept against."""
    converged = load_converged(f"kane_{omega_s:g}")
    keep = converged.t <= stop_time + 1e-9
    return converged.t[keep], converged.tip_v[keep]


def max_error(times: np.ndarray, values: np.ndarray, ref_t: np.ndarray, ref_v: np.ndarray) -> float:
    """Largest |values − reference| over the common times (inf if anything is non-finite)."""
    n = min(len(times), len(ref_t))
    if n == 0 or not np.allclose(times[:n], ref_t[:n], atol=1e-9):
        raise ValueError("time grids of the run and the reference differ")
    difference = np.abs(np.asarray(values[:n]) - np.asarray(ref_v[:n]))
    if not np.all(np.isfinite(difference)):
        return math.inf
    return float(difference.max())


# -- peers on the same equations ---------------------------------------------------------


def cvodes_timer(model: Model, stop_time: float, interval: float, rtol: float) -> Callable:
    """A CVODES integrator set up exactly as :func:`fmubeam.runtime.oracle.simulate_model` does;
    returns a function that runs it once and gives (tip.v on the output grid)."""
    times = np.linspace(0.0, stop_time, round(stop_time / interval) + 1)
    p = np.array(model.parameter_values())
    x0 = np.array(model.initial_state())
    nominal = np.array([v.nominal for v in model.states])
    z = ca.MX.sym("z", x0.size)
    xdot = ca.substitute(model.xdot, model.x, z * nominal) / nominal
    dae = {"x": z, "t": model.t, "u": model.u, "p": model.p, "ode": xdot}
    options = {"abstol": rtol, "reltol": rtol, "max_num_steps": 1_000_000}
    integrator = ca.integrator("bench", "cvodes", dae, 0.0, times[1:], options)
    output = model.output_function
    tip_index = model.output_names.index("tip.v")
    u = np.zeros((model.u.numel(), times.size))
    p_columns = np.repeat(p[:, None], times.size, axis=1)
    outputs_on_grid = output.map(times.size)

    def run() -> np.ndarray:
        solution = integrator(x0=x0 / nominal, p=p, u=u[:, :-1] if u.size else ca.DM())
        states = np.hstack([x0[:, None], np.array(solution["xf"]) * nominal[:, None]])
        y = np.array(outputs_on_grid(times[None, :], states, u, p_columns))
        return y[tip_index]

    return run


def solve_ivp_timer(
    model: Model, stop_time: float, interval: float, method: str, rtol: float
) -> Callable:
    """SciPy's ``solve_ivp`` on the model's equations: right-hand side and Jacobian as
    CasADi functions called with numpy arrays."""
    from scipy.integrate import solve_ivp

    times = np.linspace(0.0, stop_time, round(stop_time / interval) + 1)
    p = np.array(model.parameter_values())
    x0 = np.array(model.initial_state())
    nominal = np.array([v.nominal for v in model.states])
    u_columns = np.zeros((model.u.numel(), times.size))
    p_columns = np.repeat(p[:, None], times.size, axis=1)
    xdot = model.ode_function(model.t, model.x, u_columns[:, 0], p)
    rhs = ca.Function("rhs", [model.t, model.x], [xdot])
    jacobian = ca.Function("rhs_jacobian", [model.t, model.x], [ca.jacobian(xdot, model.x)])
    outputs_on_grid = model.output_function.map(times.size)
    tip_index = model.output_names.index("tip.v")

    def f(t: float, x: np.ndarray) -> np.ndarray:
        return rhs(t, x).full().ravel()

    def jac(t: float, x: np.ndarray) -> np.ndarray:
        return jacobian(t, x).full()

    def run() -> np.ndarray:
        solution = solve_ivp(
            f,
            (0.0, stop_time),
            x0,
            method=method,
            t_eval=times,
            rtol=rtol,
            atol=rtol * nominal,
            jac=None if method == "RK45" else jac,
        )
        if not solution.success or solution.y.shape[1] != times.size:
            return np.full(times.size, np.nan)
        y = np.array(outputs_on_grid(times[None, :], solution.y, u_columns, p_columns))
        return y[tip_index]

    return run


def best_time(run: Callable[[], np.ndarray], repeats: int) -> tuple[float, float, np.ndarray]:
    """Shortest wall and CPU time of ``repeats`` calls and the last result."""
    best = best_cpu = math.inf
    result = np.array([])
    for _ in range(repeats):
        started, cpu_started = time.perf_counter(), time.thread_time()
        result = run()
        best = min(best, time.perf_counter() - started)
        best_cpu = min(best_cpu, time.thread_time() - cpu_started)
    return best, best_cpu, result


def write_markdown_table(rows: list[dict], columns: Sequence[str], formats: dict[str, str]) -> str:
    """A Markdown table of ``rows`` (dicts) restricted to ``columns``."""
    lines = ["| " + " | ".join(columns) + " |", "|" + "---|" * len(columns)]
    for row in rows:
        cells = []
        for column in columns:
            value = row.get(column, "")
            fmt = formats.get(column)
            cells.append(
                format(value, fmt) if fmt and isinstance(value, int | float) else str(value)
            )
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"
