"""What the default solver of a unit rests on: each solver's cost and accuracy per unit.

    python -m benchmarks solver_defaults           # kane_spinup and wu_haug_spinup, 4 and 10 modes
    python -m benchmarks solver_defaults --quick   # kane_spinup, 4 modes
    python -m benchmarks solver_defaults --formulations exact   # these again, the rest kept

For every formulation of the shipped spin-up scenes (their beams, hub motions and axial
modes; 4 and 10 in-plane modes), the largest |eigenvalue| of the linearisation that
``fmubeam.fmu.defaults`` computes, then the pure C loop (``benchmarks/common.py``) of a
30 s run, output every 10 ms, with

- RK4 at its stability limit, ``ceil(h |λ| / 2.5)`` substeps (and twice as many),
- DOPRI5 and Radau5 at the unit's default tolerances (rtol 1e-6, atol 1e-8 × nominal),

each timed (CPU, shortest of 3) and compared with the same unit run by Radau5 at
rtol = atol = 1e-10 (DOPRI5 at 1e-10 where that Radau5 run fails): the relative error is
max |tip.v − tight| / max |tight|, the default accuracy being 1e-6. Writes
``results/solver_defaults.{csv,md}`` with, per unit, the cheapest solver within the
default accuracy and the one ``fmubeam.fmu.defaults.choose_solver`` picks.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import math
import os
import time
from collections.abc import Sequence

from benchmarks.common import RESULTS_DIR, CUnit
from benchmarks.outputs import csv_rows, source
from fmubeam.fmu import build_fmu
from fmubeam.fmu.defaults import RK4_STABLE, choose_solver, largest_eigenvalue
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.studies.scenes import load_scene

STOP_TIME = 30.0
INTERVAL = 0.01
DEFAULT_ACCURACY = 1e-6
TIGHT = 1e-10


def candidates(largest: float) -> list[tuple[str, SolverSettings]]:
    stable = max(1, math.ceil(INTERVAL * largest / RK4_STABLE))
    return [
        (f"RK4 {stable}", SolverSettings(method=SolverMethod.RK4, substeps=stable, step=0.0)),
        (
            f"RK4 {2 * stable}",
            SolverSettings(method=SolverMethod.RK4, substeps=2 * stable, step=0.0),
        ),
        ("DOPRI5 1e-6", SolverSettings(method=SolverMethod.DOPRI5, rtol=1e-6, atol=1e-8)),
        ("Radau5 1e-6", SolverSettings(method=SolverMethod.RADAU5, rtol=1e-6, atol=1e-8)),
    ]


def tight_run(unit: CUnit, start: dict[str, float]):
    for method in (SolverMethod.RADAU5, SolverMethod.DOPRI5):
        settings = SolverSettings(method=method, rtol=TIGHT, atol=TIGHT, max_steps=10_000_000)
        run = unit.run({**start, **settings.values()}, STOP_TIME, INTERVAL, outputs=["tip.v"])
        if run.ok:
            return run, method.key
    raise RuntimeError(f"{unit.fmu_path.name}: no tight run succeeded ({run.message})")


def measure(scene_name: str, inplane: int, keys: Sequence[str] | None = None) -> list[dict]:
    """Every solver on every unit of the scene with ``inplane`` modes (of the formulations
    ``keys`` only, if given)."""
    scene = load_scene(scene_name)
    scene = dataclasses.replace(scene, modes=dataclasses.replace(scene.modes, inplane=inplane))
    rows = []
    for key in (k for k in scene.formulations if keys is None or k in keys):
        model = scene.model(key)
        largest = largest_eigenvalue(model)
        chosen = choose_solver(model, INTERVAL)
        unit = CUnit.load(build_fmu(model))
        start = scene.start_values_for(model)
        tight, tight_method = tight_run(unit, start)
        scale = float(max(abs(tight.outputs["tip.v"]).max(), 1e-12))
        for label, settings in candidates(largest):
            run = unit.run({**start, **settings.values()}, STOP_TIME, INTERVAL,
                           outputs=["tip.v"], repeats=3)  # fmt: skip
            error = (
                float(abs(run.outputs["tip.v"] - tight.outputs["tip.v"]).max()) / scale
                if run.ok else math.inf
            )  # fmt: skip
            rows.append({
                "scene": scene_name, "formulation": key, "inplane": inplane,
                "axial": model.summary.axial, "states": len(model.states),
                "largest_eigenvalue": f"{largest:.4g}", "solver": label,
                "ok": run.ok, "relative_error": f"{error:.3g}",
                "c_cpu_ms": f"{run.cpu_seconds * 1e3:.3f}" if run.ok else "inf",
                "tight": tight_method, "chosen": chosen.reason,
            })  # fmt: skip
            print(rows[-1], flush=True)
    return rows


def summary(rows: list[dict], header: str | None = None) -> str:
    lines = [
        "| scene | formulation | modes | largest \\|λ\\| (1/s) | cheapest within 1e-6 | "
        "its C CPU (ms) | RK4 at the limit (ms, error) | Radau5 1e-6 (ms, error) | chosen | "
        "chosen / cheapest |",
        "|---|---|---|---:|---|---:|---|---|---|---:|",
    ]
    units = dict.fromkeys((r["scene"], r["formulation"], r["inplane"]) for r in rows)
    for scene, key, inplane in units:
        mine = [r for r in rows if (r["scene"], r["formulation"], r["inplane"]) ==
                (scene, key, inplane)]  # fmt: skip
        good = [r for r in mine if r["ok"] and float(r["relative_error"]) <= DEFAULT_ACCURACY]
        best = min(good, key=lambda r: float(r["c_cpu_ms"])) if good else None
        rk4, radau = mine[0], mine[3]

        def cell(r: dict) -> str:
            return f"{r['c_cpu_ms']}, {r['relative_error']}" if r["ok"] else "failed"

        chosen = rk4 if mine[0]["chosen"].startswith("RK4") else radau
        ratio = float(chosen["c_cpu_ms"]) / float(best["c_cpu_ms"]) if best else math.nan
        lines.append(
            f"| {scene} | {key} | {inplane} + {mine[0]['axial']} | {mine[0]['largest_eigenvalue']}"
            f" | {best['solver'] if best else 'none'} | {best['c_cpu_ms'] if best else '-'} | "
            f"{rk4['solver']}: {cell(rk4)} | {cell(radau)} | {mine[0]['chosen'].split(':')[0]} | "
            f"{ratio:.2f} |"
        )
    load = os.getloadavg()
    header = header or (
        f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, load average "
        f"{load[0]:.1f} at the end"
    )
    return f"{header}; C loop CPU of a 30 s run, shortest of 3.\n\n" + "\n".join(lines) + "\n"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--quick", action="store_true", help="kane_spinup with 4 modes only")
    parser.add_argument(
        "--report",
        action="store_true",
        help="only write the table again from results/solver_defaults.csv",
    )
    parser.add_argument(
        "--formulations",
        nargs="+",
        metavar="KEY",
        default=None,
        help="measure these formulations again and keep the other rows of the CSV",
    )
    args = parser.parse_args()
    if args.report:
        with source("solver_defaults.csv").open() as stream:
            rows = [{**r, "ok": r["ok"] == "True"} for r in csv_rows(stream)]
        written = source("solver_defaults.csv").stat().st_mtime
        text = summary(
            rows,
            f"From results/solver_defaults.csv, written "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime(written))}",
        )
        (RESULTS_DIR / "solver_defaults.md").write_text(text)
        print(text)
        return
    plan = [("kane_spinup", 4)] if args.quick else [
        ("kane_spinup", 4), ("wu_haug_spinup", 4), ("kane_spinup", 10),
    ]  # fmt: skip
    rows = [row for scene, inplane in plan for row in measure(scene, inplane, args.formulations)]
    name = "solver_defaults_quick" if args.quick else "solver_defaults"
    if args.formulations and (RESULTS_DIR / f"{name}.csv").exists():
        with (RESULTS_DIR / f"{name}.csv").open() as stream:
            kept = [{**r, "ok": r["ok"] == "True"} for r in csv_rows(stream)
                    if r["formulation"] not in args.formulations]  # fmt: skip
        rows = kept + rows
    RESULTS_DIR.mkdir(parents=True, exist_ok=True)
    with (RESULTS_DIR / f"{name}.csv").open("w", newline="") as stream:
        writer = csv.DictWriter(stream, fieldnames=list(rows[0]))
        writer.writeheader()
        writer.writerows(rows)
    header = None
    if args.formulations:
        load = os.getloadavg()
        header = (f"Measured {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())} for "
                  f"{', '.join(args.formulations)} (load average {load[0]:.1f} at the end), the "
                  f"other rows kept from the previous run")  # fmt: skip
    text = summary(rows, header)
    (RESULTS_DIR / f"{name}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
