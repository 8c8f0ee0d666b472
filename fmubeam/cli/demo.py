"""``fmubeam demo``: the main job, Kane's spin-up with every formulation."""

from __future__ import annotations

import argparse

from fmubeam.cli.registry import (
    EXIT_OK,
    Progress,
    command,
    default_output,
    figure_format_argument,
    output_folder,
    quiet,
    stop_time_argument,
)


def arguments(parser: argparse.ArgumentParser) -> None:
    figure_format_argument(parser)
    parser.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default=str(default_output("demo")),
        help="output folder (default: out/demo)",
    )
    parser.add_argument(
        "--formulations", nargs="+", metavar="KEY", help="only these formulations (default: all)"
    )
    stop_time_argument(parser)
    parser.add_argument(
        "--scene",
        default=None,
        help="a spin-up scene to run instead of the shipped kane_spinup",
    )


@command(
    "demo",
    "the main job: Kane's spin-up with every formulation, figure, CSV and report",
    arguments,
)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.demo import DEFAULT_SCENE, run_demo
    from fmubeam.studies.scenes import load_scene

    scene_path = args.scene or DEFAULT_SCENE
    count = len(args.formulations or load_scene(scene_path).formulations)
    output = output_folder(args.output)
    progress = Progress(2 * count + 1, enabled=not quiet(args))
    result = run_demo(
        output,
        formulation_keys=args.formulations,
        stop_time=args.stop_time,
        scene_path=scene_path,
        progress=progress,
        figure_format=args.format,
    )
    progress.done()
    for s in result.summaries:
        verdict = "diverges" if s.diverged else f"peak {s.peak:+.4f} m at {s.peak_time:5.2f} s"
        print(f"  {s.formulation:16} {verdict}")
    print(f"wrote {result.figure}, {result.csv}, {result.report} in {result.seconds:.1f} s")
    return EXIT_OK
