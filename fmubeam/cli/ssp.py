"""``fmubeam ssp set`` and ``fmubeam validate``: edit an SSP file's start values in every
place that holds them, and check that they agree.

    fmubeam ssp set slew.ssp controller.reference=0.3 bus.bus.J=500
    fmubeam validate slew.ssp     # exit 1 and one line per binding the units disagree with
"""

from __future__ import annotations

import argparse

from fmubeam.cli.registry import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, command, error


def _assignment(text: str) -> tuple[str, float]:
    name, equals, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not equals or not name or number != number or number in (float("inf"), float("-inf")):
        raise argparse.ArgumentTypeError(
            f"expected <component>.<variable>=<finite number>, got {text!r}"
        )
    return name, number


def ssp_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("action", choices=["set"], help="what to do (set: start values)")
    parser.add_argument("file", help="the .ssp file, rewritten in place")
    parser.add_argument(
        "values",
        nargs="+",
        type=_assignment,
        metavar="COMPONENT.VARIABLE=VALUE",
        help="start values, the variable as the component's unit names it (bus.bus.J=500)",
    )


@command(
    "ssp",
    "edit an SSP file: set start values in its bindings and unit copies alike",
    ssp_arguments,
)
def run_ssp(args: argparse.Namespace) -> int:
    from fmubeam.studies.cosim import SSPError
    from fmubeam.studies.cosim.editing import set_start_values

    try:
        path = set_start_values(args.file, dict(args.values))
    except (SSPError, OSError) as failure:
        error("ssp", failure)
        return EXIT_USAGE
    print(f"wrote {path}: " + ", ".join(f"{n} = {v!r}" for n, v in args.values))
    return EXIT_OK


def validate_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("file", help="the .ssp file")


@command(
    "validate",
    "check an SSP file: readable, and every binding equal to what its unit starts with",
    validate_arguments,
)
def run_validate(args: argparse.Namespace) -> int:
    from fmubeam.studies.cosim import SSPError, read_ssp
    from fmubeam.studies.cosim.editing import binding_mismatches

    try:
        read_ssp(args.file)
        mismatches = binding_mismatches(args.file)
    except (SSPError, OSError) as failure:
        error("validate", failure)
        return EXIT_USAGE
    for message in mismatches:
        print(message)
    if mismatches:
        error("validate", f"{len(mismatches)} binding(s) differ from the units' start values")
        return EXIT_FAILURE
    print(f"{args.file}: every binding agrees with its unit's start values")
    return EXIT_OK
