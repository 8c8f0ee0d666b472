"""Every way of running the spin-up cases, side by side at equal error against the reference.

    python -m benchmarks peers                 # the four cases, targets 1e-3, 1e-4, 1e-5 m
    python -m benchmarks peers --quick         # Wu & Haug at 4 rad/s, two mode counts
    python -m benchmarks peers --no-exudyn     # without the finite-element peer
    python -m benchmarks peers --formulations exact vigneron   # some formulations only
    python -m benchmarks peers --targets 1e-5  # one target error only
    python -m benchmarks peers --cases kane_4 wu_haug_4   # some cases only

For each case (Wu & Haug's and Kane's beams spun up to 4 and 10 rad/s in 15 s, 30 s, tip
every 10 ms) and each target error (largest |tip.v − reference| over the run, against the
converged reference shipped with fmubeam, ``fmubeam.studies.reference.load_converged``,
estimated error ≤ 1e-8 m):

- units: every formulation of the registry (``fmubeam.model.formulations.KEYS``) with
  4, 5, 6 and 8 in-plane bending functions (1 and 4 axial functions where the formulation
  has an axial field), each run with its default solver (chosen from the model) and
  tighter settings while they bring the error down (by more than 10 %: otherwise the
  model error rules), Radau5 from rtol 1e-5 on (looser than its default 1e-6: a target may
  allow it), after an RK4 default also Radau5, in the C loop (the
  driver of ``benchmarks/common.py``); the cheapest unit within the target is then timed
  through FMPy (``fmpy.simulate_fmu`` on a reused, extracted instance: FMPy's own loop)
  and through fmubeam's runner (``UnitRunner.simulate``);
- CasADi's CVODES and SciPy's ``solve_ivp`` (Radau, LSODA) on the equations of that unit
  (the same model, set up as in ``benchmarks/common.py``), the cheapest tolerance of a
  ladder within the target;
- Exudyn with ANCF cable elements (``benchmarks/peer_codes/exudyn_ancf.run_exudyn``) at the
  cheapest elements and step its own study found within the target
  (``results/exudyn_cheapest.csv``), run again here.

Times are CPU times (thread, or process for Exudyn), shortest of ``--repeats`` for runs
under a second. Also measured: ``nonlinear`` 4 + 4 on Wu & Haug's 4 rad/s case with its
default solver against the wrapper before solvers kept their work
(``results/solver_reuse_baseline.csv``: Radau5 at 1e-8 through FMPy), at equal error
against the reference. Writes ``results/peers.csv`` (every run) and ``results/peers.md``
(the ratios, and which goals are met).
"""

from __future__ import annotations

import argparse
import csv
import itertools
import math
import os
import time
from pathlib import Path

import fmpy
import numpy as np

from benchmarks.common import (
    RESULTS_DIR,
    CUnit,
    best_time,
    cvodes_timer,
    max_error,
    solve_ivp_timer,
)
from benchmarks.outputs import csv_rows, source
from fmubeam.fmu import build_fmu
from fmubeam.fmu.defaults import choose_solver
from fmubeam.fmu.solver import BY_NAME, SolverMethod, SolverSettings
from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.reference import load_converged

CASES = {  # name -> (beam preset, Ω_s)
    "wu_haug_4": ("wu_haug1988", 4.0),
    "wu_haug_10": ("wu_haug1988", 10.0),
    "kane_4": ("kane1987", 4.0),
    "kane_10": ("kane1987", 10.0),
}
TARGETS = (1e-3, 1e-4, 1e-5)
BENDING = (4, 5, 6, 8)
AXIAL_COUNTS = (1, 4)  # axial functions tried where a formulation has an axial field
STOP_TIME, INTERVAL, T_S = 30.0, 0.01, 15.0
FIXED = {"hub.R": 0.0, "hub.J": 0.0}
PEER_TOLERANCES = (1e-4, 1e-5, 1e-6, 1e-8, 1e-10)
GOALS = {"Exudyn": 100.0, "CVODES": 2.0, "solve_ivp": 10.0}  # FMPy at least this much faster
NONLINEAR_BEFORE_MS = 269.8  # results/solver_reuse_baseline.csv: nonlinear 4+4, FMPy, 1e-8


def setting_label(settings: SolverSettings) -> str:
    """A solver setting's name in the tables: "RK4 <substeps>" or "Radau5 <rtol>" (the unit's
    default where the setting leaves it open)."""
    if settings.method == SolverMethod.RK4:
        return f"RK4 {settings.substeps or 1}"
    rtol = settings.rtol if settings.rtol is not None else BY_NAME["solver.rtol"].start
    return f"Radau5 {rtol:g}"


def ladders(choice: SolverSettings) -> list[list[tuple[str, SolverSettings]]]:
    """The default solver and tighter settings of the same kind (Radau5 from rtol 1e-5, one
    step looser than its default); after an RK4 default also Radau5 (with an expensive
    right-hand side its long steps can be cheaper at the same error; a Radau5 default is
    not followed by RK4, which the stiffness that made it the default holds to tiny
    steps)."""
    radau = [SolverSettings(method=SolverMethod.RADAU5, rtol=r, atol=r, max_steps=1_000_000)
             for r in (1e-5, 1e-6, 1e-8, 1e-10)]  # fmt: skip
    n = choice.substeps or 1
    rk4 = [SolverSettings(method=SolverMethod.RK4, substeps=k, step=0.0)
           for k in (n, 2 * n, 4 * n)]  # fmt: skip
    kinds = [radau] if choice.method != SolverMethod.RK4 else [rk4, radau]
    return [[(setting_label(settings), settings) for settings in kind] for kind in kinds]


def unit_rows(cases: list[str], bending: tuple[int, ...], keys: tuple[str, ...]) -> list[dict]:
    """Every unit of the formulations ``keys``, solver setting and case in the C loop, with
    its error."""
    rows = []
    beams = dict.fromkeys(CASES[c][0] for c in cases)
    for beam in beams:
        for key in keys:
            axial_counts = AXIAL_COUNTS if formulations.get(key).has_axial_field else (1,)
            for count, axial in itertools.product(bending, axial_counts):
                modes = Modes(inplane=count, axial=axial)
                model = build_model(key, beam, HubMotion("spinup", T_s=T_S), modes,
                                    outputs=("tip.v",), fixed=FIXED)  # fmt: skip
                started = time.perf_counter()
                path = build_fmu(model)
                build_s = time.perf_counter() - started
                unit = CUnit.load(path)
                choice = choose_solver(model)
                default = setting_label(choice.settings)
                for case in (c for c in cases if CASES[c][0] == beam):
                    reference = load_converged(case)
                    settings_tried = [
                        (label, settings, k == 0)
                        for ladder in ladders(choice.settings)
                        for k, (label, settings) in enumerate(ladder)
                    ]
                    previous = None
                    for label, settings, first in settings_tried:
                        if first:
                            previous = None  # a new kind of solver starts its own ladder
                        elif previous is None:
                            continue  # the ladder of this kind was stopped
                        start = {"spinup.Omega_s": CASES[case][1], **settings.values()}
                        run = unit.run(start, STOP_TIME, INTERVAL, outputs=["tip.v"], repeats=3)
                        error = (max_error(run.time, run.outputs["tip.v"], reference.t,
                                           reference.tip_v) if run.ok else math.inf)  # fmt: skip
                        rows.append({
                            "case": case, "runner": "unit C loop", "formulation": key,
                            "inplane": count, "axial": model.summary.axial,
                            "states": len(model.states), "setting": label,
                            "default": label == default,
                            "error": error, "cpu_s": run.cpu_seconds if run.ok else math.inf,
                            "build_s": build_s, "path": str(path),
                            "start": start,
                        })  # fmt: skip
                        print(
                            f"{case} {key} {count}+{model.summary.axial} {label}: "
                            f"{error:.2e} m, {run.cpu_seconds * 1e3:.2f} ms",
                            flush=True,
                        )
                        if not run.ok or (previous is not None and error > 0.9 * previous):
                            previous = None  # a tighter setting is not closer: next kind
                            continue
                        previous = error
    return rows


def fmpy_cpu(path: str, start: dict, repeats: int) -> float:
    """FMPy's own Co-Simulation loop on a reused instance (extracted once)."""
    directory = fmpy.extract(path)
    description = fmpy.read_model_description(directory)
    instance = fmpy.instantiate_fmu(directory, description, fmi_type="CoSimulation")
    best = math.inf
    try:
        for _ in range(repeats):
            started = time.thread_time()
            fmpy.simulate_fmu(directory, validate=False, stop_time=STOP_TIME,
                              output_interval=INTERVAL, start_values=start, output=["tip.v"],
                              model_description=description, fmu_instance=instance)  # fmt: skip
            best = min(best, time.thread_time() - started)
            instance.reset()
    finally:
        instance.freeInstance()
    return best


def fmubeam_cpu(path: str, start: dict, repeats: int) -> float:
    with UnitRunner(path) as runner:
        return best_time(lambda: runner.simulate(start_values=start, stop_time=STOP_TIME,
                                                 output_interval=INTERVAL, output=["tip.v"]),
                         repeats)[1]  # fmt: skip


def peer_rows(case: str, unit: dict, target: float, repeats: int) -> list[dict]:
    """CVODES and solve_ivp on the equations of ``unit``: the ladder of tolerances."""
    beam, omega = CASES[case]
    model = build_model(unit["formulation"], beam, HubMotion("spinup", Omega_s=omega, T_s=T_S),
                        Modes(inplane=unit["inplane"], axial=max(unit["axial"], 1)),
                        outputs=("tip.v",),
                        fixed=FIXED)  # fmt: skip
    reference = load_converged(case)
    times = np.linspace(0.0, STOP_TIME, round(STOP_TIME / INTERVAL) + 1)
    rows = []
    runners = [("CVODES", r, cvodes_timer(model, STOP_TIME, INTERVAL, r)) for r in PEER_TOLERANCES]
    runners += [(f"solve_ivp {m}", r, solve_ivp_timer(model, STOP_TIME, INTERVAL, m, r))
                for m in ("Radau", "LSODA") for r in PEER_TOLERANCES]  # fmt: skip
    stopped: set[str] = set()
    for name, rtol, run in runners:
        if name in stopped:
            continue
        _, cpu, tip = best_time(run, 1)
        if cpu < 1.0:
            _, cpu, tip = best_time(run, repeats)
        error = max_error(times, tip, reference.t, reference.tip_v)
        rows.append({"case": case, "runner": name, "formulation": unit["formulation"],
                     "inplane": unit["inplane"], "axial": unit["axial"],
                     "states": unit["states"], "setting": f"rtol {rtol:g}", "error": error,
                     "cpu_s": cpu, "target": target})  # fmt: skip
        print(
            f"{case} {name} rtol {rtol:g} on {unit['formulation']} {unit['inplane']}: "
            f"{error:.2e} m, {cpu * 1e3:.1f} ms",
            flush=True,
        )
        if error <= target or cpu > 60.0:
            stopped.add(name)  # tighter costs more and is no closer to the target's answer
    return rows


def exudyn_row(case: str, target: float) -> dict | None:
    """The finite-element peer at the cheapest settings its own study found within
    ``target`` (``results/exudyn_cheapest.csv``: a setting found for a stricter target
    meets a looser one too), run again here."""
    from benchmarks.peer_codes.exudyn_ancf import measure, reference_tip, tip_errors

    with source("exudyn_cheapest.csv").open() as stream:
        known = [
            row for row in csv_rows(stream)
            if row["case"] == case and row["status"] == "ok"
            and float(row["error_tip_v"]) <= target
        ]  # fmt: skip
    if not known:
        return None
    settings = min(known, key=lambda row: float(row["cpu_solve_s"]))
    elements, step = int(settings["elements"]), float(settings["step"])
    result = measure(case, elements, step, repeats=2)
    error = tip_errors(result, reference_tip(case))["tip_v"]
    print(
        f"{case} Exudyn {elements} el., {step:g} s: {error:.2e} m, {result.cpu_seconds:.2f} s",
        flush=True,
    )
    return {"case": case, "runner": "Exudyn", "formulation": "ANCF cable",
            "inplane": elements, "axial": 0, "states": 0,
            "setting": f"{elements} el., step {step:g}", "error": error,
            "cpu_s": result.cpu_seconds, "target": target}  # fmt: skip


def cheapest(rows: list[dict], target: float, runner: str) -> dict | None:
    within = [r for r in rows if r["runner"].startswith(runner) and r["error"] <= target]
    return min(within, key=lambda r: r["cpu_s"]) if within else None


NONLINEAR_FORMS = {  # label -> axial basis and field of nonlinear 4 + 4
    "the modal form of the run before (axial_basis complete, axial states)": (
        "complete",
        "dynamic",
    ),
    "the cured default (strain basis, axial states)": ("auto", "auto"),
}


def nonlinear_before_after(repeats: int) -> tuple[str, list[dict]]:
    """nonlinear 4 + 4 on Wu & Haug at 4 rad/s, default solver now, through FMPy: the
    modal form the baseline ran (the same equations: the 5× goal is judged on it) and the
    cured default."""
    reference = load_converged("wu_haug_4")
    lines, rows = [], []
    for label, (basis, field) in NONLINEAR_FORMS.items():
        modes = Modes(inplane=4, axial=4, axial_basis=basis, axial_field=field)
        model = build_model("nonlinear", "wu_haug1988", HubMotion("spinup", T_s=T_S), modes,
                            outputs=("tip.v",), fixed=FIXED)  # fmt: skip
        path = str(build_fmu(model))
        unit = CUnit.load(Path(path))
        run = unit.run({"spinup.Omega_s": 4.0}, STOP_TIME, INTERVAL, outputs=["tip.v"],
                       repeats=repeats)  # fmt: skip
        error = max_error(run.time, run.outputs["tip.v"], reference.t, reference.tip_v)
        tight = unit.run(
            {"spinup.Omega_s": 4.0, **SolverSettings(method=SolverMethod.RADAU5, rtol=1e-8,
                                                     atol=1e-8).values()},
            STOP_TIME, INTERVAL, outputs=["tip.v"])  # fmt: skip
        tight_error = max_error(tight.time, tight.outputs["tip.v"], reference.t, reference.tip_v)
        now = fmpy_cpu(path, {"spinup.Omega_s": 4.0}, repeats)
        ratio = NONLINEAR_BEFORE_MS / (now * 1e3)
        verdict = f"goal 5×: {'met' if ratio >= 5 else 'not met'}" if basis == "complete" else (
            "another model: its error is not the baseline's")  # fmt: skip
        lines.append(
            f"`nonlinear` 4 + 4, {label}, Wu & Haug 4 rad/s, default solver "
            f"({choose_solver(model).reason}): {now * 1e3:.1f} ms through FMPy, error "
            f"{error:.3e} m against the reference (Radau5 at 1e-8, the setting of the run "
            f"before: {tight_error:.3e} m); before: {NONLINEAR_BEFORE_MS:.1f} ms "
            f"(results/solver_reuse_baseline.csv, the modal form): {ratio:.1f}× ({verdict})."
        )
        rows.append({"case": "wu_haug_4", "runner": f"FMPy (nonlinear 4+4 {basis}, default solver)",
                     "formulation": "nonlinear", "inplane": 4, "axial": 4,
                     "states": len(model.states), "setting": "default", "error": error,
                     "cpu_s": now})  # fmt: skip
    return "\n\n".join(lines), rows


def report(
    rows: list[dict], cases: list[str], targets: tuple[float, ...], repeats: int, exudyn: bool
) -> tuple[str, list]:
    lines = [
        "| case | target (m) | cheapest unit | error (m) | C loop | fmubeam | FMPy | CVODES | "
        "solve_ivp | Exudyn | Exudyn / FMPy | CVODES / FMPy | solve_ivp / FMPy |",
        "|---|---:|---|---:|---:|---:|---:|---|---|---|---:|---:|---:|",
    ]
    extra = []
    met = {name: [] for name in GOALS}
    for case in cases:
        units = [r for r in rows if r["case"] == case and r["runner"] == "unit C loop"]
        for target in targets:
            unit = cheapest(units, target, "unit C loop")
            if unit is None:
                best = min((r["error"] for r in units), default=math.inf)
                lines.append(f"| {case} | {target:g} | none (smallest error {best:.2e} m) |"
                             + " |" * 10)  # fmt: skip
                continue
            start = unit["start"]
            fmpy_s = fmpy_cpu(unit["path"], start, repeats)
            fmubeam_s = fmubeam_cpu(unit["path"], start, repeats)
            extra.append({**unit, "runner": "unit through FMPy", "cpu_s": fmpy_s,
                          "target": target})  # fmt: skip
            extra.append({**unit, "runner": "unit through fmubeam", "cpu_s": fmubeam_s,
                          "target": target})  # fmt: skip
            peers = peer_rows(case, unit, target, repeats)
            if exudyn:
                found = exudyn_row(case, target)
                peers += [found] if found else []
            extra += peers
            cells, ratios = [], []
            for name in ("CVODES", "solve_ivp", "Exudyn"):
                peer = cheapest(peers, target, name)
                if peer is None:
                    cells.append("not within the target")
                    ratios.append("—")
                    continue
                cells.append(f"{peer['cpu_s'] * 1e3:.1f} ms ({peer['setting']}, "
                             f"{peer['runner'].removeprefix(name).strip() or ''})".replace(
                                 ", )", ")"))  # fmt: skip
                ratio = peer["cpu_s"] / fmpy_s
                ratios.append(f"{ratio:.1f}")
                met[name].append(ratio >= GOALS[name] if target <= 1e-5 else None)
            label = (f"`{unit['formulation']}` {unit['inplane']} + {unit['axial']}, "
                     f"{unit['setting']}")  # fmt: skip
            exudyn_ratio, cvodes_ratio, ivp_ratio = ratios[2], ratios[0], ratios[1]
            lines.append(
                f"| {case} | {target:g} | {label} | {unit['error']:.2e} | "
                f"{unit['cpu_s'] * 1e3:.2f} ms | {fmubeam_s * 1e3:.2f} ms | {fmpy_s * 1e3:.2f} ms"
                f" | {cells[0]} | {cells[1]} | {cells[2]} | {exudyn_ratio} | {cvodes_ratio} | "
                f"{ivp_ratio} |"
            )
    goals = []
    for name, factor in GOALS.items():
        verdicts = [v for v in met[name] if v is not None]
        state = ("not measured (no unit within 1e-5 m)" if not verdicts else
                 "met" if all(verdicts) else f"not met ({verdicts.count(True)} of "
                 f"{len(verdicts)} cases)")  # fmt: skip
        goals.append(f"- at 1e-5 m, FMPy ≥ {factor:g}× faster than {name}: {state}")
    text = "\n".join(lines) + "\n\n" + "\n".join(goals) + "\n"
    return text, extra


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="Wu & Haug 4 rad/s, 4 and 6 modes")
    parser.add_argument("--no-exudyn", action="store_true", help="leave the Exudyn peer out")
    parser.add_argument("--repeats", type=int, default=3, help="repeats of short runs")
    parser.add_argument(
        "--formulations",
        nargs="+",
        metavar="KEY",
        default=formulations.KEYS,
        help="the units' formulations (default: every one of the registry)",
    )
    parser.add_argument(
        "--targets",
        nargs="+",
        type=float,
        default=TARGETS,
        metavar="M",
        help="target errors in m (default: 1e-3 1e-4 1e-5)",
    )
    parser.add_argument(
        "--cases",
        nargs="+",
        choices=list(CASES),
        default=list(CASES),
        help="the spin-up cases (default: all four)",
    )
    args = parser.parse_args()
    unknown = sorted(set(args.formulations) - set(formulations.KEYS))
    if unknown:
        parser.error(f"unknown formulation(s) {', '.join(unknown)}; the registry has "
                     f"{', '.join(formulations.KEYS)}")  # fmt: skip
    keys = tuple(args.formulations)
    cases = ["wu_haug_4"] if args.quick else list(args.cases)
    rows = unit_rows(cases, (4, 6) if args.quick else BENDING, keys)
    text, extra = report(rows, cases, tuple(args.targets), args.repeats, not args.no_exudyn)
    line, nonlinear = nonlinear_before_after(args.repeats)
    rows += [*extra, *nonlinear]
    load = os.getloadavg()
    header = (
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, formulations "
        f"{', '.join(keys)} (registry: {', '.join(formulations.KEYS)}); load average "
        f"{load[0]:.1f} {load[1]:.1f} {load[2]:.1f} at the end; CPU times of a 30 s run.\n\n"
    )
    text = header + text + "\n" + line + "\n"
    name = "peers_quick" if args.quick else "peers"
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    (RESULTS_DIR / f"{name}.md").write_text(text)
    columns = list(dict.fromkeys(key for row in rows for key in row))
    with (RESULTS_DIR / f"{name}.csv").open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=columns)
        writer.writeheader()
        writer.writerows(rows)
    print(text)


if __name__ == "__main__":
    main()
