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
A second table gives what ships: each model built into a unit (:func:`fmubeam.fmu.build_fmu`,
cached by content in ``FMUBEAM_CACHE``) with the motion still prescribed inside it, its
default solver chosen from its stiffness for the 0.05 s communication step (RK4 with its
substeps, or Radau5), run in the C loop of :class:`benchmarks.common.CUnit` (no Python in
the loop; the shortest thread CPU time of three runs), and its error at those settings
against the same reference: the model's error plus its solver's.
A formulation without an output shows "—"; one without torsion is compared as it is on
the twisting cases (its error is what neglecting torsion costs); `exact` with torsion runs
on the twisting cases only (the others stand for a torsionally rigid section, whose
twist modes, at GJ = 1000 EI, would only make its run stiff).

The two tables go into benchmarks/results/response_3d.md and, between its markers, into
docs/validation.md and docs/accuracy.md (``--update-results``).

    python -m benchmarks response_3d [--update-results] [--cases NAME ...]
"""

from __future__ import annotations

import argparse
import os
import time
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path

import fmpy
import numpy as np

from benchmarks.common import METHOD_NAMES, CUnit, axial_modes_for
from benchmarks.outputs import DOCS_DIR, RESULTS_DIR, machine
from fmubeam.fmu import build_fmu
from fmubeam.fmu.solver import SolverMethod
from fmubeam.model.contract import Model
from fmubeam.model.formulations import KEYS
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model
from fmubeam.studies.reference.motions import (
    OUTPUT_INTERVAL,
    TIP_OUTPUTS,
    BaseMotion,
    Case3d,
    cases_3d,
)
from fmubeam.studies.reference.rod_run import RodResult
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


RIGID = "— (rigid section)"  # exact with torsion on a case standing for a rigid section


def tip_errors(outputs: Mapping[str, np.ndarray], truth: RodResult) -> str:
    """ "u / v / w / twist": the largest |error| of each tip output, "—" where it has none."""
    errors = []
    for name in TIP_OUTPUTS:
        if name not in outputs:
            errors.append("—")
            continue
        reference = getattr(truth, name.replace(".", "_"))
        error = float(np.max(np.abs(np.asarray(outputs[name]) - reference)))
        errors.append(f"{error:.1e}" if np.isfinite(error) else "nan")
    return " / ".join(errors)


def model_cell(model: Model, case: Case3d, truth: RodResult) -> str:
    """ "u / v / w / twist (s)": the model's errors by IDAS at 1e-10 and its CPU time."""
    try:
        started = time.process_time()
        result = simulate_model(
            model, stop_time=case.t_end, output_interval=OUTPUT_INTERVAL, rtol=1e-10, atol=1e-10
        )
        seconds = time.process_time() - started
    except Exception as error:  # a diverging model's solver stops: say so in the table
        return f"failed ({type(error).__name__})"
    outputs = {name: result[name] for name in TIP_OUTPUTS if name in model.output_names}
    return f"{tip_errors(outputs, truth)} ({seconds:.1f} s)"


def solver_label(fmu: Path) -> str:
    """The unit's default solver, from its description's start values: "RK4 × n" or the
    method with its relative tolerance."""
    description = fmpy.read_model_description(str(fmu), validate=False)
    starts = {v.name: v.start for v in description.modelVariables}
    method = SolverMethod(int(starts["solver.method"]))
    if method == SolverMethod.RK4:
        return f"RK4 × {int(starts['solver.substeps'])}"
    return f"{METHOD_NAMES[method]} {float(starts['solver.rtol']):g}"


def cpu_text(seconds: float) -> str:
    """A CPU time in ms below a second, in s above."""
    if seconds >= 1.0:
        return f"{seconds:.1f} s"
    return f"{seconds * 1e3:.0f} ms" if seconds >= 0.01 else f"{seconds * 1e3:.1f} ms"


def unit_cell(model: Model, case: Case3d, truth: RodResult) -> str:
    """ "u / v / w / twist, CPU (solver)": the compiled unit of ``model`` with its default
    solver, run in the C loop: its errors against the reference and its CPU time."""
    unit_model = replace(model, stop_time=case.t_end, output_interval=OUTPUT_INTERVAL)
    try:
        fmu = build_fmu(unit_model)
    except Exception as error:  # the build's own message says why
        return f"not built ({type(error).__name__}: {first_sentence(str(error))})"
    names = [name for name in TIP_OUTPUTS if name in model.output_names]
    run = CUnit.load(fmu).run({}, case.t_end, OUTPUT_INTERVAL, outputs=names, repeats=3)
    if not run.ok:
        return (
            f"failed at t = {run.failed_step * OUTPUT_INTERVAL:g} s "
            f"({first_sentence(run.message)}; {solver_label(fmu)})"
        )
    return f"{tip_errors(run.outputs, truth)}, {cpu_text(run.cpu_seconds)} ({solver_label(fmu)})"


def first_sentence(text: str) -> str:
    """The first sentence of a message, without "|" (it would split a table cell)."""
    return text.split(". ")[0].split("\n")[0].replace("|", "/").strip()


def table(
    cases: dict[str, Case3d],
    references: dict[str, RodResult],
    model_rows: list[list[str]],
    unit_rows: list[list[str]],
    loads: tuple[float, float],
) -> list[str]:
    """The section's text: how it was measured, the references' sizes and the two tables."""
    lines = [
        "## 3D time response: every formulation against the 3D rod",
        "",
        "Written by `python -m benchmarks response_3d --update-results` (`benchmarks/"
        "response_3d.py`, its docstring says how); the same tables are in docs/validation.md "
        "and docs/accuracy.md. Modal formulations "
        f"{MODAL} + {MODAL} bending functions, `exact` {EXACT} + {EXACT} and 3 strain "
        f"functions, with {TWIST} twist functions in its last row. Measured "
        f"{time.strftime('%Y-%m-%d', time.gmtime())} on {machine()}, shared (load "
        f"{loads[0]:.1f} at the start, {loads[1]:.1f} at the end).",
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
    header = ["| unit | " + " | ".join(cases) + " |", "|---|" + "---:|" * len(cases)]
    lines += [
        "",
        "**What the model is worth.** Each cell: the largest |error| over the case of tip.u / "
        "tip.v / tip.w (m) / tip.twist (rad) of the model run by CasADi IDAS at rtol = atol = "
        "1e-10 (the formulation's own error) and the CPU time of that run in parentheses "
        "(an IDAS run, not a compiled unit's cost); — where the unit has no such output.",
        "",
        *header,
        *("| " + " | ".join(row) + " |" for row in model_rows),
        "",
        "**What the unit costs.** The same models built into units (`fmubeam.fmu.build_fmu`, "
        "the motion prescribed inside), each with its default solver chosen from its "
        "stiffness for the 0.05 s communication step (in parentheses: RK4 × substeps per "
        "step, or Radau5 with its relative tolerance), run in a C loop of fmi2DoStep / "
        "fmi2GetReal (`CUnit` of `benchmarks/common.py`, no Python in the loop). Each cell: "
        "the unit's largest |error| u / v / w / twist at those settings against the same "
        "reference (its model's error plus its solver's), then the CPU time of the whole run "
        "(thread CPU, shortest of 3 runs).",
        "",
        *header,
        *("| " + " | ".join(row) + " |" for row in unit_rows),
    ]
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
    loads = os.getloadavg()[0]
    model_rows, unit_rows = [], []
    for label, formulation, modes in units():
        model_row, unit_row = [label], [label]
        for name, case in cases.items():
            if modes.torsion and not case.torsion:  # the case stands for a rigid section
                model_row.append(RIGID)
                unit_row.append(RIGID)
                continue
            model = case.model(formulation, modes)
            model_row.append(model_cell(model, case, references[name]))
            unit_row.append(unit_cell(model, case, references[name]))
            print(label, name, model_row[-1], "|", unit_row[-1], flush=True)
        model_rows.append(model_row)
        unit_rows.append(unit_row)
    lines = table(cases, references, model_rows, unit_rows, (loads, os.getloadavg()[0]))
    RESULTS.write_text("\n".join(lines) + "\n", encoding="utf-8")
    for document in ("validation.md", "accuracy.md"):
        path = DOCS_DIR / document
        text = path.read_text(encoding="utf-8") if path.exists() else ""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(replace_section(text, RESPONSE_3D, lines), encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
