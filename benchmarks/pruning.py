"""The same scene built pruned and unpruned: build time, size and run time side by side.

Scene: Kane's spin-up beam at Ω_s = 4 rad/s to 30 s, only ``tip.v`` wanted, physical
parameters fixed. The pruned unit (``build_model(..., outputs=("tip.v",), fixed=...)``)
keeps the planar in-plane dynamics and computes the spin profile inside. The unpruned one
(:func:`fmubeam.model.assembly.unpruned_model`) has general 3D base motion as nine inputs, as
many out-of-plane modes as in-plane ones, every output and every parameter symbolic; it
is driven with Kane's profile as inputs, so both compute the same tip deflection.

    python -m benchmarks pruning [--quick]
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.common import RESULTS_DIR, CUnit, solver_start_values, write_markdown_table
from fmubeam.fmu import build_fmu, default_cache_dir
from fmubeam.model.assembly import build_model, unpruned_model
from fmubeam.model.hub import HubMotion, kane_spinup
from fmubeam.model.modes import Modes

OMEGA_S, T_S, STOP_TIME, INTERVAL = 4.0, 15.0, 30.0, 0.01
FIXED = {
    "beam.L": 10.0,
    "beam.rhoA": 1.2,
    "beam.EI": 1.4e4,
    "beam.EA": 2.8e7,
    "hub.R": 0.0,
    "hub.J": 0.0,
    "spinup.Omega_s": OMEGA_S,
    "spinup.T_s": T_S,
}


def timed_build(model_factory) -> tuple[Path, float, float, object]:
    """Build in a fresh cache so the compiler really runs: (unit, model s, unit s, model)."""
    started = time.perf_counter()
    model = model_factory()
    model_seconds = time.perf_counter() - started
    with tempfile.TemporaryDirectory() as cache:
        started = time.perf_counter()
        path = build_fmu(model, cache_dir=Path(cache))
        unit_seconds = time.perf_counter() - started
        kept = default_cache_dir() / "pruning-units" / path.name
        kept.parent.mkdir(parents=True, exist_ok=True)
        kept.write_bytes(path.read_bytes())
    return kept, model_seconds, unit_seconds, model


def spinup_inputs(names: list[str]) -> dict[str, np.ndarray]:
    """Kane's profile as the unpruned unit's base-motion inputs, mid-step samples."""
    times = np.arange(round(STOP_TIME / INTERVAL)) * INTERVAL + INTERVAL / 2
    _, omega, alpha = kane_spinup(times, OMEGA_S, T_S)
    values = {name: np.zeros_like(times) for name in names}
    values["hub.omega[3]"] = omega
    values["hub.alpha[3]"] = alpha
    return values


def compare(key: str, inplane: int, solver: str, setting: float, repeats: int) -> list[dict]:
    modes = Modes(inplane=inplane, axial=4 if key in ("hanagud_sarkar", "nonlinear") else 1)
    hub = HubMotion("spinup", Omega_s=OMEGA_S, T_s=T_S)
    start = solver_start_values(solver, setting)
    builds = {
        "pruned": timed_build(
            lambda: build_model(key, "kane1987", hub, modes, outputs=("tip.v",), fixed=FIXED)
        ),
        "unpruned": timed_build(lambda: unpruned_model(key, "kane1987", hub, modes)),
    }
    rows = []
    tips = {}
    for variant, (path, model_s, unit_s, model) in builds.items():
        unit = CUnit.load(path)
        inputs = spinup_inputs(model.input_names) if model.input_names else None
        run = unit.run(
            start, STOP_TIME, INTERVAL, outputs=["tip.v"], inputs=inputs, repeats=repeats
        )
        tips[variant] = run.outputs["tip.v"]
        rows.append(
            {
                "formulation": key,
                "inplane": inplane,
                "variant": variant,
                "states": len(model.states),
                "inputs": len(model.inputs),
                "parameters": len(model.parameters),
                "outputs": len(model.outputs),
                "model_s": model_s,
                "unit_build_s": unit_s,
                "so_kB": path.stat().st_size / 1024,
                "run_s": run.cpu_seconds if run.ok else float("inf"),
                "status": run.status,
                "solver": f"{solver} {setting:g}",
            }
        )
    difference = float(np.max(np.abs(tips["pruned"] - tips["unpruned"])))
    for row in rows:
        row["tip_difference_m"] = difference
    rows[1]["speedup"] = rows[1]["run_s"] / rows[0]["run_s"]
    rows[1]["build_ratio"] = rows[1]["unit_build_s"] / rows[0]["unit_build_s"]
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true")
    args = parser.parse_args()
    cases = (
        [("kane", 4, "RK4", 8)]
        if args.quick
        else [
            ("kane", 4, "RK4", 8),
            ("kane", 8, "RK4", 16),
            ("nonlinear", 4, "Radau5", 1e-6),
            ("hanagud_sarkar", 4, "Radau5", 1e-6),
        ]
    )
    rows = []
    for case in cases:
        rows += compare(*case, repeats=2 if args.quick else 5)
        print(rows[-2:], flush=True)
    columns = [
        "formulation",
        "inplane",
        "variant",
        "states",
        "inputs",
        "parameters",
        "outputs",
        "model_s",
        "unit_build_s",
        "so_kB",
        "solver",
        "run_s",
        "speedup",
        "build_ratio",
        "tip_difference_m",
    ]
    formats = {
        "model_s": ".2f",
        "unit_build_s": ".1f",
        "so_kB": ".0f",
        "run_s": ".4f",
        "speedup": ".1f",
        "build_ratio": ".1f",
        "tip_difference_m": ".1e",
    }
    text = (
        "# Pruned against unpruned units\n\n"
        f"Kane's spin-up, Ω_s = {OMEGA_S:g} rad/s, {STOP_TIME:g} s, 0.01 s communication step. "
        "run_s: C integration CPU time (minimum of repeats); unit_build_s: wall time of C "
        "generation + gcc -O2 "
        "in an empty cache; speedup and build_ratio: unpruned over pruned.\n\n"
        + write_markdown_table(rows, columns, formats)
    )
    suffix = "_quick" if args.quick else ""
    (RESULTS_DIR / f"pruning{suffix}.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
