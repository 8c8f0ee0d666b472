"""Stress tests of numerical stability: where each formulation and unit solver stays stable
and accurate.

Every run is driven by the C driver (:mod:`common`), which records the status of every
``fmi2DoStep``. A run is

- ``fail``: the unit returned fmi2Discard/fmi2Error (a reported failure, as it should);
- ``unbounded``: every step succeeded but the tip left |tip.v| < L (physically divergent);
- ``stable``: bounded; ``accurate`` if its largest tip error against the reference is
  within 2 % of the reference's largest |tip.v| (or the drift bound of the test);
- ``BUG``: a non-finite output although every step reported success (must never happen).

Tests: spin rate swept far beyond the first bending frequency; growing stiffness (axial
modes, EA × 10, × 100); RK4 step sizes up to failure; 1000 s of free steady spin with
τ = 0 (energy and angular-momentum drift); fast spin-ups (T_s down to 0.5 s); random
bounded hub-rate inputs (seeded).

    python -m benchmarks stress            # every test (about 20 min on 2 cores)
    python -m benchmarks stress --quick    # a few minutes
"""

from __future__ import annotations

import argparse
import csv
import math
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import casadi as ca
import numpy as np

from benchmarks.common import RESULTS_DIR, CUnit, axial_modes_for, build_unit, solver_start_values
from benchmarks.outputs import csv_rows
from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.linear import equilibrium
from fmubeam.model.modes import Modes
from fmubeam.studies.reference import simulate_reference

BEAM = preset("kane1987")
INPLANE = 4
SOLVERS = (("RK4", 8), ("DOPRI5", 1e-6), ("Radau5", 1e-6))
ACCURACY = 0.02
# Adaptive solver steps allowed per communication step: beyond it the unit reports a failure
# ("cost"), which keeps explicit solvers on very stiff models from running for minutes.
STEP_BUDGET = 300
FIELDS = (
    "test",
    "formulation",
    "solver",
    "setting",
    "parameter",
    "value",
    "status",
    "verdict",
    "error",
    "relative_error",
    "drift_H",
    "drift_E",
    "c_s",
    "stiffness_ratio",
    "message",
)
SPINUP_OUTPUTS = ("tip.v", "tip.u", "H", "energy.kinetic", "energy.strain")


def stress_solver(solver: str, setting: float, budget: int = STEP_BUDGET) -> dict[str, float]:
    """Solver start values with the step budget of the stress tests."""
    return {**solver_start_values(solver, setting), "solver.max_steps": budget}


def available_outputs(key: str, hub: HubMotion, wanted: tuple[str, ...]) -> tuple[str, ...]:
    """The wanted outputs that exist for this formulation and hub motion."""
    model = build_model(key, BEAM, hub, Modes(inplane=1, axial=1))
    return tuple(name for name in wanted if name in model.output_names)


def verdict(run, reference_v: np.ndarray | None) -> tuple[str, float, float]:
    """(verdict, absolute tip error, relative tip error) of one C-driven run."""
    if run.silent_nonfinite:
        return "BUG", math.nan, math.nan
    if not run.ok:
        return ("cost" if "max_steps" in run.message else "fail"), math.nan, math.nan
    tip = run.outputs["tip.v"]
    if np.max(np.abs(tip)) >= BEAM.L:
        return "unbounded", math.inf, math.inf
    if reference_v is None:
        return "stable", math.nan, math.nan
    n = min(tip.size, reference_v.size)
    error = float(np.max(np.abs(tip[:n] - reference_v[:n])))
    relative = error / float(np.max(np.abs(reference_v[:n])))
    return ("accurate" if relative <= ACCURACY else "stable"), error, relative


def row_of(
    test: str,
    key: str,
    solver: str,
    setting: float,
    parameter: str,
    value: float,
    run,
    reference_v: np.ndarray | None,
) -> dict:
    label, error, relative = verdict(run, reference_v)
    return {
        "test": test,
        "formulation": key,
        "solver": solver,
        "setting": setting,
        "parameter": parameter,
        "value": value,
        "status": run.status,
        "verdict": label,
        "error": error,
        "relative_error": relative,
        "drift_H": math.nan,
        "drift_E": math.nan,
        "c_s": run.cpu_seconds,
        "stiffness_ratio": math.nan,
        "message": run.message[:200],
    }


def spinup_unit(key: str, axial: int | None = None) -> CUnit:
    hub = HubMotion("spinup")
    modes = Modes(inplane=INPLANE, axial=axial or axial_modes_for(key))
    _, path, _ = build_unit(key, modes, hub, available_outputs(key, hub, SPINUP_OUTPUTS))
    return CUnit.load(path)


def spinup_values(unit: CUnit, omega_s: float, t_s: float = 15.0) -> dict[str, float]:
    values = {"spinup.Omega_s": omega_s, "spinup.T_s": t_s}
    if "likins.Omega" in unit.value_references:
        values["likins.Omega"] = omega_s
    return values


def reference_spinup(omega_s: float, t_s: float, stop_time: float) -> np.ndarray:
    """The reference at its documented resolution (16 elements, 10 ms): enough for 2 %."""
    result = simulate_reference(
        BEAM,
        HubMotion("spinup", Omega_s=omega_s, T_s=t_s),
        t_end=stop_time,
        n_elements=16,
        dt=0.01,
        output_interval=0.01,
    )
    return result.tip_v


def test_spin_rate(rates: tuple[float, ...], stop_time: float) -> list[dict]:
    """Ω_s swept from below to far above the first bending frequency (3.8 rad/s)."""
    rows = []
    references = {omega: reference_spinup(omega, 15.0, stop_time) for omega in rates}
    for key in formulations.KEYS:
        unit = spinup_unit(key)
        for omega in rates:
            for solver, setting in SOLVERS:
                start = {**spinup_values(unit, omega), **stress_solver(solver, setting)}
                run = unit.run(start, stop_time)
                rows.append(
                    row_of(
                        "spin_rate", key, solver, setting, "Omega_s", omega, run, references[omega]
                    )
                )
        print(f"spin rate: {key} done", flush=True)
    return rows


def stiffness_ratio(model, ea: float) -> float:
    """|λ|max / |λ|min of the linearised equations at rest with EA = ``ea``."""
    values = model.parameter_values({"beam.EA": ea})
    jacobian = ca.Function(
        "stiffness",
        [model.x],
        [
            ca.jacobian(
                model.ode_function(0.0, model.x, ca.DM.zeros(model.u.numel()), values), model.x
            )
        ],
    )
    eigenvalues = np.abs(np.linalg.eigvals(np.array(jacobian(model.initial_state()))))
    eigenvalues = eigenvalues[eigenvalues > 1e-9]
    return float(eigenvalues.max() / eigenvalues.min())


def test_stiffness(
    axial_counts: tuple[int, ...], ea_factors: tuple[float, ...], stop_time: float
) -> list[dict]:
    """More axial modes and a stiffer bar: the explicit solvers must fail loudly or slow down;
    the implicit one should keep its cost."""
    rows = []
    omega = 4.0
    axial_keys = [k for k in formulations.KEYS if formulations.get(k).has_axial_field]
    ea_nominal = BEAM.EA
    references = {1.0: reference_spinup(omega, 15.0, stop_time)}
    for factor in ea_factors:
        if factor not in references:
            stiff_beam = replace(BEAM, EA=ea_nominal * factor)
            references[factor] = simulate_reference(
                stiff_beam,
                HubMotion("spinup", Omega_s=omega),
                t_end=stop_time,
                n_elements=16,
                dt=0.01,
                output_interval=0.01,
            ).tip_v
    for key in axial_keys:
        for axial in axial_counts:
            modes = Modes(inplane=INPLANE, axial=axial)
            model, path, _ = build_unit(key, modes, HubMotion("spinup"), ("tip.v",))
            unit = CUnit.load(path)
            for factor in ea_factors:
                ratio = stiffness_ratio(model, ea_nominal * factor)
                for solver, setting in SOLVERS:
                    start = {
                        **spinup_values(unit, omega),
                        "beam.EA": ea_nominal * factor,
                        **stress_solver(solver, setting),
                    }
                    run = unit.run(start, stop_time)
                    row = row_of(
                        "stiffness",
                        key,
                        solver,
                        setting,
                        "axial x EA factor",
                        axial * 1000 + factor,
                        run,
                        references[factor],
                    )
                    row["parameter"] = f"axial={axial} EA x{factor:g}"
                    row["stiffness_ratio"] = ratio
                    rows.append(row)
        print(f"stiffness: {key} done", flush=True)
    return rows


def test_step_size(substeps: tuple[int, ...], stop_time: float) -> list[dict]:
    """RK4 with fewer and fewer substeps per 10 ms until it fails; the adaptive solvers with
    longer communication steps."""
    rows = []
    omega = 4.0
    reference = reference_spinup(omega, 15.0, stop_time)
    for key in formulations.KEYS:
        unit = spinup_unit(key)
        for count in substeps:
            start = {**spinup_values(unit, omega), **stress_solver("RK4", count)}
            run = unit.run(start, stop_time)
            row = row_of("step_size", key, "RK4", count, "h (s)", 0.01 / count, run, reference)
            row["setting"] = 0  # the step is the swept value: one line per formulation
            rows.append(row)
        for solver, setting in SOLVERS[1:]:
            for interval in (0.01, 0.1, 0.5):
                start = {**spinup_values(unit, omega), **stress_solver(solver, setting)}
                run = unit.run(start, stop_time, interval=interval)
                stride = round(interval / 0.01)
                rows.append(
                    row_of(
                        "step_size",
                        key,
                        solver,
                        setting,
                        "communication step (s)",
                        interval,
                        run,
                        reference[::stride],
                    )
                )
        print(f"step size: {key} done", flush=True)
    return rows


def steady_start(key: str, modes: Modes, spin: float, bending_amplitude: float) -> dict:
    """Start values: the steady-spin equilibrium at ``spin`` plus a bending vibration of
    first-mode amplitude ``bending_amplitude`` (tip about twice that), with the axial
    coordinates re-balanced for the bent shape so that the stiff axial modes start quiet."""
    steady = build_model(key, BEAM, HubMotion("constant", Omega=spin), modes)
    parameters = {"likins.Omega": spin} if "likins.Omega" in steady.parameter_names else None
    state = np.ravel(equilibrium(steady, parameters=parameters))
    names = steady.state_names
    positions = len(names) // 2
    state[names.index("q.v[1]")] += bending_amplitude
    axial = [i for i, name in enumerate(names[:positions]) if not name.startswith(("q.v", "q.w"))]
    if axial:
        unknowns = ca.MX.sym("axial", len(axial))
        entries = [ca.MX(value) for value in state]
        for j, i in enumerate(axial):
            entries[i] = unknowns[j]
        accelerations = steady.ode_function(
            0.0,
            ca.vertcat(*entries),
            ca.DM.zeros(steady.u.numel()),
            steady.parameter_values(parameters),
        )[positions:]
        residual = ca.Function("axial_balance", [unknowns], [accelerations[axial]])
        solver = ca.rootfinder("axial_balance_solver", "newton", residual, {"abstol": 1e-12})
        state[axial] = np.ravel(np.array(solver(state[axial])))
    start = dict(zip(names, state.tolist(), strict=True))
    start["hub.omega"] = spin
    return start


def test_long_free_spin(stop_time: float, interval: float = 0.1) -> list[dict]:
    """Free hub (J = 40 kg m²), τ = 0, steady spin at 4 rad/s with a 4 cm tip vibration:
    H and the total energy must stay constant over ``stop_time``."""
    rows = []
    hub = HubMotion("free", J=40.0)
    wanted = ("tip.v", "H", "energy.kinetic", "energy.strain")
    solvers = (("RK4", 4), ("DOPRI5", 1e-8), ("Radau5", 1e-8))
    for key in formulations.KEYS:
        outputs = available_outputs(key, hub, wanted)
        modes = Modes(inplane=INPLANE, axial=axial_modes_for(key))
        _, path, _ = build_unit(key, modes, hub, outputs)
        unit = CUnit.load(path)
        initial = steady_start(key, modes, 4.0, 0.02)
        for solver, setting in solvers:
            start = {**initial, **stress_solver(solver, setting, 10 * STEP_BUDGET)}
            if solver == "RK4":  # 4 substeps per 0.01 s, whatever the communication step
                start["solver.substeps"] = int(setting * interval / 0.01)
            if "likins.Omega" in unit.value_references:
                start["likins.Omega"] = 4.0
            run = unit.run(
                start,
                stop_time,
                interval=interval,
                inputs={"hub.torque": np.zeros(round(stop_time / interval))},
            )
            row = row_of("long_free_spin", key, solver, setting, "t_end (s)", stop_time, run, None)
            if run.ok and "H" in run.outputs:
                h = run.outputs["H"]
                row["drift_H"] = float(np.max(np.abs(h - h[0])) / abs(h[0]))
                if "energy.kinetic" in run.outputs and "energy.strain" in run.outputs:
                    energy = run.outputs["energy.kinetic"] + run.outputs["energy.strain"]
                    row["drift_E"] = float(np.max(np.abs(energy - energy[0])) / abs(energy[0]))
                if row["verdict"] == "stable" and row["drift_H"] <= 1e-6:
                    row["verdict"] = "accurate"
            rows.append(row)
        print(f"long free spin: {key} done", flush=True)
    return rows


def test_fast_spinup(spinup_times: tuple[float, ...], stop_time: float) -> list[dict]:
    """Kane's profile at Ω_s = 4 rad/s completed in T_s down to 0.5 s."""
    rows = []
    omega = 4.0
    references = {t_s: reference_spinup(omega, t_s, stop_time) for t_s in spinup_times}
    for key in formulations.KEYS:
        unit = spinup_unit(key)
        for t_s in spinup_times:
            for solver, setting in SOLVERS:
                start = {**spinup_values(unit, omega, t_s), **stress_solver(solver, setting)}
                run = unit.run(start, stop_time)
                rows.append(
                    row_of(
                        "fast_spinup", key, solver, setting, "T_s (s)", t_s, run, references[t_s]
                    )
                )
        print(f"fast spin-up: {key} done", flush=True)
    return rows


def random_rate(seed: int, bound: float = 6.0) -> tuple[Callable, Callable]:
    """A smooth random spin rate |ω| ≤ ``bound`` (sum of sines, seeded) and its derivative."""
    generator = np.random.default_rng(seed)
    frequencies = generator.uniform(0.05, 1.0, 6)
    amplitudes = generator.uniform(0.0, 1.0, 6)
    amplitudes *= bound / amplitudes.sum()
    phases = generator.uniform(0, 2 * np.pi, 6)

    def omega(t):
        t = np.asarray(t, dtype=float)[..., None]
        return np.sum(amplitudes * (np.sin(frequencies * t + phases) - np.sin(phases)), axis=-1)

    def alpha(t):
        t = np.asarray(t, dtype=float)[..., None]
        return np.sum(amplitudes * frequencies * np.cos(frequencies * t + phases), axis=-1)

    return omega, alpha


def test_random_inputs(seeds: tuple[int, ...], stop_time: float) -> list[dict]:
    """Hub rate and acceleration as unit inputs, a seeded random bounded signal; the unit
    holds them over each 10 ms step, the reference samples them continuously."""
    rows = []
    hub = HubMotion("input")
    interval = 0.01
    times = np.arange(round(stop_time / interval)) * interval
    signals = {seed: random_rate(seed) for seed in seeds}
    references = {}
    for seed, (omega, alpha) in signals.items():
        references[seed] = simulate_reference(
            BEAM,
            hub,
            t_end=stop_time,
            n_elements=16,
            dt=0.01,
            output_interval=interval,
            omega=lambda t, f=omega: float(f(t)),
            alpha=lambda t, f=alpha: float(f(t)),
        ).tip_v
    for key in formulations.KEYS:
        outputs = available_outputs(key, hub, ("tip.v", "H", "hub.torque"))
        modes = Modes(inplane=INPLANE, axial=axial_modes_for(key))
        _, path, _ = build_unit(key, modes, hub, outputs)
        unit = CUnit.load(path)
        for seed, (omega, alpha) in signals.items():
            # sample at the middle of each step: the held value is then second-order accurate
            inputs = {
                "hub.omega": omega(times + interval / 2),
                "hub.alpha": alpha(times + interval / 2),
            }
            for solver, setting in SOLVERS:
                start = dict(stress_solver(solver, setting))
                if "likins.Omega" in unit.value_references:
                    start["likins.Omega"] = 6.0
                run = unit.run(start, stop_time, inputs=inputs)
                rows.append(
                    row_of(
                        "random_inputs", key, solver, setting, "seed", seed, run, references[seed]
                    )
                )
        print(f"random inputs: {key} done", flush=True)
    return rows


def region_table(rows: list[dict], test: str) -> str:
    """Markdown: one line per formulation-solver pair, one column per swept value."""
    test_rows = [r for r in rows if r["test"] == test]
    if not test_rows:
        return ""
    columns = []
    for r in test_rows:
        column = (r["parameter"], r["value"])
        if column not in columns:
            columns.append(column)
    short = {
        "accurate": "acc",
        "stable": "stab",
        "unbounded": "UNB",
        "fail": "FAIL",
        "cost": "COST",
        "BUG": "BUG",
    }
    header = [
        "formulation",
        "solver",
        *[f"{p} {v:g}" if "axial=" not in p else p for p, v in columns],
    ]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    pairs = []
    for r in test_rows:
        if (r["formulation"], r["solver"], r["setting"]) not in pairs:
            pairs.append((r["formulation"], r["solver"], r["setting"]))
    for key, solver, setting in pairs:
        cells = []
        for parameter, value in columns:
            match = [
                r
                for r in test_rows
                if (r["formulation"], r["solver"], r["setting"], r["parameter"], r["value"])
                == (key, solver, setting, parameter, value)
            ]
            if not match:
                cells.append("")
                continue
            r = match[0]
            cell = short[r["verdict"]]
            if test == "long_free_spin" and math.isfinite(r["drift_H"]):
                cell += f" H {r['drift_H']:.1e} E {r['drift_E']:.1e}"
            elif test == "stiffness" and r["verdict"] != "fail":
                cell += f" {r['c_s'] * 1e3:.0f}ms"
            cells.append(cell)
        label = f"RK4 {int(setting)}/10ms" if solver == "RK4" else f"{solver} {setting:g}"
        if test == "step_size" and solver == "RK4":
            label = "RK4"
        lines.append("| " + " | ".join([key, label, *cells]) + " |")
    return "\n".join(lines) + "\n"


NUMERIC_FIELDS = (
    "setting",
    "value",
    "error",
    "relative_error",
    "drift_H",
    "drift_E",
    "c_s",
    "stiffness_ratio",
)
TESTS = ("spin_rate", "stiffness", "step_size", "long_free_spin", "fast_spinup", "random_inputs")


def read_rows(path: Path) -> list[dict]:
    """Rows of an earlier run (CSV), numbers restored."""
    if not path.exists():
        return []
    with path.open() as handle:
        rows = list(csv_rows(handle))
    for row in rows:
        for key in NUMERIC_FIELDS:
            row[key] = float(row.get(key) or "nan")
        row["status"] = int(row["status"])
    return rows


def report(rows: list[dict], quick: bool, stop_time: float) -> str:
    """The Markdown report of every test present in ``rows``."""
    text = [
        "# Stability stress tests" + (" (quick)" if quick else ""),
        "",
        f"Kane's beam, {INPLANE} in-plane modes (hanagud_sarkar and nonlinear 4 axial), "
        f"runs of {stop_time:g} s with a 0.01 s communication step unless stated. "
        "acc = accurate (tip error within 2 % of the reference's largest |tip.v|; long "
        "spin: H drift ≤ 1e-6), stab = bounded but less accurate, UNB = bounded steps "
        "but |tip.v| ≥ L, FAIL = the unit returned an error status (reported failure), "
        "COST = error status because more than solver.max_steps = "
        f"{STEP_BUDGET} solver steps were needed in one communication step, "
        "BUG = non-finite output without an error status. Stiffness cells give the C "
        "integration CPU time.",
        "",
    ]
    for name in TESTS:
        if any(r["test"] == name for r in rows):
            text += [f"## {name}", "", region_table(rows, name)]
        ratios = sorted(
            {
                (r["formulation"], r["parameter"], r["stiffness_ratio"])
                for r in rows
                if r["test"] == name == "stiffness"
            }
        )
        if ratios:
            text.append(
                "Stiffness ratio |λ|max/|λ|min of the linearised equations at rest: "
                + "; ".join(f"{k} {p}: {v:.3g}" for k, p, v in ratios)
            )
            text.append("")
    bugs = [r for r in rows if r["verdict"] == "BUG"]
    text += [f"Silent non-finite outputs (bugs): {len(bugs)} of {len(rows)} runs", ""]
    text += [
        f"- BUG: {r['test']} {r['formulation']} {r['solver']} {r['parameter']} {r['value']}"
        for r in bugs
    ]
    return "\n".join(text) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="fewer points, a few minutes")
    parser.add_argument(
        "--only",
        nargs="*",
        default=None,
        choices=TESTS,
        help="run only these tests, keeping the other tests' earlier results",
    )
    parser.add_argument("--replot", action="store_true", help="only redo the report from the CSV")
    args = parser.parse_args()
    quick = args.quick
    stop_time = 20.0 if quick else 30.0
    tests = {
        "spin_rate": lambda: test_spin_rate(
            (4.0, 10.0, 30.0) if quick else (2.0, 4.0, 6.0, 10.0, 15.0, 20.0, 30.0), stop_time
        ),
        "stiffness": lambda: test_stiffness(
            (1, 3) if quick else (1, 2, 4, 8),
            (1.0, 100.0) if quick else (1.0, 10.0, 100.0),
            stop_time,
        ),
        "step_size": lambda: test_step_size(
            (1, 2, 4, 8) if quick else (1, 2, 3, 4, 6, 8, 16), stop_time
        ),
        "long_free_spin": lambda: test_long_free_spin(200.0 if quick else 1000.0),
        "fast_spinup": lambda: test_fast_spinup(
            (15.0, 2.0, 0.5) if quick else (15.0, 5.0, 2.0, 1.0, 0.5), stop_time
        ),
        "random_inputs": lambda: test_random_inputs((1,) if quick else (1, 2, 3), stop_time),
    }
    suffix = "_quick" if quick else ""
    csv_path = RESULTS_DIR / f"stress{suffix}.csv"
    report_path = RESULTS_DIR / f"stress{suffix}.md"
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    rows = read_rows(csv_path) if (args.only or args.replot) else []
    for name in [] if args.replot else (args.only or list(TESTS)):
        new_rows = tests[name]()
        rows = [r for r in rows if r["test"] != name] + new_rows
        with csv_path.open("w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=FIELDS)
            writer.writeheader()
            writer.writerows(rows)
        report_path.write_text(report(rows, quick, stop_time))
    report_path.write_text(report(rows, quick, stop_time))
    print(report_path.read_text())


if __name__ == "__main__":
    main()
