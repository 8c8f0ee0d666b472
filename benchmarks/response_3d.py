"""3D time responses: every formulation against the converged 3D rod (tip u, v, w, twist).

The cases are :func:`fmubeam.studies.reference.motions.cases_3d`: Kane's spin-up while the
hub rolls about the beam, the shipped base-motion scene (``models/kane_base_motion_3d.toml``,
its nine input signals as closed forms of time), and Kane's boom with a 5 kg panel 0.5 m
above its axis on the spin-up and on a rest-to-rest slew of 1 rad in 10 s about the hub
axis (1, 1, 1)/√3, root 1 m from the hub's centre, each for GJ = EI/1.3, GJ = EI/10 and
GJ = EI/10 with EI_y = 10 EI_z. The first two cases have no panel and a torsionally rigid
section without rotary inertia (GJ = 1000 EI, ρI_p a thousandth of a tube's), the section
the units without torsion assume. Each case's reference
is :func:`~fmubeam.studies.reference.rod_run.converged_rod` at (4, 0.02 s), (8, 0.01 s),
(16, 0.005 s), cached by content. Each unit's model takes the same motion as closed forms
of time (:meth:`~fmubeam.studies.reference.motions.BaseMotion.prescribe`) and runs by
CasADi's IDAS at rtol = atol = 1e-10 (not a compiled unit), so its error is the model's.
A formulation without an output shows "—"; one without torsion is compared as it is on
the twisting cases (its error is what neglecting torsion costs); `exact` with torsion runs
on the twisting cases only (the others stand for a torsionally rigid section, whose
twist modes, at GJ = 1000 EI, would only make its run stiff).

The one table goes into benchmarks/results/response_3d.md and, between its markers, into
docs/validation.md and docs/accuracy.md (``--update-results``).

    python -m benchmarks response_3d [--update-results] [--cases NAME ...]
"""

from __future__ import annotations

import argparse
import os
import time
from pathlib import Path

import numpy as np

from benchmarks.common import axial_modes_for
from benchmarks.outputs import DOCS_DIR, RESULTS_DIR
from fmubeam.model.formulations import KEYS
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.motions import TIP_OUTPUTS, BaseMotion, Case3d, cases_3d
from fmubeam.studies.scenes import load_scene
from fmubeam.studies.validation.report import RESPONSE_3D, replace_section

ROOT = Path(__file__).resolve().parents[1]
SCENE = ROOT / "models" / "kane_base_motion_3d.toml"
RESULTS = RESULTS_DIR / "response_3d.md"
MODAL = 4  # bending functions per plane of the modal formulations
EXACT = 6  # and of exact
TWIST = 4  # twist functions of exact with torsion


def scene_motion() -> BaseMotion:
    """The shipped base-motion scene's input signals, as closed forms of time."""
    return BaseMotion(dict(load_scene(SCENE).inputs))


def units() -> list[tuple[str, str, Modes]]:
    """(label, formulation, modes) of each row."""
    rows = [
        (f"`{key}` {MODAL} + {MODAL}", key, Modes(MODAL, MODAL, axial_modes_for(key)))
        for key in KEYS
        if key != "exact"
    ]
    rows.append((f"`exact` {EXACT} + {EXACT}", "exact", Modes(EXACT, EXACT, 3)))
    rows.append(
        (f"`exact` {EXACT} + {EXACT} + {TWIST} twist", "exact", Modes(EXACT, EXACT, 3, TWIST))
    )
    return rows


def cell(case: Case3d, truth, formulation: str, modes: Modes) -> str:
    """ "u / v / w / twist (s)": the largest |error| of each tip output and the run time."""
    if modes.torsion and not case.torsion:
        return "— (rigid section)"  # the case stands for a torsionally rigid beam
    try:
        model = case.model(formulation, modes)
        started = time.process_time()
        result = simulate_model(
            model, stop_time=case.t_end, output_interval=0.05, rtol=1e-10, atol=1e-10
        )
        seconds = time.process_time() - started
    except Exception as error:  # a diverging model's solver stops: say so in the table
        return f"failed ({type(error).__name__})"
    errors = []
    for name in TIP_OUTPUTS:
        if name not in model.output_names:
            errors.append("—")
            continue
        reference = getattr(truth, name.replace(".", "_"))
        error = float(np.max(np.abs(result[name] - reference)))
        errors.append(f"{error:.1e}" if np.isfinite(error) else "nan")
    return " / ".join(errors) + f" ({seconds:.1f} s)"


def table(cases: dict[str, Case3d], references: dict, rows: list[list[str]]) -> list[str]:
    """The section's text: how it was measured, the references' sizes and the table."""
    load = os.getloadavg()[0]
    lines = [
        "## 3D time response: every formulation against the 3D rod",
        "",
        "Written by `python -m benchmarks response_3d --update-results` (`benchmarks/"
        "response_3d.py`, its docstring says how); the same table is in docs/validation.md "
        "and docs/accuracy.md. Each cell: the largest |error| over the case of tip.u / tip.v"
        " / tip.w (m) / tip.twist (rad) and the CPU time of the model's run (CasADi IDAS at "
        f"1e-10, not a compiled unit); — where the unit has no such output. Modal "
        f"formulations {MODAL} + {MODAL} bending functions, `exact` {EXACT} + {EXACT} and 3 "
        f"strain functions, with {TWIST} twist functions in its last row. Measured "
        f"{time.strftime('%Y-%m-%d', time.gmtime())} on a shared 2-core machine (load "
        f"{load:.1f}).",
        "",
        "| case | 0–t (s) | peak \\|u\\| / \\|v\\| / \\|w\\| (m) / \\|twist\\| (rad) | rod's est. "
        "error u / v / w / twist | rod wall time, 3 levels (s) |",
        "|---|---:|---:|---:|---:|",
    ]
    for name, case in cases.items():
        truth = references[name]
        keys = [n.replace(".", "_") for n in TIP_OUTPUTS]
        peaks = " / ".join(f"{np.max(np.abs(getattr(truth, k))):.2e}" for k in keys)
        errors = " / ".join(f"{truth.error[k]:.0e}" for k in keys)
        lines.append(f"| {name} | {case.t_end:g} | {peaks} | {errors} | {truth.wall_time:.0f} |")
    lines += ["", "| unit | " + " | ".join(cases) + " |", "|---|" + "---:|" * len(cases)]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", nargs="+", default=None, help="names of cases_3d()")
    args = parser.parse_args()
    cases = cases_3d(scene_motion())
    if args.cases:
        unknown = sorted(set(args.cases) - set(cases))
        if unknown:
            raise SystemExit(f"no cases {unknown}; allowed: {', '.join(cases)}")
        cases = {name: cases[name] for name in args.cases}
    references = {}
    for name, case in cases.items():
        references[name] = case.reference()
        print(name, f"reference {references[name].wall_time:.0f} s", flush=True)
    rows = []
    for label, formulation, modes in units():
        row = [label]
        for name, case in cases.items():
            row.append(cell(case, references[name], formulation, modes))
            print(label, name, row[-1], flush=True)
        rows.append(row)
    lines = table(cases, references, rows)
    RESULTS.write_text("\n".join(lines) + "\n", encoding="utf-8")
    for document in ("validation.md", "accuracy.md"):
        path = DOCS_DIR / document
        text = path.read_text(encoding="utf-8") if path.exists() else ""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(replace_section(text, RESPONSE_3D, lines), encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
