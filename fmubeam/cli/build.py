"""``fmubeam build SCENE``: the FMI 2.0 (or 3.0) units of a scene, into a folder."""

from __future__ import annotations

import argparse

from fmubeam.cli.registry import (
    EXIT_OK,
    EXIT_USAGE,
    UNITS_ROOT,
    Progress,
    UsageError,
    command,
    error,
    formulations_argument,
    load,
    output_folder,
    positive_number,
    quiet,
    scene_argument,
    table,
)


def arguments(parser: argparse.ArgumentParser) -> None:
    scene_argument(parser)
    parser.add_argument(
        "-o", "--output", metavar="DIR", help="folder for the units (default: fmus/<scene name>)"
    )
    formulations_argument(parser)
    parser.add_argument(
        "--error-budget",
        type=positive_number("the error budget"),
        metavar="METRES",
        help="build only the cheapest formulation, modes and solver measured to keep the "
        "in-plane tip-deflection error within this budget on the scene's own beam and "
        "motion (measured on demand against the converged reference and cached; refused "
        "for a beam or motion without one)",
    )
    parser.add_argument(
        "--fmi-version",
        type=int,
        choices=(2, 3),
        default=2,
        help="FMI version of the units: 2 (FMI 2.0, the default) or 3 (FMI 3.0: array "
        "variables, sources/buildDescription.xml)",
    )
    parser.add_argument(
        "--model-exchange",
        action="store_true",
        help="build the units for an importer's solver (Model Exchange, e.g. CVode with "
        "default settings): the axial field quasi-static instead of stiff states, named "
        "<scene>_me_<formulation>; without it the axial field is states, as the unit's own "
        "implicit solver in Co-Simulation integrates fastest",
    )
    parser.add_argument(
        "--case",
        default=None,
        help="with --error-budget: a shipped measurement table to use (it must be of the "
        "scene's beam and motion; default: the scene's own)",
    )


def budget_table(choice: dict) -> str:
    """The choice of ``--error-budget`` as a table: one row per quantity, units named."""
    from fmubeam.fmu.solver import SolverMethod

    modes = choice["modes"]
    solver = dict(choice["solver"])
    method = SolverMethod(int(solver.pop("solver.method")))
    settings = ", ".join(f"{name.removeprefix('solver.')} {value:g}"
                         for name, value in solver.items())  # fmt: skip
    rows = [
        ("formulation", choice["formulation"]),
        ("modes", f"{modes['inplane']} in-plane, {modes['outofplane']} out-of-plane, "
                  f"{modes['axial']} axial"),
        ("solver", f"{method.label}" + (f" ({settings})" if settings else "")),
        ("measured error [m]", f"{choice['measured_error']:.2g}"),
    ]  # fmt: skip
    return table(rows, ("quantity", "chosen"))


@command("build", "build the FMI 2.0 (or 3.0) units of a scene", arguments)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.recommend import within_budget
    from fmubeam.studies.scenes import build_scene_units

    if args.case is not None and args.error_budget is None:
        raise UsageError(
            f"--case {args.case} chooses the measurements of --error-budget: give "
            "--error-budget METRES, or drop --case"
        )
    scene = load(args)
    output = output_folder(args.output or UNITS_ROOT / scene.name)
    if args.error_budget is not None:
        measuring = Progress(None, enabled=not quiet(args))
        try:
            scene, choice = within_budget(scene, args.error_budget, args.case, progress=measuring)
        except ValueError as problem:
            error("build", problem)
            return EXIT_USAGE
        measuring.done()
        how = "measured on demand, cached" if choice.get("measured_on_demand") else "shipped table"
        print(f"error budget {args.error_budget:g} m on {choice['case']} ({how}, "
              f"{choice['stop_time']:g} s):")  # fmt: skip
        print(budget_table(choice))
    if args.model_exchange:
        scene = scene.model_exchange_form()
    progress = Progress(len(scene.formulations), enabled=not quiet(args), what="build", unit="unit")
    units = build_scene_units(scene, output, progress=progress, fmi_version=args.fmi_version)
    progress.done()
    for unit in units.values():
        print(f"{unit.path}  ({unit.build_seconds:.1f} s)")
    return EXIT_OK
