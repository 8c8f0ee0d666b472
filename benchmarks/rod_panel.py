"""What torsion does to Kane's boom with a panel off its axis, by the 3D reference rod.

Kane's beam (L = 10 m, EI = 1.4e4 N·m², spin-up to 4 rad/s in 15 s) carries a 5 kg panel
whose centre is 0.5 m above the boom's axis (out of the plane of spin), 2.25 kg·m² about
the axis with that offset. The spin-up's tangential acceleration of the offset centre
twists the boom. Cases: a closed tube (GJ = EI/1.3), an open section (GJ = EI/10), the
open section with EI_y = 10 EI_z, and a torsionally stiff boom (GJ = 1000 EI, the
torsionally rigid limit). Each is :func:`fmubeam.studies.reference.rod_run.converged_rod`
over 0–15 s at (4, 0.02 s), (8, 0.01 s), (16, 0.005 s) with its estimated errors (cached
by content: the cases are those of :mod:`fmubeam.studies.reference.motions`, which
``python -m benchmarks response_3d`` computes too); the
table (written to benchmarks/results/rod_panel.md) gives the peaks, the estimated
errors and how far torsion moves the tip from the torsionally stiff boom, and a second
table the units' max |error| of tip v and w against each (``exact`` 6 + 6 and ``kane``
4 + 4 without torsion, ``exact`` 6 + 6 with 4 twist functions, which also gives its
tip.twist error, but not on the torsionally stiff boom) with their run times (CasADi IDAS
at 1e-10; the spin-up prescribed as closed forms of time to the general hub motion).

    python -m benchmarks rod_panel
"""

from __future__ import annotations

import datetime
import os
import platform
import time

import numpy as np

from benchmarks.outputs import RESULTS_DIR
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.motions import (
    KANE,
    LEVELS,
    PANEL,
    RHO_IP,
    SPINUP_4,
    STIFF_TORSION,
    Case3d,
    cases_3d,
)
from fmubeam.studies.reference.rod import Rod
from fmubeam.studies.reference.rod_run import OUTPUTS

RESULTS = RESULTS_DIR / "rod_panel.md"
T_END = 15.0


def cases() -> dict[str, Case3d]:
    """The panel spin-up cases of :func:`~fmubeam.studies.reference.motions.cases_3d` and
    the torsionally stiff boom, by their section."""
    prefix = "panel spin-up, "
    chosen = {n[len(prefix) :]: c for n, c in cases_3d().items() if n.startswith(prefix)}
    stiff = Rod(KANE.with_values(tip=PANEL), GJ=STIFF_TORSION * KANE.EI, rhoIp=RHO_IP)
    chosen["GJ = 1000 EI"] = Case3d("panel spin-up, GJ = 1000 EI", stiff, SPINUP_4, T_END)
    return chosen


def main() -> None:
    runs = {}
    for name, case in cases().items():
        runs[name] = case.reference()  # cached by content
        run = runs[name]
        print(name, f"{run.wall_time:.0f} s", {k: f"{run.error[k]:.1e}" for k in OUTPUTS})
    stiff = runs["GJ = 1000 EI"]
    when = datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M")
    machine = platform.processor() or platform.machine()
    lines = [
        f"3D reference rod, Kane's spin-up (Ω_s = 4 rad/s) with the panel 0.5 m above the "
        f"axis, 0–{T_END:g} s; levels {LEVELS}; {when} UTC, {machine}, load "
        f"{os.getloadavg()[0]:.1f}.",
        "",
        "| case | peak \\|v\\| (m) | peak \\|w\\| (m) | peak \\|twist\\| (rad) | v, w moved by "
        "torsion (m) | est. error u / v / w (m) | est. error twist (rad) | "
        "wall time of the levels (s) |",
        "|---|---:|---:|---:|---:|---:|---:|---:|",
    ]
    for name, run in runs.items():
        moved = "—"
        if run is not stiff and "EI_y" not in name:
            dv = np.max(np.abs(run.tip_v - stiff.tip_v))
            dw = np.max(np.abs(run.tip_w - stiff.tip_w))
            moved = f"{dv:.2e} / {dw:.2e}"
        errors = " / ".join(f"{run.error[k]:.1e}" for k in ("tip_u", "tip_v", "tip_w"))
        lines.append(
            f"| {name} | {np.max(np.abs(run.tip_v)):.4f} | {np.max(np.abs(run.tip_w)):.4f} | "
            f"{np.max(np.abs(run.tip_twist)):.5f} | {moved} | {errors} | "
            f"{run.error['tip_twist']:.1e} | {run.wall_time:.0f} |"
        )
    lines += [
        "",
        "Units against each case: max |error| of tip v / w (m) (and tip twist, rad, with "
        f"torsion) over 0–{T_END:g} s, and the wall time of the model's CasADi run (IDAS, "
        "rtol 1e-10; not a compiled unit).",
        "",
        "| unit | " + " | ".join(runs) + " |",
        "|---|" + "---:|" * len(runs),
    ]
    units = (("exact", Modes(6, 6, 3)), ("kane", Modes(4, 4, 2)), ("exact", Modes(6, 6, 3, 4)))
    for key, modes in units:
        cells = []
        for name, run in runs.items():
            if modes.torsion and run is stiff:  # its twist modes would only make it stiff
                cells.append("—")
                continue
            model = cases()[name].model(key, modes)
            started = time.perf_counter()
            result = simulate_model(
                model, stop_time=T_END, output_interval=0.05, rtol=1e-10, atol=1e-10
            )
            seconds = time.perf_counter() - started
            dv = np.max(np.abs(result["tip.v"] - run.tip_v))
            dw = np.max(np.abs(result["tip.w"] - run.tip_w))
            twist = ""
            if modes.torsion:
                twist = f" / {np.max(np.abs(result['tip.twist'] - run.tip_twist)):.1e} rad"
            cells.append(f"{dv:.1e} / {dw:.1e}{twist} ({seconds:.1f} s)")
            print(key, name, cells[-1], flush=True)
        label = f"{key} {modes.inplane} + {modes.outofplane}"
        label += f" + {modes.torsion} twist" if modes.torsion else ""
        lines.append(f"| {label} | " + " | ".join(cells) + " |")
    text = "\n".join(lines) + "\n"
    RESULTS.write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
