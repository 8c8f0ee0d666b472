"""``fmubeam optimize SCENE``: design an optimal spin-up torque and replay it on the unit.

    fmubeam optimize kane_free_hub --hub-inertia 400 --T 15 --omega-s 4 --torque-max 500 -o out

SCENE is a scene file (or the name of a shipped scene) giving the beam, the hub (J, R,
Ω_s, T_s) and the modes; the options override them. The design is made on a model the
default mesh resolves (at most 3 in-plane modes and 1 axial mode unless --modes and
--axial-modes say otherwise, collocation of degree 5 on 120 intervals) and replayed on its
unit and, if the scene has more modes, on the scene's unit. Each replay is checked: the
residual energy the unit leaves against the predicted one, the largest differences of
tip.v and hub.omega from the prediction, and the optimum against Kane's profile; the
command exits with status 1 and a warning when the unit does not confirm the design.
Writes to DIR the optimal torque (``torque.csv``), the summary (``summary.json``, with the
checks) and the comparison figures (``comparison*.png``), and prints a summary table.
"""

from __future__ import annotations

import argparse
import json

from fmubeam.cli.registry import (
    EXIT_FAILURE,
    EXIT_OK,
    EXIT_USAGE,
    Progress,
    command,
    default_output,
    figure_format_argument,
    output_folder,
    positive_integer,
    positive_number,
    quiet,
)
from fmubeam.cli.registry import error as report_error

DESIGN_MODES = 3  # in-plane modes a design has by default: what 120 intervals resolve


def arguments(parser: argparse.ArgumentParser) -> None:
    """The arguments of ``optimize`` (cheap: nothing numerical is imported here)."""
    parser.add_argument("scene", help="scene file, or the name of a shipped scene")
    figure_format_argument(parser)
    seconds, rate, torque = positive_number("T"), positive_number("the rate"), positive_number
    parser.add_argument("--T", type=seconds, help="spin-up time, s (default: the scene's T_s)")
    parser.add_argument("--omega-s", type=rate, help="final spin rate, rad/s (scene's Omega_s)")
    parser.add_argument("--torque-max", type=torque("the torque bound"), help="torque bound, "
                        "N.m (default: 1.5x the peak torque of Kane's profile for a rigid "
                        "system)")  # fmt: skip
    parser.add_argument("--torque-rate-max", type=torque("the torque-rate bound"),
                        help="torque-rate bound, N.m/s (default: none)")  # fmt: skip
    parser.add_argument("--formulation", default="kane", help="formulation key (default kane)")
    parser.add_argument("--hub-inertia", type=positive_number("the hub inertia"),
                        help="hub inertia J, kg.m2 (default: the scene's J)")  # fmt: skip
    parser.add_argument("--modes", type=positive_integer("modes"),
                        help=f"in-plane modes of the design (default: the scene's, at most "
                        f"{DESIGN_MODES})")  # fmt: skip
    parser.add_argument("--axial-modes", type=positive_integer("axial modes"),
                        help="axial modes of the design (default: 1)")  # fmt: skip
    parser.add_argument("--intervals", type=positive_integer("intervals"), default=120,
                        help="mesh intervals (default 120)")  # fmt: skip
    parser.add_argument("--degree", type=positive_integer("the degree"), default=5,
                        help="collocation degree (default 5: degree 3 on 120 intervals "
                        "misses the phase of a light hub's first mode, docs/optimal-"
                        "control.md)")  # fmt: skip
    parser.add_argument("--scheme", choices=("radau", "legendre"), default="radau",
                        help="collocation points (default radau)")  # fmt: skip
    parser.add_argument("--method", choices=("collocation", "shooting"), default="collocation",
                        help="transcription: direct collocation or multiple shooting "
                        "(default collocation)")  # fmt: skip
    parser.add_argument("--effort-weight", type=float, default=1e-2,
                        help="weight of the control effort in the objective (1e-2)")  # fmt: skip
    parser.add_argument("--residual", choices=("effective", "elastic"), default="effective",
                        help="stiffness of the residual vibration energy")  # fmt: skip
    parser.add_argument("--minimum-time", action="store_true",
                        help="minimise T (<= --T) under --residual-bound")  # fmt: skip
    parser.add_argument("--residual-bound", type=positive_number("the residual bound"),
                        help="residual energy bound, J (with --minimum-time)")  # fmt: skip
    parser.add_argument("--replay-on", help="also replay on this formulation's unit")
    parser.add_argument("--no-replay", action="store_true", help="skip the unit replay")
    parser.add_argument("-o", "--output", default=str(default_output("optimize")),
                        help="output directory (default: out/optimize)")  # fmt: skip
    parser.add_argument("--ipopt-print-level", type=int, default=5, metavar="LEVEL",
                        help="IPOPT output: 5 iterations and summary, 0 none")  # fmt: skip


def problem_from_arguments(args: argparse.Namespace):
    """The spin-up problem of the design (the scene's beam and hub, the options applied)
    and the same problem with the scene's own modes (what the unit of the scene has)."""
    from dataclasses import replace

    from fmubeam.studies.optimal import OptimalControlError, SpinupProblem
    from fmubeam.studies.scenes import load_scene

    scene = load_scene(args.scene)
    hub_inertia = args.hub_inertia if args.hub_inertia is not None else scene.hub.J
    if not hub_inertia > 0:
        raise OptimalControlError(
            f"scene {scene.name} has no hub inertia (hub.J = {scene.hub.J}); give --hub-inertia"
        )
    problem = SpinupProblem(
        formulation=args.formulation,
        beam=scene.beam,
        hub_inertia=hub_inertia,
        hub_radius=scene.hub.R,
        inplane_modes=args.modes or min(scene.modes.inplane, DESIGN_MODES),
        axial_modes=args.axial_modes or 1,
        Omega_s=args.omega_s if args.omega_s is not None else scene.hub.Omega_s,
        T=args.T if args.T is not None else scene.hub.T_s,
        torque_max=1.0,  # set below
        torque_rate_max=args.torque_rate_max,
        effort_weight=args.effort_weight,
        residual=args.residual,
        minimum_time=args.minimum_time,
        residual_bound=args.residual_bound,
    )
    kane_peak = 2 * problem.rigid_inertia * problem.Omega_s / problem.T
    torque_max = args.torque_max if args.torque_max is not None else 1.5 * kane_peak
    problem = replace(problem, torque_max=torque_max)
    scene_modes = replace(
        problem, inplane_modes=scene.modes.inplane, axial_modes=max(scene.modes.axial, 1)
    )
    return problem, scene_modes


def summary_rows(comparison) -> list[tuple[str, str, str, str, str, str]]:
    rows = [("profile", "residual E (J)", "residual |tip.v − tip_eq| (m)", "peak |tip.v| (m)",
             "peak |torque| (N.m)", "mean rate after T")]  # fmt: skip
    for run in comparison.replays:
        rows.append(
            (
                run.name,
                f"{run.residual_energy:.3g}",
                f"{run.residual_deviation:.3g}",
                f"{run.peak_deflection:.3g}",
                f"{run.peak_torque:.1f}",
                f"{run.final_rate:.4f}",
            )
        )
    return rows


def print_table(rows) -> None:
    widths = [max(len(row[i]) for row in rows) for i in range(len(rows[0]))]
    for index, row in enumerate(rows):
        print("  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)))
        if index == 0:
            print("  ".join("-" * width for width in widths))


@command(
    "optimize", "optimal spin-up torque of a free hub (IPOPT), replayed on the unit", arguments
)
def run(args: argparse.Namespace) -> int:
    """Run ``fmubeam optimize``; returns the exit status (2 for an infeasible request)."""
    from dataclasses import asdict, replace

    from fmubeam.model import formulations
    from fmubeam.studies.optimal import (
        OptimalControlError,
        Transcription,
        check_replay,
        compare_profiles,
        plot_comparison,
        solve_spinup,
    )
    from fmubeam.studies.scenes import SceneError

    try:
        if args.residual_bound is not None and not args.minimum_time:
            raise ValueError(
                "--residual-bound bounds the residual energy of a minimum-time spin-up: give "
                "--minimum-time, or drop --residual-bound"
            )
        if args.replay_on and args.no_replay:
            raise ValueError("--replay-on asks for a replay that --no-replay skips: not both")
        problem, scene_problem = problem_from_arguments(args)
        transcription = Transcription(
            method=args.method,
            intervals=args.intervals,
            degree=args.degree,
            scheme=args.scheme,
            print_level=0 if quiet(args) else args.ipopt_print_level,
        )
        if args.replay_on:
            formulations.get(args.replay_on)  # a ValueError naming the keys
        output = output_folder(args.output)
        iterations = Progress(
            transcription.max_iter, enabled=not quiet(args), what="optimize", unit="iteration"
        )
        try:
            result = solve_spinup(problem, transcription, progress=iterations)
        finally:
            iterations.done()
    except (OptimalControlError, SceneError, ValueError) as error:
        report_error("optimize", error)
        return EXIT_USAGE
    output.mkdir(parents=True, exist_ok=True)
    result.write_csv(output / "torque.csv")
    summary = {
        "formulation": problem.formulation,
        "modes": {"inplane": problem.inplane_modes, "axial": problem.axial_modes},
        "Omega_s": problem.Omega_s,
        "T": result.T,
        "torque_max": problem.torque_max,
        "predicted_residual_energy": result.residual_energy,
        "kane_residual_energy": result.kane_residual_energy,
        "peak_torque": result.peak_torque,
        "effort": result.effort,
        "transcription": {"method": transcription.method, "intervals": transcription.intervals,
                          "degree": transcription.degree, "scheme": transcription.scheme},
        "ipopt": result.stats,
    }  # fmt: skip
    print(
        f"\n{problem.formulation} ({problem.inplane_modes} in-plane, {problem.axial_modes} "
        f"axial modes): Ω_s = {problem.Omega_s:g} rad/s, T = {result.T:.4g} s, "
        f"|τ| ≤ {problem.torque_max:.1f} N·m, IPOPT {result.stats['return_status']} in "
        f"{result.stats['iterations']} iterations, {result.stats['seconds']:.2f} s; "
        f"predicted residual energy {result.residual_energy:.3g} J"
    )
    if args.no_replay:
        (output / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
        print("\nnot replayed (--no-replay): nothing confirms the prediction")
        print(f"written: {output}/torque.csv, summary.json")
        return EXIT_OK
    checked = [(None, "")]  # the design's own unit, then the scene's if its modes differ
    if scene_problem != problem:
        checked.append((scene_problem, "-scene"))
    informative = []
    if args.replay_on and args.replay_on != problem.formulation:
        other = replace(scene_problem, formulation=args.replay_on)
        informative.append((other, f"-on-{args.replay_on}"))
    summary["replays"] = {}
    failures = []
    for evaluation, suffix in checked + informative:
        comparison = compare_profiles(result, on=evaluation)
        plot_comparison(comparison, output / f"comparison{suffix}.{args.format}")
        modes = evaluation or problem
        label = (f"{comparison.formulation} unit ({modes.inplane_modes} in-plane, "
                 f"{modes.axial_modes} axial modes)")  # fmt: skip
        print(f"\nreplayed on the {label} (after T: τ = 0):")
        print_table(summary_rows(comparison))
        check = check_replay(comparison)
        print("\n".join(check.lines(label)))
        if (evaluation, suffix) in checked and not check.ok:
            failures += [f"{label}: {reason}" for reason in check.problems]
        summary["replays"][label] = {
            "checked": (evaluation, suffix) in checked,
            "check": {**asdict(check), "problems": check.problems},
            "prediction_error": comparison.prediction_error,
            "profiles": {
                run.name: {
                    "residual_energy": run.residual_energy,
                    "residual_deviation": run.residual_deviation,
                    "peak_deflection": run.peak_deflection,
                    "peak_torque": run.peak_torque,
                }
                for run in comparison.replays
            },
        }
    (output / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(f"\nwritten: {output}/torque.csv, summary.json, comparison*.{args.format}")
    if failures:
        report_error(
            "optimize",
            "WARNING: the unit does not confirm the design (refine the mesh, --intervals or "
            "--degree, or design on fewer modes, --modes):\n  " + "\n  ".join(failures),
        )
        return EXIT_FAILURE
    return EXIT_OK
