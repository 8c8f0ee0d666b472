"""The micrometre tier: the unit ``--error-budget 1e-6`` picks against Exudyn ANCF.

Wu & Haug's beam spun up to Ω_s = 4 rad/s in 15 s, 30 s (the shipped scene
``wu_haug_spinup``, reference case ``wu_haug_4``). The error of a run is the largest
|tip.v − reference| at its own output times against the converged reference shipped with
the package (estimated error 3e-10 m). In one run, side by side:

- the pick: :func:`fmubeam.studies.recommend.within_budget` of the scene with 1e-6 m, as
  ``fmubeam build wu_haug_spinup --formulations exact --error-budget 1e-6`` makes it
  (only ``exact``: every other formulation's model error is 7.8e-4 m or more on this
  beam, ``benchmarks/README.md``; its measurements are cached in the unit cache), with
  outputs tip.u and tip.v, what the Exudyn peer records (the scene's hub.torque needs the
  accelerations: a dynamics evaluation at every communication point);
- that unit through FMPy: ``fmpy.simulate_fmu`` on an extracted instance it reuses (an
  importer's loop, as ``benchmarks/peers.py``), at a communication step of 0.01 s (every
  sample of the reference) and of 0.1 s, and ``simulate_fmu(path)`` from the .fmu file
  (extraction and instantiation included);
- where the unit's time goes: the same settings in the C loop of ``benchmarks/common.py``
  at both steps (the rest is FMPy's per-step cost), and the solver's totals from the
  unit's log (steps, right-hand sides, Jacobians, factorisations);
- Exudyn ANCF (``benchmarks/peer_codes/exudyn_ancf.py``, its defaults): a ladder of
  elements and steps in order of cost; the cheapest setting within the target whose step
  halved stays within it too (an error under the target by a cancellation of the space
  and time errors, which a finer step undoes, is not counted).

CPU times (``time.process_time``; thread time of the C loop) are the least of
``--repeats`` runs, Exudyn's of two runs under 3 s, else one.

    python -m benchmarks micrometre                # about 5 minutes on 2 cores
    python -m benchmarks micrometre --no-exudyn    # the unit's side only
"""

from __future__ import annotations

import argparse
import math
import os
import time
from dataclasses import replace
from pathlib import Path

import fmpy
import numpy as np

from benchmarks.common import CUnit
from benchmarks.outputs import RESULTS_DIR
from fmubeam.fmu import build_fmu
from fmubeam.studies.recommend import within_budget
from fmubeam.studies.reference import load_converged
from fmubeam.studies.scenes import load_scene

SCENE, CASE, BUDGET, STOP = "wu_haug_spinup", "wu_haug_4", 1e-6, 30.0
STEPS = (0.01, 0.1)  # communication steps of the unit (s), multiples of the reference's
OUTPUTS = ("tip.u", "tip.v")
GOAL = 1000.0  # Exudyn's CPU time over the unit's through FMPy
# Exudyn (elements, step in s) in order of cost; each point within the target is checked
# at half its step. 16 elements only once: their space error alone is 1.3e-6 m (measured
# at 0.3125 ms), so a 16-element point under 1e-6 m is a cancellation.
EXUDYN_LADDER = ((16, 6.25e-4), (20, 6.25e-4), (20, 5e-4), (24, 5e-4), (20, 4e-4), (24, 4e-4),
                 (32, 3.125e-4))  # fmt: skip


def error_at_outputs(t: np.ndarray, tip_v: np.ndarray) -> float:
    """Largest |tip.v − reference| at the run's output times (a subset of the reference's)."""
    reference = load_converged(CASE)
    index = np.rint(t / (reference.t[1] - reference.t[0])).astype(int)
    if not np.allclose(reference.t[index], t, atol=1e-9):
        raise ValueError("the run's outputs are not on the reference's 0.01 s grid")
    return float(np.max(np.abs(tip_v - reference.tip_v[index])))


def fmpy_reused(path: str, start: dict, step: float, repeats: int) -> tuple[float, float]:
    """(CPU seconds, error) of FMPy's Co-Simulation loop on an instance extracted once."""
    directory = fmpy.extract(path)
    description = fmpy.read_model_description(directory)
    instance = fmpy.instantiate_fmu(directory, description, fmi_type="CoSimulation")
    best, result = math.inf, None
    try:
        for _ in range(repeats):
            started = time.process_time()
            result = fmpy.simulate_fmu(directory, validate=False, stop_time=STOP,
                                       output_interval=step, start_values=start,
                                       output=["tip.v"], model_description=description,
                                       fmu_instance=instance)  # fmt: skip
            best = min(best, time.process_time() - started)
            instance.reset()
    finally:
        instance.freeInstance()
    return best, error_at_outputs(result["time"], result["tip.v"])


def fmpy_cold(path: str, start: dict, repeats: int) -> float:
    """CPU seconds of ``simulate_fmu`` from the file: extraction and instantiation too."""
    best = math.inf
    for _ in range(repeats):
        started = time.process_time()
        fmpy.simulate_fmu(path, stop_time=STOP, output_interval=STEPS[-1], start_values=start,
                          output=["tip.v"])  # fmt: skip
        best = min(best, time.process_time() - started)
    return best


def solver_totals(path: str, start: dict) -> str:
    """The unit's own count of its solver's work over the run (its log at fmi2Terminate)."""
    lines: list[str] = []

    def logger(environment, name, status, category, message) -> None:  # FMPy's callback
        text = message.decode(errors="replace")
        if "solver totals" in text:
            lines.append(text.split("since the start: ")[-1])

    fmpy.simulate_fmu(path, stop_time=STOP, output_interval=STEPS[-1], start_values=start,
                      output=["tip.v"], debug_logging=True, logger=logger)  # fmt: skip
    return lines[-1] if lines else "not logged"


def exudyn_cheapest(target: float) -> tuple[list[dict], dict | None]:
    """Every Exudyn point run, and the cheapest within ``target`` that a halved step keeps
    within it."""
    from benchmarks.peer_codes.exudyn_ancf import measure, reference_tip, tip_errors

    reference = reference_tip(CASE)
    rows: list[dict] = []

    def run(elements: int, step: float) -> dict:
        result = measure(CASE, elements, step, repeats=2)
        row = {"elements": elements, "step": step, "cpu_s": result.cpu_seconds,
               "error": tip_errors(result, reference)["tip_v"]}  # fmt: skip
        rows.append(row)
        print(f"Exudyn {elements} elements, step {step * 1e3:g} ms: {row['error']:.2e} m, "
              f"{row['cpu_s']:.2f} s", flush=True)  # fmt: skip
        return row

    for elements, step in EXUDYN_LADDER:
        point = run(elements, step)
        if point["error"] <= target and run(elements, step / 2)["error"] <= target:
            return rows, point
    return rows, None


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="runs of the unit (least kept)")
    parser.add_argument("--no-exudyn", action="store_true", help="leave the Exudyn peer out")
    args = parser.parse_args()

    # the tip, as Exudyn records it: the scene's hub.torque would cost a dynamics
    # evaluation at every communication point
    asked = replace(load_scene(SCENE).only(["exact"]), outputs=OUTPUTS)
    scene, choice = within_budget(asked, BUDGET, progress=print)
    key = scene.formulations[0]
    path = str(build_fmu(scene.model(key), solver=scene.solver))
    start = scene.solver.values()  # the pick's solver settings, as the unit's start values
    modes = f"{scene.modes.inplane} + {scene.modes.axial}"
    solver = ", ".join(f"{k.removeprefix('solver.')} {v:g}" for k, v in choice["solver"].items())
    measured = choice["measured_error"]
    print(f"pick for {BUDGET:g} m: {key} {modes} ({solver}), measured {measured:.2e} m")

    unit = CUnit.load(Path(path))
    rows = []
    for step in STEPS:
        fmpy_s, error = fmpy_reused(path, start, step, args.repeats)
        c_run = unit.run(start, STOP, step, outputs=["tip.v"], repeats=args.repeats)
        rows.append({"step": step, "fmpy_s": fmpy_s, "c_s": c_run.cpu_seconds, "error": error})
        print(rows[-1], flush=True)
    cold = fmpy_cold(path, start, args.repeats)
    totals = solver_totals(path, start)
    best = min(rows, key=lambda r: r["fmpy_s"])

    peer_rows, peer = ([], None) if args.no_exudyn else exudyn_cheapest(BUDGET)
    load = ", ".join(f"{v:.1f}" for v in os.getloadavg())
    date = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    lines = [
        "# The micrometre tier: Wu & Haug's spin-up at 4 rad/s against Exudyn ANCF",
        "",
        f"Written by `benchmarks/micrometre.py` on {date}"
        f" (2-core machine shared with other work, load average {load} at the end): 30 s, "
        f"error = largest |tip.v − reference| at the outputs, reference `{CASE}` (converged, "
        "shipped).",
        "",
        f"Pick of `--error-budget {BUDGET:g}` for `{SCENE}` (formulation exact): `{key}` "
        f"{modes}, {solver}; its measured error {measured:.2e} m "
        f"(picks keep measured errors ≤ half the budget). Solver totals over the run: {totals}.",
        "",
        "| runner | communication step (s) | error (m) | CPU (ms) |",
        "|---|---:|---:|---:|",
    ]
    for r in rows:
        lines.append(f"| unit through FMPy (reused instance) | {r['step']:g} | {r['error']:.2e} | "
                     f"{r['fmpy_s'] * 1e3:.2f} |")  # fmt: skip
        lines.append(f"| unit in the C loop | {r['step']:g} | {r['error']:.2e} | "
                     f"{r['c_s'] * 1e3:.2f} |")  # fmt: skip
    lines.append(f"| unit through `simulate_fmu(path)` (extraction, instantiation) | "
                 f"{STEPS[-1]:g} | {best['error']:.2e} | {cold * 1e3:.2f} |")  # fmt: skip
    for r in peer_rows:
        lines.append(f"| Exudyn ANCF, {r['elements']} elements, step {r['step'] * 1e3:g} ms | "
                     f"— | {r['error']:.2e} | {r['cpu_s'] * 1e3:.0f} |")  # fmt: skip
    lines.append("")
    if peer is None:
        lines.append("Exudyn: no setting of the ladder within the target (or not run).")
    else:
        ratio = peer["cpu_s"] / best["fmpy_s"]
        verdict = "met" if ratio >= GOAL and best["error"] <= peer["error"] else "not met"
        lines.append(
            f"Cheapest Exudyn setting within {BUDGET:g} m (its halved step too): "
            f"{peer['elements']} elements, {peer['step'] * 1e3:g} ms, {peer['error']:.2e} m in "
            f"{peer['cpu_s']:.2f} s. The unit through FMPy at {best['step']:g} s: "
            f"{best['error']:.2e} m in {best['fmpy_s'] * 1e3:.2f} ms: **{ratio:.0f}×** "
            f"(goal ≥ {GOAL:g}× at the same or smaller error: {verdict})."
        )
    text = "\n".join(lines) + "\n"
    (RESULTS_DIR / "micrometre.md").write_text(text)
    print(text)


if __name__ == "__main__":
    main()
