"""``fmubeam validate-formulations``: every formulation as a unit against the geometrically
exact reference, written as validation.md with its figures."""

from __future__ import annotations

import argparse
from dataclasses import replace

from fmubeam.cli.registry import (
    EXIT_OK,
    Progress,
    command,
    default_output,
    figure_format_argument,
    output_folder,
    positive_integer,
    quiet,
    runs_failed,
)


def arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "-o",
        "--output",
        metavar="DIR",
        default=str(default_output("validation")),
        help="folder for validation.md and its figures in validation/ (default: "
        "out/validation; the report shipped in the repository is written with -o docs)",
    )
    figure_format_argument(parser)
    parser.add_argument("--quick", action="store_true", help="a reduced study (about a minute)")
    parser.add_argument(
        "--workers",
        type=positive_integer("workers"),
        default=2,
        help="parallel worker processes (default: 2)",
    )
    parser.add_argument(
        "--cache-dir",
        default=None,
        help="unit cache (default: $FMUBEAM_CACHE or ~/.cache/fmubeam/fmus)",
    )


@command(
    "validate-formulations",
    "every formulation as a unit against the geometrically exact reference: tables, figures",
    arguments,
    description="Run every formulation as an FMU on the benchmark cases, compare with the "
    "converged reference and write validation.md with its figures.",
)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.validation import StudySettings, run_study, write_report

    settings = StudySettings.quick() if args.quick else StudySettings()
    settings = replace(settings, workers=args.workers, cache_dir=args.cache_dir)
    output_folder(args.output)
    progress = Progress(enabled=not quiet(args), what="validate-formulations")
    try:
        study = run_study(settings, progress=progress)
    finally:
        progress.done()
    command_line = "fmubeam validate-formulations -o " + str(args.output)
    command_line += " --quick" if args.quick else ""
    command_line += f" --format {args.format}" if args.format != "png" else ""
    print(write_report(study, args.output, command=command_line, figure_format=args.format))
    if study.failures:
        heading = f"{len(study.failures)} run(s) failed (listed under 'Failed runs' in the report):"
        return runs_failed("validate-formulations", heading, [str(f) for f in study.failures])
    return EXIT_OK
