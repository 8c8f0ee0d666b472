"""Error against the number of bending modes of every formulation on the benchmark cases.

Each formulation is built once per number of in-plane bending modes n as a unit (Kane's
spin-up profile, T_s = 15 s, R = 0, outputs tip.u and tip.v) and run on the five benchmark
cases by setting the beam and the final spin rate at run time: Kane's beam at Ω_s = 4, 6
and 10 rad/s, Wu & Haug's at 4 and 10, 0–30 s, output every 0.01 s. The unit's solver is
set tight so that what is measured is the model's error: DOPRI5 at rtol = atol = 1e-10
(scaled by the state nominals) for the units without axial states, Radau IIA at 1e-10 for
those with them. The error is the largest |tip.v − reference| and |tip.u − reference| over
the 3001 output times, against the converged reference shipped with the package
(:func:`fmubeam.studies.reference.load_converged`; estimated tip errors below 1e-8 m).

Axial fields: 3 functions (rod modes, or the rod-mode strain basis of ``exact``,
``hanagud_sarkar`` and ``nonlinear``), as each formulation's default treats them: states,
stiff ones for the strain basis (Radau). For comparison the modal DF-1 models as they were
(4 complete-basis axial modes as states) at n = 4, and ``exact`` at n = 4, 6, 8 with its
stretch condensed (``axial_field = "quasi_static"``: algebraic unknowns, DOPRI5).

    python -m benchmarks accuracy [--quick] [--formulations ...] [--modes 2 4 ...]

writes benchmarks/results/accuracy.csv, docs/accuracy.md (tables) and
docs/accuracy.png (figure). The full grid builds about 70 units.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import time
from dataclasses import asdict, dataclass
from itertools import product
from pathlib import Path

import matplotlib

from benchmarks.outputs import DOCS_DIR, RESULTS_DIR, csv_rows

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from fmubeam.fmu import build_fmu
from fmubeam.model import formulations
from fmubeam.model.assembly import available_outputs, build_model
from fmubeam.model.beam import preset
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import UnitRunner
from fmubeam.studies.reference.converged import CASES as CONVERGED
from fmubeam.studies.reference.converged import load_converged
from fmubeam.studies.validation.report import (
    KEPT_BEGIN,
    KEPT_END,
    RESPONSE_3D,
    kept_section,
    replace_section,
)

ROOT = Path(__file__).resolve().parents[1]
# the prescribed spin-up cases of the converged reference: (beam preset, Ω_s)
CASES = {
    name: (case.beam_preset, case.Omega_s)
    for name, case in CONVERGED.items()
    if case.free_hub_J is None
}
MODES = (2, 3, 4, 6, 8, 10, 12)
# conventional diverges on every case (the spin passes its first bending frequency)
DEFAULT_KEYS = ("exact", "hanagud_sarkar", "nonlinear", "kane", "vigneron", "laskin",
                "banerjee", "kaza_kvaternik", "likins")  # fmt: skip
QUICK_MODES = (2, 4, 6)
DOPRI5, RADAU5 = 1, 2
TOLERANCE = 1e-10


@dataclass
class Row:
    formulation: str
    variant: str
    inplane: int
    axial: int
    case: str
    tip_v_error: float
    tip_u_error: float
    run_cpu: float
    build_seconds: float
    states: int


def reference(case: str) -> dict[str, np.ndarray]:
    data = load_converged(case)
    return {"tip_u": data.tip_u, "tip_v": data.tip_v}


def beam_parameters(name: str) -> dict[str, float]:
    beam = preset(name)
    return {"beam.L": beam.L, "beam.rhoA": beam.rhoA, "beam.EI": beam.EI, "beam.EA": beam.EA}


def variants(
    keys: list[str], modes: tuple[int, ...], others: bool = True
) -> list[tuple[str, str, Modes]]:
    """(formulation, variant label, modes) of the grid; ``others`` False: defaults only."""
    grid = []
    for key in keys:
        spec = formulations.get(key)
        axial = 3 if spec.has_axial_field else 0
        for n in modes:
            grid.append((key, "default", Modes(inplane=n, axial=max(axial, 1))))
        if not others:
            continue
        if spec.axial_strain in ("moderate", "green") and 4 in modes:
            locked = Modes(inplane=4, axial=4, axial_basis="complete", axial_field="dynamic")
            grid.append((key, "modal axial (complete, states)", locked))
        if key == "exact":
            for n in (4, 6, 8):
                if n in modes:
                    condensed = Modes(inplane=n, axial=3, axial_field="quasi_static")
                    grid.append((key, "condensed quasi-static stretch", condensed))
    return grid


def measure(key: str, variant: str, modes: Modes, cache: str | None) -> list[Row]:
    hub = HubMotion(Omega_s=4.0, T_s=15.0)
    outputs = [n for n in ("tip.u", "tip.v") if n in available_outputs(key, hub, modes)]
    model = build_model(
        key, "kane1987", hub, modes, outputs=outputs, fixed={"hub.R": 0.0, "hub.J": 0.0}
    )
    method = RADAU5 if model.summary.axial_field == "dynamic" else DOPRI5
    started = time.perf_counter()
    path = build_fmu(model, cache_dir=cache)
    build_seconds = time.perf_counter() - started
    rows = []
    with UnitRunner(str(path)) as runner:
        for case, (beam, omega) in CASES.items():
            start = {
                **{k: v for k, v in beam_parameters(beam).items() if k in model.parameter_names},
                "spinup.Omega_s": omega,
                **({"likins.Omega": omega} if "likins.Omega" in model.parameter_names else {}),
                "solver.method": method,
                "solver.rtol": TOLERANCE,
                "solver.atol": TOLERANCE,
            }
            cpu = time.process_time()
            try:
                result = runner.simulate(stop_time=30.0, output_interval=0.01, start_values=start)
                truth = reference(case)
                errors = [
                    float(np.max(np.abs(np.asarray(result[name]) - truth[name.replace(".", "_")])))
                    if name in outputs
                    else np.nan
                    for name in ("tip.v", "tip.u")
                ]
            except Exception as error:  # a diverging model fails its solver: record it
                print(f"  {key} {variant} n={modes.inplane} {case}: failed ({error})")
                errors = [np.inf, np.inf]
            cpu = time.process_time() - cpu
            rows.append(
                Row(key, variant, modes.inplane, modes.axial, case, *errors, cpu, build_seconds,
                    len(model.states))
            )  # fmt: skip
    return rows


def table(rows: list[Row], case: str, modes: tuple[int, ...]) -> list[str]:
    lines = [
        "| formulation | " + " | ".join(f"n = {n}" for n in modes) + " |",
        "|---|" + "---:|" * len(modes),
    ]
    labels = sorted(
        {(r.formulation, r.variant) for r in rows},
        key=lambda fv: (formulations.KEYS.index(fv[0]), fv[1] != "default"),
    )
    for key, variant in labels:
        cells = []
        for n in modes:
            match = [
                r
                for r in rows
                if (r.formulation, r.variant, r.inplane, r.case) == (key, variant, n, case)
            ]
            cells.append(_number(match[0].tip_v_error) if match else "")
        if any(cells):
            name = f"`{key}`" + ("" if variant == "default" else f" ({variant})")
            lines.append(f"| {name} | " + " | ".join(cells) + " |")
    return lines


def summary(rows: list[Row]) -> list[str]:
    """Per formulation: the floor (error at the most modes measured) on each case, and the
    fewest modes within 10 % of it on every case (or within 1e-5 m where the floor is
    below that)."""
    lines = [
        "| formulation | floor: " + " | ".join(CASES) + " | modes to reach it "
        "| modes for ≤ 1e-5 m on every case |",
        "|---|" + "---:|" * len(CASES) + "---:|---:|",
    ]
    for key in formulations.KEYS:
        mine = [r for r in rows if r.formulation == key and r.variant == "default"]
        if not mine:
            continue
        most = max(r.inplane for r in mine)
        floor = {r.case: r.tip_v_error for r in mine if r.inplane == most}

        enough = min((r.inplane for r in mine if _within(mine, r.inplane, floor)), default=most)
        cells = " | ".join(_number(floor[c]) for c in CASES)
        target = sorted(
            n for n in {r.inplane for r in mine}
            if all(r.tip_v_error <= 1e-5 for r in mine if r.inplane == n)
        )  # fmt: skip
        lines.append(
            f"| `{key}` | {cells} | {enough} (of {most}) | {target[0] if target else 'none'} |"
        )
    return lines


def _within(rows: list[Row], n: int, floor: dict[str, float]) -> bool:
    """Whether the errors with n modes are within 10 % of the floor on every case (within
    1e-5 m where the floor is smaller than that)."""
    at_n = {r.case: r.tip_v_error for r in rows if r.inplane == n}
    return all(abs(at_n[c] - floor[c]) <= max(0.1 * floor[c], min(1e-5, floor[c])) for c in CASES)


def _number(value: float) -> str:
    if not np.isfinite(value) or value > 10:
        return "diverges"
    return f"{value:.1e}"


def figure(rows: list[Row], path: Path) -> None:
    fig, axes = plt.subplots(1, len(CASES), figsize=(4 * len(CASES), 4), sharey=True)
    for ax, case in zip(axes, CASES, strict=True):
        for key in formulations.KEYS:
            points = sorted(
                (r.inplane, r.tip_v_error)
                for r in rows
                if r.formulation == key
                and r.variant == "default"
                and r.case == case
                and np.isfinite(r.tip_v_error)
                and r.tip_v_error < 10
            )
            if points:
                ax.loglog(*zip(*points, strict=True), "o-", label=key, ms=3)
        ax.axhline(1e-5, color="k", lw=0.8, ls="--")
        ax.set_title(case)
        ax.set_xlabel("in-plane bending modes n")
        ax.grid(True, which="both", alpha=0.3)
    axes[0].set_ylabel("max |tip.v error| over 0–30 s (m)")
    axes[-1].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=110)


def report(
    rows: list[Row], modes: tuple[int, ...], seconds: float, extras: dict[str, list[str]]
) -> str:
    load = os.getloadavg()
    lines = [
        "# Accuracy: error against the number of modes",
        "",
        "Generated by `benchmarks/accuracy.py` (see its docstring for the method); do not edit",
        "by hand.",
        "",
        f"- machine: {os.cpu_count()} cores, Python {platform.python_version()}, "
        f"load average at the end {load[0]:.1f}, {load[1]:.1f}, {load[2]:.1f} (shared)",
        f"- date: {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; CPU time of the "
        f"{len(rows)} runs {sum(r.run_cpu for r in rows):.0f} s, units built or taken from the "
        "cache",
        "",
        "Largest |tip.v error| over 0–30 s (m) against the converged geometrically exact",
        "reference shipped with the package (`fmubeam.studies.reference.load_converged`,",
        "estimated tip errors ≤ 1e-8 m), per formulation and number of in-plane bending modes",
        "n. The dashed line of the figure is 1e-5 m.",
        "",
        "![error against modes](accuracy.png)",
        "",
        "## Floors",
        "",
        "The error left with the most modes measured (m), and the fewest modes within 10 % of",
        "it on every case (within 1e-5 m of it where it is smaller):",
        "",
        *summary(rows),
        "",
    ]
    for case in CASES:
        lines += [f"## {case}", "", *table(rows, case, modes), ""]
    for title, body in extras.items():
        lines += [f"## {title}", "", *body, ""]
    return "\n".join(lines)


def write_floors(rows: list[Row], path: Path) -> None:
    """Put the floors table into ``path`` (docs/validation.md) between the markers its own
    generator keeps (:data:`fmubeam.studies.validation.report.KEPT_BEGIN`)."""
    load = os.getloadavg()
    section = [
        "## What each formulation reaches: error against the number of modes",
        "",
        "Written by `benchmarks/accuracy.py` (tables per case and figure in",
        "[accuracy.md](accuracy.md)). Each formulation is a unit built per number n of in-plane",
        "bending modes and run on the five prescribed spin-up cases (Kane's beam at Ω_s = 4, 6,",
        "10 rad/s, Wu & Haug's at 4 and 10; T_s = 15 s, 0–30 s), solver tolerance 1e-10 so the",
        "error is the model's; largest |tip.v error| against the converged reference shipped",
        "with the package (estimated error ≤ 1e-8 m). Axial fields: 3 functions (strain",
        "functions for `exact`, `hanagud_sarkar`, `nonlinear`, as states for `exact`, its",
        "default, with Radau IIA; the two DF-1 rows were measured with the condensed field,",
        "which gives the same tip error as their default, strain coordinates as states, to",
        "2e-5 relative, `benchmarks/cured_cost.py`; rod modes as states otherwise);",
        "`likins`' nominal spin is the case's final spin.",
        'The floor is the error at the most modes measured (the number after "of");',
        "`conventional` diverges on every case (the spin passes its first bending frequency)",
        "and is not listed.",
        f"Measured {time.strftime('%Y-%m-%d', time.gmtime())} on a shared 2-core machine (load",
        f"average at the end {load[0]:.1f}).",
        "",
        *summary(rows),
    ]
    text = path.read_text(encoding="utf-8") if path.exists() else ""
    path.write_text(replace_section(text, (KEPT_BEGIN, KEPT_END), section), encoding="utf-8")


# -- the exact unit of the shipped scene, free-hub drift, build and run costs -----------

SETTINGS = (
    ("scene (Radau, rtol = atol = 1e-8)", {}),
    ("Radau, 1e-6", {"solver.method": RADAU5, "solver.rtol": 1e-6, "solver.atol": 1e-6}),
    ("DOPRI5, 1e-6", {"solver.method": DOPRI5, "solver.rtol": 1e-6, "solver.atol": 1e-6}),
    ("DOPRI5, 1e-8", {"solver.method": DOPRI5, "solver.rtol": 1e-8, "solver.atol": 1e-8}),
)


def scene_unit_rows(cache: str | None) -> list[str]:
    """`fmubeam build wu_haug_spinup --formulations exact`, run at Ω_s = 4, 10."""
    from fmpy.validation import validate_fmu

    from fmubeam.studies.scenes import build_scene_units, load_scene

    scene = load_scene("wu_haug_spinup").only(["exact"])
    unit = build_scene_units(scene, cache_dir=cache)["exact"]
    problems = validate_fmu(str(unit.path))
    lines = [
        f"The unit of `fmubeam build wu_haug_spinup --formulations exact` "
        f"({scene.modes.inplane} in-plane functions, {scene.modes.axial} axial strain functions, "
        f"{_axial_text(unit.model)}; FMPy validation: {problems or 'no problems'}), "
        "run with `spinup.Omega_s` set at run time:",
        "",
        "| solver settings | Ω_s = 4: max abs tip.v error (m) | CPU (s) | Ω_s = 10: error (m) "
        "| CPU (s) |",
        "|---|---:|---:|---:|---:|",
    ]
    with UnitRunner(str(unit.path)) as runner:
        for label, settings in SETTINGS:
            cells = []
            for omega in (4.0, 10.0):
                cpu = time.process_time()
                result = runner.simulate(
                    stop_time=30.0,
                    output_interval=0.01,
                    start_values={**settings, "spinup.Omega_s": omega},
                )
                cpu = time.process_time() - cpu
                truth = reference(f"wu_haug_{omega:g}")["tip_v"]
                error = float(np.max(np.abs(np.asarray(result["tip.v"]) - truth)))
                cells += [f"{error:.1e}", f"{cpu:.2f}"]
            lines.append(f"| {label} | " + " | ".join(cells) + " |")
    return lines


def _axial_text(model) -> str:
    """How the model's axial coordinates move, as the tables name it."""
    return "as states" if model.summary.axial_field == "dynamic" else "quasi-static"


def free_hub_rows() -> list[str]:
    """Energy and angular momentum after the torque is off, with the strain coordinates as
    states (the default) and condensed (their own inertia dropped), integrated by IDAS at
    1e-10."""
    from fmubeam.model.hub import kane_spinup
    from fmubeam.runtime.oracle import simulate_model

    lines = [
        "| formulation | modes | largest relative change of H after T_s | of T + U |",
        "|---|---|---:|---:|",
    ]
    for key, field in product(
        ("exact", "hanagud_sarkar", "nonlinear"), ("dynamic", "quasi_static")
    ):
        model = build_model(
            key,
            "kane1987",
            HubMotion(kind="free", J=40.0),
            Modes(inplane=6, axial=3, axial_field=field),
            outputs=["H", "energy.kinetic", "energy.strain"],
        )

        def torque(t: np.ndarray) -> np.ndarray:
            return 440.0 * kane_spinup(t, 4.0, 15.0)[2]

        result = simulate_model(
            model, 30.0, 0.01, rtol=1e-10, atol=1e-10, inputs={"hub.torque": torque}
        )
        after = result["time"] > 15.0 + 0.01
        momentum = result["H"][after]
        energy = (result["energy.kinetic"] + result["energy.strain"])[after]
        drift_h = np.max(np.abs(momentum - momentum[0])) / abs(momentum[0])
        drift_e = np.max(np.abs(energy - energy[0])) / abs(energy[0])
        lines.append(f"| `{key}` | 6 + 3 {_axial_text(model)} | {drift_h:.1e} | {drift_e:.1e} |")
    return lines


def rhs_microseconds(model, calls: int = 2000) -> float:
    """CPU time of one right-hand-side evaluation in C: the model's ODE generated by CasADi,
    mapped over ``calls`` random states, compiled at -O2 and called once."""
    import subprocess
    import tempfile

    import casadi as ca

    ode = ca.Function("ode", [model.t, model.x, model.u, model.p], [model.xdot]).map(calls)
    rng = np.random.default_rng(0)
    states = rng.normal(scale=1e-3, size=(len(model.states), calls))
    parameters = np.repeat(np.array(model.parameter_values())[:, None], calls, axis=1)
    with tempfile.TemporaryDirectory() as folder:
        source, library = Path(folder, "ode.c"), Path(folder, "ode.so")
        ode.generate(str(source.name), {"with_header": False})
        Path(source.name).replace(source)
        subprocess.run(["cc", "-O2", "-fPIC", "-shared", str(source), "-o", str(library)],
                       check=True)  # fmt: skip
        compiled = ca.external(ode.name(), str(library))
        arguments = (np.ones((1, calls)), states, np.zeros((0, calls)), parameters)
        compiled(*arguments)
        best = np.inf
        for _ in range(5):
            cpu = time.process_time()
            compiled(*arguments)
            best = min(best, time.process_time() - cpu)
    return 1e6 * best / calls


COST_UNITS = (
    ("kane", Modes(inplane=6, axial=4)),
    ("exact", Modes(inplane=6, axial=3)),
    ("exact", Modes(inplane=8, axial=3)),
    ("hanagud_sarkar", Modes(inplane=6, axial=3)),
    ("nonlinear", Modes(inplane=6, axial=3)),
)
TOLERANCES = (1e-5, 1e-6, 1e-7, 1e-8, 1e-9)


def cost_rows() -> list[str]:
    """Cold build (one core: CPU time of this process and the compiler) and the cheapest
    solver setting of each unit whose solver error (against the unit at 1e-11) on Wu &
    Haug's beam at 10 rad/s is at most 1e-6 m, with its CPU time for 30 s."""
    import resource
    import tempfile

    def children() -> float:
        usage = resource.getrusage(resource.RUSAGE_CHILDREN)
        return usage.ru_utime + usage.ru_stime

    lines = [
        "| unit | states | cold build CPU (s) | one right-hand side (µs) "
        "| settings at solver error ≤ 1e-6 m | solver error (m) | 30 s run CPU (s) |",
        "|---|---:|---:|---:|---|---:|---:|",
    ]
    start = {**beam_parameters("wu_haug1988"), "spinup.Omega_s": 10.0}
    for key, modes in COST_UNITS:
        model = build_model(
            key, "kane1987", HubMotion(Omega_s=4.0), modes, outputs=["tip.u", "tip.v"],
            fixed={"hub.R": 0.0, "hub.J": 0.0},
        )  # fmt: skip
        with tempfile.TemporaryDirectory() as cold:
            cpu, compiler = time.process_time(), children()
            path = build_fmu(model, cache_dir=cold)
            build = time.process_time() - cpu + children() - compiler
            method = RADAU5 if model.summary.axial_field == "dynamic" else DOPRI5
            with UnitRunner(str(path)) as runner:
                tight = runner.simulate(
                    stop_time=30.0, output_interval=0.01,
                    start_values={**start, "solver.method": method, "solver.rtol": 1e-11,
                                  "solver.atol": 1e-11},
                )["tip.v"]  # fmt: skip
                chosen = None
                for tolerance in TOLERANCES:
                    settings = {"solver.method": method, "solver.rtol": tolerance,
                                "solver.atol": tolerance}  # fmt: skip
                    cpu = time.process_time()
                    result = runner.simulate(
                        stop_time=30.0, output_interval=0.01, start_values={**start, **settings}
                    )
                    cpu = time.process_time() - cpu
                    error = float(np.max(np.abs(np.asarray(result["tip.v"]) - tight)))
                    if error <= 1e-6:
                        chosen = (tolerance, error, cpu)
                        break
        label = f"`{key}` {modes.inplane} + {modes.axial}"
        settings_text = (
            f"{'Radau' if method == RADAU5 else 'DOPRI5'}, rtol = atol = {chosen[0]:g}"
            if chosen
            else "none of the tried"
        )
        error_text = f"{chosen[1]:.1e}" if chosen else "—"
        cpu_text = f"{chosen[2]:.2f}" if chosen else "—"
        rhs = rhs_microseconds(model)
        lines.append(f"| {label} | {len(model.states)} | {build:.1f} | {rhs:.1f} | "
                     f"{settings_text} | {error_text} | {cpu_text} |")  # fmt: skip
    return lines


RADAU_UNITS = (
    ("kane", Modes(inplane=6, axial=4)),
    ("hanagud_sarkar", Modes(inplane=6, axial=3)),
    ("nonlinear", Modes(inplane=6, axial=3)),
    ("exact", Modes(inplane=6, axial=3)),
)


def radau_cost_rows(repeats: int = 3) -> list[str]:
    """The run cost of :func:`cost_rows` with Radau IIA for every unit:
    the cheapest tolerance at solver error ≤ 1e-6 m on Wu & Haug's beam at 10 rad/s, least
    CPU of ``repeats`` runs of 30 s."""
    lines = [
        "| unit | settings at solver error ≤ 1e-6 m | solver error (m) | 30 s run CPU (s) |",
        "|---|---|---:|---:|",
    ]
    start = {**beam_parameters("wu_haug1988"), "spinup.Omega_s": 10.0}
    for key, modes in RADAU_UNITS:
        model = build_model(
            key, "kane1987", HubMotion(Omega_s=4.0), modes, outputs=["tip.u", "tip.v"],
            fixed={"hub.R": 0.0, "hub.J": 0.0},
        )  # fmt: skip
        with UnitRunner(str(build_fmu(model))) as runner:

            def run(tolerance: float) -> np.ndarray:
                settings = {"solver.method": RADAU5, "solver.rtol": tolerance,
                            "solver.atol": tolerance}  # fmt: skip
                return runner.simulate(
                    stop_time=30.0, output_interval=0.01, start_values={**start, **settings}
                )["tip.v"]

            tight = run(1e-11)
            for tolerance in (1e-4, 1e-5, 1e-6, 1e-7, 1e-8):
                cpu = []
                for _ in range(repeats):
                    began = time.process_time()
                    result = run(tolerance)
                    cpu.append(time.process_time() - began)
                error = float(np.max(np.abs(np.asarray(result) - tight)))
                if error <= 1e-6:
                    lines.append(f"| `{key}` {modes.inplane} + {modes.axial} | Radau, "
                                 f"{tolerance:g} | {error:.1e} | {min(cpu):.3f} |")  # fmt: skip
                    break
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="n = 2, 4, 6 only")
    parser.add_argument("--formulations", nargs="+", default=list(DEFAULT_KEYS))
    parser.add_argument("--modes", nargs="+", type=int, default=None)
    parser.add_argument("--cache", default=None, help="unit cache (default $FMUBEAM_CACHE)")
    parser.add_argument("--csv", type=Path, default=RESULTS_DIR / "accuracy.csv")
    parser.add_argument("--docs", type=Path, default=DOCS_DIR)
    parser.add_argument(
        "--no-extras", action="store_true", help="only the error grid (extras kept from before)"
    )
    parser.add_argument("--only-extras", action="store_true", help="no new error grid runs")
    parser.add_argument(
        "--no-variants",
        action="store_true",
        help="only the default discretisation (no locked modal DF-1, no condensed exact)",
    )
    args = parser.parse_args()
    modes = tuple(args.modes) if args.modes else (QUICK_MODES if args.quick else MODES)
    started = time.perf_counter()
    rows: list[Row] = []
    if args.csv.exists():  # resume: keep what was measured
        with args.csv.open() as handle:
            for record in csv_rows(handle):
                rows.append(Row(**{k: _parse(k, v) for k, v in record.items()}))
    done = {(r.formulation, r.variant, r.inplane, r.axial) for r in rows}
    grid = [] if args.only_extras else variants(args.formulations, modes, not args.no_variants)
    for key, variant, grid_modes in grid:
        if (key, variant, grid_modes.inplane, grid_modes.axial) in done:
            continue
        print(f"{key} ({variant}) n = {grid_modes.inplane}", flush=True)
        rows += measure(key, variant, grid_modes, args.cache)
        _write_csv(rows, args.csv)
    args.docs.mkdir(parents=True, exist_ok=True)
    figure(rows, args.docs / "accuracy.png")
    extras_path = args.csv.with_name("accuracy_extras.json")
    extras: dict[str, list[str]] = {}
    if extras_path.exists():
        extras = json.loads(extras_path.read_text())
    if not args.no_extras:  # all measured anew, so no section of an older run is left
        extras = {
            "The exact unit of the Wu & Haug scene": scene_unit_rows(args.cache),
            "Free hub: conservation of H and T + U": free_hub_rows(),
            "Build and run cost": cost_rows(),
            "Run cost with Radau for every unit": radau_cost_rows(),
        }
        extras_path.write_text(json.dumps(extras, indent=1))
    text = report(rows, modes, time.perf_counter() - started, extras)
    accuracy = args.docs / "accuracy.md"
    kept = (
        kept_section(accuracy.read_text(encoding="utf-8"), RESPONSE_3D) if accuracy.exists() else ""
    )
    accuracy.write_text(text + "\n" + kept, encoding="utf-8")  # the 3D table's section stays
    write_floors(rows, args.docs / "validation.md")
    print(json.dumps({"rows": len(rows)}))


def _parse(key: str, value: str):
    kind = Row.__annotations__[key]
    return {"int": int, "float": float}.get(kind, str)(value)


def _write_csv(rows: list[Row], path: Path) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, fieldnames=list(Row.__annotations__))
        writer.writeheader()
        for row in rows:
            writer.writerow(asdict(row))


if __name__ == "__main__":
    main()
