"""Run time against error for every formulation, solver and number of modes.

Kane's spin-up beam at Ω_s = 4 and 10 rad/s, simulated to 30 s with a 0.01 s
communication step. For every formulation × unit solver (RK4, DOPRI5, Radau5) × number of
in-plane modes × step or tolerance:

- error: the largest |tip.v − tip.v_reference| over the run, against the converged
  geometrically exact reference (``error_ref``), and against a tight run of the same
  equations (``error_solver``, the integration error alone);
- run time: the unit driven by FMPy with a reused instance (``fmpy_s``) and the pure C
  integration time of the ``fmi2DoStep`` loop (``c_s``), each the minimum of several
  repeats.

Peers on the same equations: CasADi's CVODES (as :mod:`fmubeam.runtime.oracle` sets it up),
SciPy's ``solve_ivp`` (Radau, BDF, LSODA with CasADi right-hand side and Jacobian), and
the reference solver itself. Writes ``results/work_precision*.csv|md|png``,
``results/recommendation.md`` and the package data ``fmubeam/studies/recommendations.json``.

    python -m benchmarks work_precision            # full grid (about 20 min on 2 cores)
    python -m benchmarks work_precision --quick    # a few minutes
"""

from __future__ import annotations

import argparse
import csv
import json
import math
import time
from collections import defaultdict
from collections.abc import Sequence
from pathlib import Path

import matplotlib

from benchmarks.outputs import ROOT, UPDATING, csv_rows, source

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from benchmarks.common import (
    RESULTS_DIR,
    CUnit,
    axial_modes_for,
    best_time,
    build_unit,
    cvodes_timer,
    default_cache_dir,
    max_error,
    reference_tip,
    solve_ivp_timer,
    solver_start_values,
    time_fmpy,
    write_markdown_table,
)
from fmubeam.model import formulations
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.recommend import BUDGET_MARGIN
from fmubeam.studies.reference import simulate_reference

CASES = (4.0, 10.0)
COMMUNICATION_STEP = 0.01
BUDGETS = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)
# the package data with --update-results, else beside the other results
RECOMMENDATIONS_FILE = (
    ROOT / "fmubeam" / "studies" if UPDATING else RESULTS_DIR
) / "recommendations.json"

FULL_GRID = {
    "modes": (2, 4, 8),
    "RK4": (1, 2, 4, 8, 16, 32),
    "DOPRI5": (1e-3, 1e-5, 1e-7, 1e-9),
    "Radau5": (1e-3, 1e-4, 1e-5, 1e-6, 1e-7, 1e-8),
    "cvodes": (1e-4, 1e-6, 1e-8, 1e-10),
    "solve_ivp": (1e-4, 1e-6),
    "peer_models": (("kane", 4), ("vigneron", 4)),
}
QUICK_GRID = {
    "modes": (2, 4),
    "RK4": (2, 8, 32),
    "DOPRI5": (1e-4, 1e-6, 1e-8),
    "Radau5": (1e-4, 1e-6, 1e-8),
    "cvodes": (1e-6, 1e-8),
    "solve_ivp": (1e-6,),
    "peer_models": (("kane", 4), ("vigneron", 4)),
}
# Decisions use CPU times: the machine is shared, and the CPU time of the thread doing the
# work is what other load does not inflate (wall times are reported next to them).
UNIT_TIME = "c_cpu_s"
PEER_TIME = "fmpy_cpu_s"
GIVE_UP_S = 2.0  # a solver costing more than this per run is not swept to tighter settings,
# nor timed again through FMPy (its FMPy time is then the C time plus about 10 µs per step)
SLOW_RUN_S = 0.5  # runs longer than this are timed once: the noise is small against them
FIELDS = (
    "case",
    "formulation",
    "inplane",
    "axial",
    "states",
    "solver",
    "setting",
    "status",
    "error_ref",
    "error_solver",
    "c_s",
    "c_cpu_s",
    "fmpy_s",
    "fmpy_cpu_s",
    "build_s",
    "message",
)


def setting_label(solver: str, setting: float) -> str:
    return f"{int(setting)} substeps" if solver == "RK4" else f"rtol {setting:g}"


def parts_dir(quick: bool, stop_time: float) -> Path:
    """Where finished (formulation, modes) blocks are kept, so that an interrupted or split
    run resumes instead of starting again."""
    return (
        default_cache_dir()
        / "work-precision-parts"
        / f"{'quick' if quick else 'full'}_{stop_time:g}"
    )


def measure_units(
    grid: dict, stop_time: float, repeats: int, keys: Sequence[str], parts: Path
) -> None:
    """Every unit point of the grid for the formulations ``keys``, both cases; one CSV per
    (formulation, modes) block in ``parts``."""
    references = {omega: reference_tip(omega, stop_time) for omega in CASES}
    parts.mkdir(parents=True, exist_ok=True)
    for key in keys:
        for inplane in grid["modes"]:
            part = parts / f"{key}_{inplane}.csv"
            if part.exists():
                continue
            rows: list[dict] = []
            modes = Modes(inplane=inplane, axial=axial_modes_for(key))
            model, path, build_seconds = build_unit(key, modes, HubMotion("spinup"))
            unit = CUnit.load(path)
            print(
                f"{key} {inplane} modes: {len(model.states)} states, built in "
                f"{build_seconds:.1f} s",
                flush=True,
            )
            with UnitRunner(path) as runner:
                for omega in CASES:
                    ref_t, ref_v = references[omega]
                    case = {"spinup.Omega_s": omega}
                    if "likins.Omega" in unit.value_references:
                        case["likins.Omega"] = omega  # Likins' load is that of the final spin
                    # the same equations solved tightly; Radau5 where the axial field is stiff
                    dynamic = model.summary.axial_field == "dynamic" and modes.axial > 1
                    tight_solver = "Radau5" if dynamic else "DOPRI5"
                    tight = unit.run(
                        {**case, **solver_start_values(tight_solver, 1e-12)}, stop_time
                    )
                    for solver in ("RK4", "DOPRI5", "Radau5"):
                        for setting in grid[solver]:
                            if any(
                                r["solver"] == solver
                                and r["case"] == omega
                                and math.isfinite(r["c_cpu_s"])
                                and r["c_cpu_s"] > GIVE_UP_S
                                for r in rows
                            ):
                                continue  # stability-bound: tighter settings cost as much
                            start = {**case, **solver_start_values(solver, setting)}
                            run = unit.run(start, stop_time, outputs=["tip.v"])
                            if run.ok and run.seconds < SLOW_RUN_S and repeats > 1:
                                run = unit.run(start, stop_time, outputs=["tip.v"], repeats=repeats)
                            row = {
                                "case": omega,
                                "formulation": key,
                                "inplane": inplane,
                                "axial": modes.axial
                                if formulations.get(key).has_axial_field
                                else 0,
                                "states": len(model.states),
                                "solver": solver,
                                "setting": setting,
                                "status": run.status,
                                "build_s": build_seconds,
                                "message": run.message[:160],
                                "error_ref": math.inf,
                                "error_solver": math.inf,
                                "c_s": math.inf,
                                "c_cpu_s": math.inf,
                                "fmpy_s": math.inf,
                                "fmpy_cpu_s": math.inf,
                            }
                            if run.silent_nonfinite:
                                row["status"] = -1
                                row["message"] = "BUG: non-finite output without error status"
                            if run.ok:
                                tip = run.outputs["tip.v"]
                                row["error_ref"] = max_error(run.time, tip, ref_t, ref_v)
                                if tight.ok:
                                    row["error_solver"] = max_error(
                                        run.time, tip, tight.time, tight.outputs["tip.v"]
                                    )
                                row["c_s"] = run.seconds
                                row["c_cpu_s"] = run.cpu_seconds
                                if run.cpu_seconds < GIVE_UP_S:
                                    row["fmpy_s"], row["fmpy_cpu_s"], _, _ = time_fmpy(
                                        runner,
                                        start,
                                        stop_time,
                                        repeats=repeats if run.seconds < SLOW_RUN_S else 1,
                                    )
                            rows.append(row)
            write_csv(rows, part)


def collect_units(parts: Path) -> list[dict]:
    """The blocks measured so far, in the order of the formulation table."""
    rows = []
    for key in formulations.KEYS:
        for part in sorted(parts.glob(f"{key}_*.csv"), key=lambda p: int(p.stem.split("_")[-1])):
            rows += read_csv(part)
    return rows


def measure_peers(grid: dict, stop_time: float, repeats: int) -> list[dict]:
    """CVODES, solve_ivp and the reference solver on the same case."""
    rows: list[dict] = []
    for omega in CASES:
        ref_t, ref_v = reference_tip(omega, stop_time)
        for key, inplane in grid["peer_models"]:
            from fmubeam.model.assembly import build_model

            modes = Modes(inplane=inplane, axial=axial_modes_for(key))
            model = build_model(
                key, "kane1987", HubMotion("spinup", Omega_s=omega), modes, outputs=("tip.v",)
            )
            tight = cvodes_timer(model, stop_time, 0.01, 1e-12)()
            peers = [
                ("CVODES", rtol, cvodes_timer(model, stop_time, 0.01, rtol))
                for rtol in grid["cvodes"]
            ]
            for method in ("Radau", "BDF", "LSODA"):
                for rtol in grid["solve_ivp"]:
                    peers.append(
                        (
                            f"solve_ivp {method}",
                            rtol,
                            solve_ivp_timer(model, stop_time, 0.01, method, rtol),
                        )
                    )
            for name, rtol, run in peers:
                seconds, cpu_seconds, tip = best_time(run, repeats if name == "CVODES" else 1)
                rows.append(
                    {
                        "case": omega,
                        "formulation": key,
                        "inplane": inplane,
                        "axial": modes.axial if formulations.get(key).has_axial_field else 0,
                        "states": len(model.states),
                        "solver": name,
                        "setting": rtol,
                        "status": 0 if np.all(np.isfinite(tip)) else 1,
                        "error_ref": max_error(ref_t, tip, ref_t, ref_v),
                        "error_solver": max_error(ref_t, tip, ref_t, tight),
                        "c_s": math.nan,
                        "c_cpu_s": math.nan,
                        "fmpy_s": seconds,
                        "fmpy_cpu_s": cpu_seconds,
                        "build_s": 0.0,
                        "message": "",
                    }
                )
                print(
                    f"peer {name} rtol {rtol:g} {key}/{inplane} Ω={omega:g}: {seconds:.3f} s, "
                    f"error {rows[-1]['error_solver']:.2e}",
                    flush=True,
                )
        started, cpu_started = time.perf_counter(), time.thread_time()
        coarse = simulate_reference(
            preset("kane1987"),
            HubMotion("spinup", Omega_s=omega),
            t_end=stop_time,
            n_elements=16,
            dt=0.01,
            output_interval=0.01,
        )
        rows.append(
            {
                "case": omega,
                "formulation": "reference (16 el, 10 ms)",
                "inplane": 0,
                "axial": 0,
                "states": 0,
                "solver": "generalised-alpha",
                "setting": 0.01,
                "status": 0,
                "error_ref": max_error(coarse.t, coarse.tip_v, ref_t, ref_v),
                "error_solver": math.nan,
                "c_s": math.nan,
                "c_cpu_s": math.nan,
                "fmpy_s": time.perf_counter() - started,
                "fmpy_cpu_s": time.thread_time() - cpu_started,
                "build_s": 0.0,
                "message": "",
            }
        )
    return rows


def pareto_front(points: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """Points (time, error) that no other point beats in both."""
    front = []
    for seconds, error in sorted(points):
        if not front or error < front[-1][1]:
            front.append((seconds, error))
    return front


def finite(rows: list[dict], key: str) -> list[dict]:
    return [r for r in rows if r["status"] == 0 and math.isfinite(r[key])]


def plot_case(
    rows: list[dict],
    peers: list[dict],
    omega: float,
    error_key: str,
    path: Path,
    stop_time: float,
) -> None:
    """Error against C run time, a line per formulation-solver pair, a panel per mode count."""
    case_rows = [r for r in finite(rows, error_key) if r["case"] == omega]
    mode_counts = sorted({r["inplane"] for r in case_rows})
    colours = dict(zip(formulations.KEYS, plt.cm.tab10.colors, strict=False))
    styles = {"RK4": "-", "DOPRI5": "--", "Radau5": ":"}
    figure, axes = plt.subplots(
        1, len(mode_counts), figsize=(5.2 * len(mode_counts), 4.8), sharey=True, squeeze=False
    )
    front = pareto_front([(r[UNIT_TIME], r[error_key]) for r in case_rows])
    for axis, inplane in zip(axes[0], mode_counts, strict=True):
        for key in formulations.KEYS:
            for solver, style in styles.items():
                points = sorted(
                    (r[UNIT_TIME], r[error_key])
                    for r in case_rows
                    if r["formulation"] == key and r["solver"] == solver and r["inplane"] == inplane
                )
                if points:
                    axis.loglog(
                        *zip(*points, strict=True),
                        style,
                        marker=".",
                        color=colours[key],
                        lw=1,
                        label=f"{key} {solver}" if inplane == mode_counts[0] else None,
                    )
        axis.loglog(
            *zip(*front, strict=True),
            "k-",
            lw=2.5,
            alpha=0.35,
            drawstyle="steps-post",
            label="Pareto front (all modes)" if inplane == mode_counts[0] else None,
        )
        axis.plot(*zip(*front, strict=True), "ko", ms=4, mfc="none")
        peer_points = [
            r
            for r in peers
            if r["case"] == omega and r["inplane"] == inplane and math.isfinite(r[error_key])
        ]
        for r in peer_points:
            marker = "s" if r["solver"] == "CVODES" else "^"
            axis.loglog(r[PEER_TIME], r[error_key], marker, color="grey", ms=5)
        if peer_points:
            axis.plot([], [], "s", color="grey", label="CVODES (same eqs)")
            axis.plot([], [], "^", color="grey", label="solve_ivp (same eqs)")
        axis.set_title(f"{inplane} in-plane modes")
        axis.set_xlabel(f"C integration CPU time of {stop_time:g} s (s)")
        axis.grid(True, which="both", alpha=0.3)
    top = 2.0
    axes[0][0].set_ylim(1e-11 if error_key == "error_solver" else 1e-5, top)
    off_scale = sorted({r["formulation"] for r in case_rows if r[error_key] > top})
    if off_scale:
        axes[0][0].text(
            0.02,
            0.97,
            f"off the scale (error > {top:g} m): {', '.join(off_scale)}",
            transform=axes[0][0].transAxes,
            va="top",
            fontsize=7,
        )
    which = "vs converged reference" if error_key == "error_ref" else "vs same equations, tight"
    axes[0][0].set_ylabel(f"max |tip.v error| (m), {which}")
    figure.suptitle(f"Kane's spin-up, Ω_s = {omega:g} rad/s: error against run time")
    figure.legend(loc="center right", fontsize=6.5, ncol=1)
    figure.tight_layout(rect=(0, 0, 0.84, 0.95))
    figure.savefig(path, dpi=110)
    plt.close(figure)


def cheapest(
    rows: list[dict],
    budget: float,
    error_key: str = "error_ref",
    time_key: str = UNIT_TIME,
    **match,
) -> dict | None:
    """The fastest successful row within the budget among rows matching ``match``."""
    chosen = [
        r
        for r in finite(rows, error_key)
        if r[error_key] <= budget
        and math.isfinite(r[time_key])
        and all(r[k] == v for k, v in match.items())
    ]
    return min(chosen, key=lambda r: r[time_key]) if chosen else None


def combined_rows(rows: list[dict]) -> list[dict]:
    """One row per configuration over both cases: worst error, summed time."""
    grouped: dict[tuple, list[dict]] = defaultdict(list)
    for r in rows:
        grouped[r["formulation"], r["inplane"], r["axial"], r["solver"], r["setting"]].append(r)
    combined = []
    for group in grouped.values():
        if len(group) != len(CASES):
            continue
        first = dict(group[0])
        first["case"] = "both"
        first["status"] = max(r["status"] for r in group)
        first["error_ref"] = max(r["error_ref"] for r in group)
        for key in ("c_s", "c_cpu_s", "fmpy_s", "fmpy_cpu_s"):
            first[key] = sum(r[key] for r in group) / len(group)
        combined.append(first)
    return combined


def recommendation_entry(row: dict | None, floor: float) -> dict:
    if row is None:
        return {"reachable": False, "error_floor": floor}
    settings = solver_start_values(row["solver"], row["setting"])
    if row["solver"] == "RK4":  # as a largest step, so it holds for any communication step
        settings["solver.step"] = COMMUNICATION_STEP / int(row["setting"])
    return {
        "reachable": True,
        "formulation": row["formulation"],
        "modes": {"inplane": row["inplane"], "outofplane": 0, "axial": max(row["axial"], 1)},
        "solver": {k: v for k, v in settings.items() if k != "solver.max_steps"},
        "solver_name": row["solver"],
        "max_error_m": row["error_ref"],
        "c_cpu_seconds": row[UNIT_TIME],
    }


def recommendations(rows: list[dict]) -> dict:
    table: dict[str, dict] = {}
    stiffening = [r for r in rows if r["formulation"] != "conventional"]
    for name, case_rows in (
        ("kane_spinup", combined_rows(stiffening)),
        ("kane_spinup_Omega4", [r for r in stiffening if r["case"] == 4.0]),
        ("kane_spinup_Omega10", [r for r in stiffening if r["case"] == 10.0]),
    ):
        good = finite(case_rows, "error_ref")
        floor = min((r["error_ref"] for r in good), default=math.inf)
        table[name] = {  # with margin: the pick's measured error at most BUDGET_MARGIN × b
            f"{b:g}": recommendation_entry(cheapest(case_rows, BUDGET_MARGIN * b), floor)
            for b in BUDGETS
        }
    return table


def write_recommendations(table: dict, stop_time: float, quick: bool) -> None:
    lines = [
        "# Recommended unit for an error budget",
        "",
        "Generated by `benchmarks/work_precision.py`" + (" (quick grid)" if quick else "") + ": "
        f"the cheapest unit (C integration CPU time of {stop_time:g} s) whose largest in-plane "
        "tip-deflection error against the converged reference stays within "
        f"{BUDGET_MARGIN:g} × the budget (a margin for other builds, compilers and machines). "
        "`kane_spinup` must meet it at both Ω_s = 4 and 10 rad/s (T_s = 15 s).",
        "",
        "| case | budget (m) | formulation | modes (in-plane/axial) | solver | max error (m) "
        "| C time (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for case, budgets in table.items():
        for budget, entry in budgets.items():
            if not entry["reachable"]:
                lines.append(
                    f"| {case} | {budget} | not reachable: smallest error measured "
                    f"{entry['error_floor']:.2e} m | | | | |"
                )
                continue
            solver = (
                entry["solver_name"]
                + " "
                + ", ".join(
                    f"{k.removeprefix('solver.')}={v:g}"
                    for k, v in entry["solver"].items()
                    if k != "solver.method"
                )
            )
            lines.append(
                f"| {case} | {budget} | {entry['formulation']} | {entry['modes']['inplane']}/"
                f"{entry['modes']['axial']} | {solver} | {entry['max_error_m']:.2e} | "
                f"{entry['c_cpu_seconds']:.4f} |"
            )
    (RESULTS_DIR / "recommendation.md").write_text("\n".join(lines) + "\n")
    about = (
        "Measured recommendations: the cheapest unit for an error budget and hub motion. "
        "Generated by benchmarks/work_precision.py"
        + (" (quick grid)" if quick else "")
        + "; do not edit by hand. Keys of cases: case, then error budget in metres. Read by "
        "fmubeam.studies.recommend."
    )
    data = {"about": about, "stop_time": stop_time, "cases": table}
    RECOMMENDATIONS_FILE.write_text(json.dumps(data, indent=2, allow_nan=False) + "\n")


def peer_ratios(rows: list[dict], peers: list[dict], budget: float) -> list[str]:
    """Unit against CVODES and solve_ivp on the same equations at equal integration error."""
    lines = []
    for omega in CASES:
        for key, inplane in sorted(
            {(p["formulation"], p["inplane"]) for p in peers if p["inplane"] > 0}
        ):
            same = {"case": omega, "formulation": key, "inplane": inplane}
            unit = cheapest(rows, budget, "error_solver", UNIT_TIME, **same)
            unit_fmpy = cheapest(rows, budget, "error_solver", PEER_TIME, **same)
            peer_rows = [p for p in peers if all(p[k] == v for k, v in same.items())]
            cvodes = cheapest(
                [p for p in peer_rows if p["solver"] == "CVODES"], budget, "error_solver", PEER_TIME
            )
            ivp = cheapest(
                [p for p in peer_rows if p["solver"].startswith("solve_ivp")],
                budget,
                "error_solver",
                PEER_TIME,
            )
            if unit is None:
                lines.append(f"Ω_s={omega:g} {key}/{inplane}: no unit within {budget:g} m")
                continue
            text = (
                f"Ω_s={omega:g} {key}/{inplane} modes, integration error ≤ {budget:g} m: "
                f"unit C {unit[UNIT_TIME] * 1e3:.1f} ms ({unit['solver']} "
                f"{setting_label(unit['solver'], unit['setting'])}), unit via FMPy "
                f"{unit_fmpy[PEER_TIME] * 1e3:.1f} ms"
            )
            for name, peer in (("CVODES", cvodes), ("solve_ivp", ivp)):
                if peer is None:
                    text += f"; {name}: none within budget"
                else:
                    text += (
                        f"; {name} {peer[PEER_TIME] * 1e3:.0f} ms ({peer['solver']} rtol "
                        f"{peer['setting']:g}) = {peer[PEER_TIME] / unit[UNIT_TIME]:.0f}x C, "
                        f"{peer[PEER_TIME] / unit_fmpy[PEER_TIME]:.1f}x FMPy"
                    )
            lines.append(text)
    return lines


def stiff_ratios(rows: list[dict]) -> list[str]:
    """Stiff formulations with Radau5 against the cheapest stiffening unit, equal error."""
    lines = []
    stiff_keys = ("hanagud_sarkar", "nonlinear", "kaza_kvaternik")
    for omega in CASES:
        for error_budget in (1e-2, 1e-3):
            overall = cheapest(
                [r for r in rows if r["formulation"] != "conventional"],
                error_budget,
                case=omega,
            )
            for key in stiff_keys:
                stiff = cheapest(rows, error_budget, case=omega, formulation=key, solver="Radau5")
                if overall is None or stiff is None:
                    lines.append(
                        f"Ω_s={omega:g}, budget {error_budget:g}: {key} Radau5 does not reach it"
                    )
                    continue
                lines.append(
                    f"Ω_s={omega:g}, budget {error_budget:g} m vs reference: {key} Radau5 "
                    f"{stiff[UNIT_TIME] * 1e3:.1f} ms ({stiff['inplane']} modes) vs cheapest "
                    f"{overall['formulation']} {overall['solver']} "
                    f"{overall[UNIT_TIME] * 1e3:.1f} ms "
                    f"= {stiff[UNIT_TIME] / overall[UNIT_TIME]:.1f}x"
                )
    return lines


def write_csv(rows: list[dict], path: Path) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=FIELDS)
        writer.writeheader()
        for row in rows:
            writer.writerow({k: row.get(k, "") for k in FIELDS})


def read_csv(path: Path) -> list[dict]:
    """Rows written by :func:`write_csv`, with their numbers back."""
    integers = ("inplane", "axial", "states", "status")
    numbers = (
        "case",
        "setting",
        "error_ref",
        "error_solver",
        "c_s",
        "c_cpu_s",
        "fmpy_s",
        "fmpy_cpu_s",
        "build_s",
    )
    rows = []
    with path.open() as handle:
        for row in csv_rows(handle):
            for key in integers:
                row[key] = int(row[key])
            for key in numbers:
                row[key] = float(row[key])
            rows.append(row)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a small grid, a few minutes")
    parser.add_argument("--stop-time", type=float, default=30.0, help="seconds simulated")
    parser.add_argument("--repeats", type=int, default=3, help="timing repeats (minimum kept)")
    parser.add_argument(
        "--stage",
        choices=("units", "peers", "report", "all"),
        default="all",
        help="units: measure the units (resumable), peers: CVODES/solve_ivp/reference, "
        "report: tables, figures and recommendations from what was measured",
    )
    parser.add_argument(
        "--formulations",
        nargs="*",
        default=list(formulations.KEYS),
        choices=formulations.KEYS,
        help="formulations to measure (units stage)",
    )
    parser.add_argument(
        "--update",
        action="store_true",
        help="report stage: the measured parts for the formulations that have them, the rows "
        "of the existing results CSV for the others (remeasure some formulations only)",
    )
    parser.add_argument(
        "--replot",
        action="store_true",
        help="only redo figures, tables and recommendations from the CSV files",
    )
    args = parser.parse_args()
    grid = QUICK_GRID if args.quick else FULL_GRID
    repeats = 2 if args.quick else args.repeats
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    suffix = "_quick" if args.quick else ""

    parts = parts_dir(args.quick, args.stop_time)
    peers_path = RESULTS_DIR / f"work_precision_peers{suffix}.csv"
    if args.replot:
        args.stage = "report"
    if args.stage in ("units", "all"):
        measure_units(grid, args.stop_time, repeats, args.formulations, parts)
    if args.stage in ("peers", "all"):
        write_csv(measure_peers(grid, args.stop_time, repeats), peers_path)
    if args.stage not in ("report", "all"):
        return
    if args.replot:
        rows = read_csv(source(f"work_precision{suffix}.csv"))
    else:
        rows = collect_units(parts)
        if args.update:
            measured = {r["formulation"] for r in rows}
            kept = read_csv(RESULTS_DIR / f"work_precision{suffix}.csv")
            rows = [r for r in kept if r["formulation"] not in measured] + rows
            order = {key: i for i, key in enumerate(formulations.KEYS)}
            rows.sort(key=lambda r: order[r["formulation"]])
        write_csv(rows, RESULTS_DIR / f"work_precision{suffix}.csv")
    peers = read_csv(peers_path) if peers_path.exists() else []

    for omega in CASES:
        for error_key, name in (("error_ref", "reference"), ("error_solver", "integration")):
            plot_case(
                rows,
                peers,
                omega,
                error_key,
                RESULTS_DIR / f"work_precision{suffix}_Omega{omega:g}_{name}.png",
                args.stop_time,
            )

    summary = ["# Work-precision summary" + (" (quick grid)" if args.quick else ""), ""]
    summary.append(
        f"Kane's spin-up to {args.stop_time:g} s, 0.01 s communication step; "
        f"times are the minimum of {repeats} repeats on a shared 2-core machine; comparisons "
        "use CPU times (c_cpu_s of the C loop, fmpy_cpu_s of a whole FMPy or peer run), "
        "wall times are given next to them."
    )
    summary.append("")
    for budget in (1e-4, 1e-6):
        summary += ["- " + line for line in peer_ratios(rows, peers, budget)]
    summary += ["- " + line for line in stiff_ratios(rows)]
    summary.append("")
    for omega in CASES:
        summary.append(f"## Pareto front, Ω_s = {omega:g} rad/s (error vs reference)")
        summary.append("")
        case_rows = [r for r in finite(rows, "error_ref") if r["case"] == omega]
        front = pareto_front([(r[UNIT_TIME], r["error_ref"]) for r in case_rows])
        front_rows = [
            next(r for r in case_rows if (r[UNIT_TIME], r["error_ref"]) == point) for point in front
        ]
        for r in front_rows:
            r["setting_text"] = setting_label(r["solver"], r["setting"])
        summary.append(
            write_markdown_table(
                front_rows,
                [
                    "formulation",
                    "inplane",
                    "axial",
                    "solver",
                    "setting_text",
                    "error_ref",
                    "c_s",
                    "c_cpu_s",
                    "fmpy_s",
                    "fmpy_cpu_s",
                ],
                {
                    "error_ref": ".2e",
                    "c_s": ".4f",
                    "c_cpu_s": ".4f",
                    "fmpy_s": ".4f",
                    "fmpy_cpu_s": ".4f",
                },
            )
        )
        summary.append("Peers (same equations):")
        summary.append("")
        summary.append(
            write_markdown_table(
                [p for p in peers if p["case"] == omega],
                [
                    "formulation",
                    "inplane",
                    "solver",
                    "setting",
                    "error_ref",
                    "error_solver",
                    "fmpy_s",
                    "fmpy_cpu_s",
                ],
                {
                    "error_ref": ".2e",
                    "error_solver": ".2e",
                    "fmpy_s": ".3f",
                    "fmpy_cpu_s": ".3f",
                    "setting": "g",
                },
            )
        )
    bugs = [r for r in rows if r["status"] == -1]
    summary.append(f"Silent non-finite outputs (bugs): {len(bugs)}")
    text = "\n".join(summary) + "\n"
    (RESULTS_DIR / f"work_precision{suffix}.md").write_text(text)
    print(text)
    write_recommendations(recommendations(rows), args.stop_time, args.quick)


if __name__ == "__main__":
    main()
