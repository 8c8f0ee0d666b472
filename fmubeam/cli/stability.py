"""``fmubeam stability``: the stability map of the shipped attitude systems.

Runs each system once with its own settings, linearises its units along the run and finds
the largest stable macro step of every coupling method; prints the table and, with
``--docs FILE``, writes it into the file between its markers (``docs/cosimulation.md``).
Exit code 1 when a system's own step or its SSP step for Jacobi masters keeps less than
the margin of two.
"""

from __future__ import annotations

import argparse
import sys

from fmubeam.cli.registry import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, command, error, quiet


def arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "systems",
        nargs="*",
        help="systems to map (default: every shipped system: slew, slew3d, jitter and the spin-up)",
    )
    parser.add_argument("--docs", help="write the table into this file, between its markers")


@command(
    "stability",
    "the stability map (macro step × coupling method) of the shipped attitude systems",
    arguments,
)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.spacecraft.stability import MARGIN, map_system, map_table, shipped_systems

    def say(message: str) -> None:
        if not quiet(args):
            print(message, file=sys.stderr, flush=True)

    makers = shipped_systems()
    unknown = [name for name in args.systems if name not in makers]
    if unknown:
        error("stability", f"unknown systems {unknown}; the shipped ones are {', '.join(makers)}")
        return EXIT_USAGE
    maps = [map_system(makers[name](), say) for name in args.systems or makers]
    print(map_table(maps))
    if args.docs:
        from fmubeam.studies.spacecraft.stability import write_map

        print(f"wrote {write_map(maps, args.docs)}")
    short = [m.system.name for m in maps if min(m.own_margin, m.explicit_margin) < MARGIN]
    if short:
        error("stability", f"steps with less than a margin of {MARGIN:g}: {', '.join(short)}")
        return EXIT_FAILURE
    return EXIT_OK
