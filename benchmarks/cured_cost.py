"""Run cost of the cured DF-1 units (`hanagud_sarkar`, `nonlinear`) against `kane`.

Each unit is built for Kane's spin-up profile (R = 0, outputs tip.u, tip.v) and run for
30 s (output every 0.01 s) on Wu & Haug's beam spun up to 10 rad/s, set at run time. For
each solver the cheapest setting whose *solver error* (largest |tip.v| difference over the
run against the same unit with Radau IIA at rtol = atol = 1e-11) is at most 1e-6 m is
kept: Radau and DOPRI5 over rtol = atol = 1e-5 … 1e-9, RK4 over the steps 10, 5, 4, 2.5,
2, 1 ms. The CPU time is the least of three runs through one reused instance; the
right-hand-side evaluations (f) are the unit's own solver counts. The model's error
(largest |tip.v error| against the converged reference over the five benchmark cases,
Radau at 1e-10) is compared with the cured formulations' floors published by
``benchmarks/accuracy.py`` (their error with 8 modes, ``results/accuracy.csv``).

Levers, side by side: the axial strain coordinates quasi-static (condensed, the
right-hand side solving for them) or states; the mass points' equations as MX (loops and
calls) or expanded to straight-line SX code (the mechanics only, or with a condensed axial
field the whole right-hand side and outputs); the number of mass points; the
condensation's axial-rate pass; the compiler's -O2 or -O3.

    python -m benchmarks cured_cost [--quick] [--csv PATH]

writes benchmarks/results/cured_cost_levers.csv (``--quick``: cured_cost_default.csv) and
prints the tables of benchmarks/README.md.
"""

from __future__ import annotations

import argparse
import csv
import functools
import os
import platform
import resource
import tempfile
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path

import casadi as ca
import numpy as np

from benchmarks.outputs import RESULTS_DIR
from fmubeam.fmu import build as fmu_build
from fmubeam.fmu import build_fmu
from fmubeam.fmu.cost import BuildTooLargeError
from fmubeam.model import assembly, point_assembly, pointwise
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import preset
from fmubeam.model.condensation import QuasiStatic, quasi_static_solution
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.reference.converged import CASES as CONVERGED
from fmubeam.studies.reference.converged import load_converged

ROOT = Path(__file__).resolve().parents[1]
RK4, DOPRI5, RADAU5 = 0, 1, 2
TOLERANCES = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9)
STEPS = (0.01, 0.005, 0.004, 0.0025, 0.002, 0.001)
BUDGET = 1e-6
CASES = {n: (c.beam_preset, c.Omega_s) for n, c in CONVERGED.items() if c.free_hub_J is None}


@dataclass(frozen=True)
class Variant:
    """One way of building a unit: the levers of the module docstring."""

    label: str
    expand: bool = True  # states: the mechanics as SX (the default)
    full_sx: bool = False  # condensed: the whole right-hand side and outputs as SX
    axial_field: str = "auto"
    points: int | None = None  # None: the default rule of fmubeam.model.pointwise
    rate_passes: int = 1
    flags: str = "-O2"


@dataclass
class Row:
    formulation: str
    inplane: int
    axial: int
    variant: str
    states: int
    build_cpu: float
    solver: str
    setting: str
    solver_error: float
    rhs_evaluations: int
    run_cpu: float
    model_error: float


def beam_values(name: str) -> dict[str, float]:
    beam = preset(name)
    return {"beam.L": beam.L, "beam.rhoA": beam.rhoA, "beam.EI": beam.EI, "beam.EA": beam.EA}


START = {**beam_values("wu_haug1988"), "spinup.Omega_s": 10.0}


class _Levers:
    """Set the variant's levers for building (module settings restored on exit)."""

    def __init__(self, variant: Variant) -> None:
        self.variant = variant

    def __enter__(self) -> None:
        v = self.variant
        self.saved = (point_assembly.EXPANDED_POINT_STRAINS, pointwise.MIN_POINTS,
                      pointwise.DF1_MIN_POINTS, pointwise.EXTRA_POINTS,
                      pointwise.DF1_EXTRA_POINTS, assembly.QuasiStatic,
                      fmu_build.COMPILE_FLAGS)  # fmt: skip
        self.saved += (assembly.quasi_static_solution, assembly.qr_solve,
                       point_assembly.EXPAND_CONDENSED)  # fmt: skip
        point_assembly.EXPAND_CONDENSED = v.full_sx
        if not v.expand:
            point_assembly.EXPANDED_POINT_STRAINS = ()
        if v.full_sx:  # a linear solve that expands to SX
            assembly.quasi_static_solution = functools.partial(
                quasi_static_solution, linear_solver="symbolicqr"
            )
            assembly.qr_solve = lambda m: ca.solve(m.M, m.rhs, "symbolicqr")
        if v.points is not None:  # that many points whatever the modes
            pointwise.MIN_POINTS, pointwise.EXTRA_POINTS = v.points, 0
            pointwise.DF1_MIN_POINTS, pointwise.DF1_EXTRA_POINTS = v.points, 0
        pointwise.point_kinematics.cache_clear()
        assembly.QuasiStatic = functools.partial(QuasiStatic, rate_passes=v.rate_passes)
        fmu_build.COMPILE_FLAGS = (v.flags, *fmu_build.COMPILE_FLAGS[1:])

    def __exit__(self, *_) -> None:
        (point_assembly.EXPANDED_POINT_STRAINS, pointwise.MIN_POINTS, pointwise.DF1_MIN_POINTS,
         pointwise.EXTRA_POINTS, pointwise.DF1_EXTRA_POINTS,
         assembly.QuasiStatic, fmu_build.COMPILE_FLAGS,
         assembly.quasi_static_solution, assembly.qr_solve,
         point_assembly.EXPAND_CONDENSED) = self.saved  # fmt: skip
        pointwise.point_kinematics.cache_clear()


def _children_cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def build(key: str, modes: Modes, variant: Variant) -> tuple[Path, int, float]:
    """The unit, its number of states and its cold build CPU (this process and compiler)."""
    with _Levers(variant):
        cpu, compiler = time.process_time(), _children_cpu()
        model = build_model(key, "kane1987", HubMotion(Omega_s=4.0), modes,
                            outputs=["tip.u", "tip.v"],
                            fixed={"hub.R": 0.0, "hub.J": 0.0})  # fmt: skip
        if variant.full_sx:
            arguments = [model.t, model.x, model.u, model.p]
            model = replace(
                model,
                xdot=ca.Function("ode_sx", arguments, [model.xdot]).expand()(*arguments),
                y=ca.Function("outputs_sx", arguments, [model.y]).expand()(*arguments),
            )
        folder = Path(tempfile.mkdtemp(prefix="cured-cost-"))
        path = build_fmu(model, cache_dir=folder)
        seconds = time.process_time() - cpu + _children_cpu() - compiler
    return path, len(model.states), seconds


def _run(runner: UnitRunner, settings: dict, start: dict = START) -> tuple[np.ndarray, float, int]:
    """tip.v, CPU time and right-hand-side evaluations of one 30 s run."""
    runner.log.records.clear()
    runner.fmu.setDebugLogging(True, ["logSolver"])
    cpu = time.process_time()
    result = runner.simulate(stop_time=30.0, output_interval=0.01,
                             start_values={**start, **settings})  # fmt: skip
    cpu = time.process_time() - cpu
    runner.fmu.setDebugLogging(False, [])
    evaluations = sum(
        int(record.message.split(" f, ")[0].rsplit(" ", 1)[1])
        for record in runner.log.records
        if " f, " in record.message and "totals" not in record.message
    )
    return np.asarray(result["tip.v"]), cpu, evaluations


def _timed(runner: UnitRunner, settings: dict) -> tuple[np.ndarray, float, int]:
    tip, _, evaluations = _run(runner, settings)
    cpu = []
    for _ in range(3):
        began = time.process_time()
        runner.simulate(stop_time=30.0, output_interval=0.01, start_values={**START, **settings})
        cpu.append(time.process_time() - began)
    return tip, min(cpu), evaluations


def ladders(stiff: bool) -> list[tuple[str, list[tuple[str, dict]]]]:
    """(solver, settings from cheapest to dearest); explicit methods skipped on stiff units."""

    def tolerance(method: int, value: float) -> dict:
        return {"solver.method": method, "solver.rtol": value, "solver.atol": value}

    solvers = [("Radau", [(f"{t:g}", tolerance(RADAU5, t)) for t in TOLERANCES])]
    if not stiff:
        solvers.append(("DOPRI5", [(f"{t:g}", tolerance(DOPRI5, t)) for t in TOLERANCES]))
        solvers.append(("RK4", [(f"h = {1e3 * h:g} ms", {"solver.method": RK4, "solver.step": h})
                                for h in STEPS]))  # fmt: skip
    return solvers


def model_error(runner: UnitRunner) -> float:
    """Largest |tip.v error| against the converged reference over the five cases."""
    worst = 0.0
    for case, (beam, omega) in CASES.items():
        start = {**beam_values(beam), "spinup.Omega_s": omega}
        settings = {"solver.method": RADAU5, "solver.rtol": 1e-10, "solver.atol": 1e-10}
        tip, _, _ = _run(runner, settings, start)
        worst = max(worst, float(np.max(np.abs(tip - load_converged(case).tip_v))))
    return worst


Chosen = tuple[Row, Path, dict]


def measure(key: str, modes: Modes, variant: Variant, with_error: bool) -> list[Chosen]:
    """Build the unit and find, per solver, the cheapest setting within the budget."""
    try:
        path, states, seconds = build(key, modes, variant)
    except BuildTooLargeError as error:  # the package's build limits refuse it
        print(f"{key} {variant.label}: {error}", flush=True)
        estimate = str(error).split(" would take ")[1].split(" (")[0]
        return [(Row(key, modes.inplane, modes.axial, variant.label, 0, np.nan, "not built",
                     f"estimated {estimate}", np.nan, 0, np.nan, np.nan), Path(), {})]  # fmt: skip
    rows = []
    stiff = states > 2 * modes.inplane  # axial coordinates as states
    with UnitRunner(str(path), logging_on=True, keep_log=None) as runner:
        error = model_error(runner) if with_error else np.nan
        tight, _, _ = _run(runner, {"solver.method": RADAU5, "solver.rtol": 1e-11,
                                    "solver.atol": 1e-11})  # fmt: skip
        for solver, ladder in ladders(stiff):
            for setting, values in ladder:
                try:
                    tip, cpu, evaluations = _timed(runner, values)
                except Exception:  # an explicit method beyond its stability limit
                    continue
                difference = float(np.max(np.abs(tip - tight)))
                if difference <= BUDGET:
                    row = Row(key, modes.inplane, modes.axial, variant.label, states, seconds,
                              solver, setting, difference, evaluations, cpu, error)  # fmt: skip
                    rows.append((row, path, values))
                    print(row, flush=True)
                    break
    return rows


def retime(chosen: list[Chosen], rounds: int = 5) -> None:
    """The run CPU of every chosen setting again, the least of ``rounds`` rounds that run
    every unit in turn, so that a change of the machine's load falls on all of them."""
    runners = {path: UnitRunner(str(path)) for row, path, _ in chosen if row.solver != "not built"}
    best = {id(row): np.inf for row, _, _ in chosen}
    try:
        for _ in range(rounds):
            for row, path, values in chosen:
                if path in runners:
                    began = time.process_time()
                    runners[path].simulate(stop_time=30.0, output_interval=0.01,
                                           start_values={**START, **values})  # fmt: skip
                    best[id(row)] = min(best[id(row)], time.process_time() - began)
    finally:
        for runner in runners.values():
            runner.close()
    for row, path, _ in chosen:
        if path in runners:
            row.run_cpu = best[id(row)]


DEFAULT = Variant("SX mechanics, axial states, 8 points (new default)")
CURED = (
    Variant("MX, quasi-static (before)", axial_field="quasi_static", points=12),
    Variant("SX, quasi-static", axial_field="quasi_static", full_sx=True, points=12),
    Variant("SX mechanics, axial states, 12 points", points=12),
)
LEVERS = (
    Variant("MX, axial states", expand=False, points=12),
    Variant("SX, axial states", full_sx=True, points=12),
    Variant("SX mechanics, axial states, -O3", flags="-O3", points=12),
    DEFAULT,
    Variant(
        "MX, quasi-static, no axial-rate pass", axial_field="quasi_static", rate_passes=0, points=12
    ),
)


def grid(quick: bool) -> list[tuple[str, Modes, Variant, bool]]:
    """kane, the cured formulations in every variant of CURED (6 and 4 modes) and the
    levers (hanagud_sarkar 6 + 3); ``quick``: kane and the new default only."""
    runs = [("kane", Modes(inplane=n, axial=a), Variant("modal SX (as shipped)"), False)
            for n, a in ((6, 4), (4, 3))]  # fmt: skip
    for key in ("hanagud_sarkar", "nonlinear"):
        for n in (6, 4):
            for variant in (DEFAULT,) if quick else CURED:
                modes = Modes(inplane=n, axial=3, axial_field=variant.axial_field)
                runs.append((key, modes, variant, True))
    if not quick:
        for variant in LEVERS:
            modes = Modes(inplane=6, axial=3, axial_field=variant.axial_field)
            runs.append(("hanagud_sarkar", modes, variant, variant is DEFAULT))
    return runs


def table(rows: list[Row]) -> list[str]:
    kane = {r.inplane: r.run_cpu for r in rows if r.formulation == "kane" and r.solver == "Radau"}
    lines = [
        "| unit | variant | states | cold build CPU (s) | solver at ≤ 1e-6 m | solver error (m) "
        "| f | 30 s run CPU (s) | × kane 6 + 4 | model error, 5 cases (m) |",
        "|---|---|---:|---:|---|---:|---:|---:|---:|---:|",
    ]
    for r in rows:
        if r.solver == "not built":
            lines.append(f"| `{r.formulation}` {r.inplane} + {r.axial} | {r.variant} | | "
                         f"refused: {r.setting} | | | | | | |")  # fmt: skip
            continue
        ratio = r.run_cpu / kane[6] if 6 in kane else np.nan
        error = "" if np.isnan(r.model_error) else f"{r.model_error:.2e}"
        lines.append(
            f"| `{r.formulation}` {r.inplane} + {r.axial} | {r.variant} | {r.states} | "
            f"{r.build_cpu:.1f} | {r.solver}, {r.setting} | {r.solver_error:.1e} | "
            f"{r.rhs_evaluations} | {r.run_cpu:.3f} | {ratio:.1f} | {error} |"
        )
    return lines


def measure_grid(runs: list[tuple[str, Modes, Variant, bool]], path: Path) -> None:
    """Measure every (formulation, modes, variant, with model error) of ``runs``, retime the
    chosen settings in rounds, write the rows to ``path`` and print the table."""
    began = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    load = os.getloadavg()
    chosen: list[Chosen] = []
    for key, modes, variant, with_error in runs:
        chosen += measure(key, modes, variant, with_error)
    retime(chosen)
    rows = [row for row, _, _ in chosen]
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(Row.__annotations__))
        writer.writeheader()
        writer.writerows(asdict(r) for r in rows)
    print(f"{began}, {platform.python_version()}, {os.cpu_count()} cores, load average "
          f"{load[0]:.1f} at the start, {os.getloadavg()[0]:.1f} at the end")  # fmt: skip
    print("\n".join(table(rows)))


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="kane and the new default only")
    parser.add_argument("--csv", type=Path, default=None, help="default: see above")
    args = parser.parse_args()
    name = "cured_cost_default.csv" if args.quick else "cured_cost_levers.csv"
    args.csv = args.csv or RESULTS_DIR / name
    measure_grid(grid(args.quick), args.csv)


if __name__ == "__main__":
    main()
