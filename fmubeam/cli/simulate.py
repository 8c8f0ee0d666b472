"""``fmubeam simulate SCENE``: build and run a scene's units, a CSV per unit and a plot."""

from __future__ import annotations

import argparse

from fmubeam.cli.registry import (
    EXIT_OK,
    Progress,
    command,
    default_output,
    figure_format_argument,
    formulations_argument,
    load,
    output_folder,
    quiet,
    scene_argument,
    stop_time_argument,
)


def arguments(parser: argparse.ArgumentParser) -> None:
    scene_argument(parser)
    parser.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        help="folder for the CSV files and the plot (default: out/<scene name>)",
    )
    formulations_argument(parser)
    stop_time_argument(parser)
    figure_format_argument(parser)
    parser.add_argument(
        "--all-outputs",
        action="store_true",
        help="write every variable the run recorded (the states too), not only the scene's outputs",
    )


@command("simulate", "build and simulate a scene: a CSV per unit and a plot", arguments)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.scenes import (
        build_scene_units,
        plot_scene,
        simulate_scene,
        write_result_csv,
    )

    scene = load(args)
    output = output_folder(args.output or default_output(scene.name))
    progress = Progress(2 * len(scene.formulations), enabled=not quiet(args))
    units = build_scene_units(scene, progress=progress)
    simulate_scene(scene, units, stop_time=args.stop_time, progress=progress)
    progress.done()
    output.mkdir(parents=True, exist_ok=True)
    for unit in units.values():
        path = output / f"{unit.model.name}.csv"
        write_result_csv(unit.result, path, unit.model, all_outputs=args.all_outputs)
        print(f"{path}  (run {unit.run_seconds:.2f} s)")
    print(plot_scene(scene, units, output / f"{scene.name}.{args.format}"))
    return EXIT_OK
