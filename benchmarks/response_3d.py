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
import math
import os
import time
from collections.abc import Mapping
from dataclasses import dataclass, field, replace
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


@dataclass
class Run:
    """One cell: the largest |error| of each tip output the unit has, the run's CPU time
    (s), the unit's solver ("" for an IDAS run) or, instead, why there is no result."""

    errors: dict[str, float] = field(default_factory=dict)
    cpu: float = math.nan
    solver: str = ""
    failure: str = ""

    def text(self, solver: bool = True) -> str:
        """ "u / v / w / twist (time)" or "u / v / w / twist, time (solver)"; "—" for an
        output the unit does not have."""
        if self.failure:
            return self.failure
        errors = self.error_text()
        if not self.solver:
            return f"{errors} ({self.cpu:.1f} s)"
        return f"{errors}, {cpu_text(self.cpu)}" + (f" ({self.solver})" if solver else "")

    def error_text(self) -> str:
        """ "u / v / w / twist" to two figures, "—" for an output the unit does not have."""
        return " / ".join(
            f"{self.errors[name]:.1e}" if name in self.errors else "—" for name in TIP_OUTPUTS
        )


RIGID = Run(failure="— (rigid section)")  # exact with torsion on a case of a rigid section


def tip_errors(outputs: Mapping[str, np.ndarray], truth: RodResult) -> dict[str, float]:
    """The largest |error| over the case of each tip output in ``outputs`` (inf if it is
    not finite)."""
    errors = {}
    for name, values in outputs.items():
        difference = np.abs(np.asarray(values) - getattr(truth, name.replace(".", "_")))
        errors[name] = float(np.max(difference)) if np.all(np.isfinite(difference)) else math.inf
    return errors


def model_run(model: Model, case: Case3d, truth: RodResult) -> Run:
    """The model's errors by IDAS at 1e-10 and the CPU time of that run."""
    try:
        started = time.process_time()
        result = simulate_model(
            model, stop_time=case.t_end, output_interval=OUTPUT_INTERVAL, rtol=1e-10, atol=1e-10
        )
        seconds = time.process_time() - started
    except Exception as error:  # a diverging model's solver stops: say so in the table
        return Run(failure=f"failed ({type(error).__name__})")
    outputs = {name: result[name] for name in TIP_OUTPUTS if name in model.output_names}
    return Run(tip_errors(outputs, truth), seconds)


def solver_label(fmu: Path) -> str:
    """The unit's default solver, from its description's start values: "RK4 × n" (substeps
    per communication step) or the method with its relative tolerance."""
    description = fmpy.read_model_description(str(fmu), validate=False)
    starts = {v.name: v.start for v in description.modelVariables}
    method = SolverMethod(int(starts["solver.method"]))
    if method == SolverMethod.RK4:
        return f"RK4 × {int(starts['solver.substeps'])}"
    return f"{METHOD_NAMES[method]}, rtol {float(starts['solver.rtol']):g}"


def cpu_text(seconds: float) -> str:
    """A CPU time in ms below a second, in s above."""
    if seconds >= 1.0:
        return f"{seconds:.1f} s"
    return f"{seconds * 1e3:.0f} ms" if seconds >= 0.01 else f"{seconds * 1e3:.1f} ms"


def unit_run(model: Model, case: Case3d, truth: RodResult) -> Run:
    """The compiled unit of ``model`` with its default solver, run in the C loop: its
    errors against the reference and its CPU time (shortest of three runs)."""
    unit_model = replace(model, stop_time=case.t_end, output_interval=OUTPUT_INTERVAL)
    try:
        fmu = build_fmu(unit_model)
    except Exception as error:  # the build's own message says why
        return Run(failure=f"not built ({type(error).__name__}: {first_sentence(str(error))})")
    names = [name for name in TIP_OUTPUTS if name in model.output_names]
    run = CUnit.load(fmu).run({}, case.t_end, OUTPUT_INTERVAL, outputs=names, repeats=3)
    solver = solver_label(fmu)
    if not run.ok:
        at = run.failed_step * OUTPUT_INTERVAL
        return Run(failure=f"failed at t = {at:g} s ({first_sentence(run.message)}; {solver})")
    return Run(tip_errors(run.outputs, truth), run.cpu_seconds, solver)


def first_sentence(text: str) -> str:
    """The first sentence of a message, without "|" (it would split a table cell)."""
    return text.split(". ")[0].split("\n")[0].replace("|", "/").strip()


def summary(
    labels: list[str], cases: list[str], model_rows: list[list[Run]], unit_rows: list[list[Run]]
) -> str:
    """What the two tables say together: the units' CPU time against the IDAS runs', and
    each cell whose unit errors differ from its model's to the figures shown (the unit's
    solver error where the model's is smaller)."""
    cells = [
        (label, case, model, unit)
        for label, model_row, unit_row in zip(labels, model_rows, unit_rows, strict=True)
        for case, model, unit in zip(cases, model_row, unit_row, strict=True)
        if not model.failure and not unit.failure
    ]
    if not cells:
        return "No unit ran."
    unit_cpu = [unit.cpu for *_, unit in cells]
    model_cpu = [model.cpu for _, _, model, _ in cells]
    changes = [
        f"{name} of {label} on {case} {error:.1e} → {unit.errors[name]:.1e}"
        for label, case, model, unit in cells
        for name, error in model.errors.items()
        if f"{error:.1e}" != f"{unit.errors[name]:.1e}"
    ]
    same = sum(1 for *_, model, unit in cells if model.error_text() == unit.error_text())
    failed = sum(1 for row in unit_rows for run in row if run.failure and run is not RIGID)
    return (
        f"The units took {cpu_text(min(unit_cpu))} to {cpu_text(max(unit_cpu))} of CPU per run "
        f"(their models' IDAS runs {min(model_cpu):.1f}–{max(model_cpu):.1f} s). In {same} of "
        f"{len(cells)} cells the unit's errors are its model's to the two figures shown"
        + (f"; they differ in {'; '.join(changes)}" if changes else "")
        + (f"; {failed} unit(s) did not run, as their cells say." if failed else ".")
    )


def table(
    cases: dict[str, Case3d],
    references: dict[str, RodResult],
    labels: list[str],
    model_rows: list[list[Run]],
    unit_rows: list[list[Run]],
    loads: tuple[float, float],
) -> list[str]:
    """The section's text: how it was measured, the references' sizes and the two tables
    (a solver shared by every unit is said once, not in every cell)."""
    solvers = {run.solver for row in unit_rows for run in row if run.solver}
    shared = next(iter(solvers)) if len(solvers) == 1 else None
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
        *(
            "| " + " | ".join([label, *(run.text() for run in row)]) + " |"
            for label, row in zip(labels, model_rows, strict=True)
        ),
        "",
        "**What the unit costs.** The same models built into units (`fmubeam.fmu.build_fmu`, "
        "the motion prescribed inside), each with its default solver chosen from its "
        "stiffness for the 0.05 s communication step ("
        + (
            f"every unit chose {shared}"
            if shared
            else "in parentheses: RK4 × substeps per step, or the method and its relative tolerance"
        )
        + "), run in a C loop of fmi2DoStep / "
        "fmi2GetReal (`CUnit` of `benchmarks/common.py`, no Python in the loop). Each cell: "
        "the unit's largest |error| u / v / w / twist at those settings against the same "
        "reference (its model's error plus its solver's), then the CPU time of the whole run "
        "(thread CPU, shortest of 3 runs).",
        "",
        *header,
        *(
            "| " + " | ".join([label, *(run.text(solver=not shared) for run in row)]) + " |"
            for label, row in zip(labels, unit_rows, strict=True)
        ),
        "",
        summary(labels, list(cases), model_rows, unit_rows),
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
    load = os.getloadavg()[0]
    labels, model_rows, unit_rows = [], [], []
    for label, formulation, modes in units():
        model_row, unit_row = [], []
        for name, case in cases.items():
            if modes.torsion and not case.torsion:  # the case stands for a rigid section
                model_row.append(RIGID)
                unit_row.append(RIGID)
                continue
            model = case.model(formulation, modes)
            model_row.append(model_run(model, case, references[name]))
            unit_row.append(unit_run(model, case, references[name]))
            print(label, name, model_row[-1].text(), "|", unit_row[-1].text(), flush=True)
        labels.append(label)
        model_rows.append(model_row)
        unit_rows.append(unit_row)
    loads = (load, os.getloadavg()[0])
    lines = table(cases, references, labels, model_rows, unit_rows, loads)
    RESULTS.write_text("\n".join(lines) + "\n", encoding="utf-8")
    for document in ("validation.md", "accuracy.md"):
        path = DOCS_DIR / document
        text = path.read_text(encoding="utf-8") if path.exists() else ""
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(replace_section(text, RESPONSE_3D, lines), encoding="utf-8")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
