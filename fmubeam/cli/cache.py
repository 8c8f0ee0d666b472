"""``fmubeam cache info`` / ``fmubeam cache clear``: what the unit cache holds, and emptying it."""

from __future__ import annotations

import argparse

from fmubeam.cli.registry import EXIT_OK, command


def arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "action",
        choices=("info", "clear"),
        help="info: the cache's folder, how many units, its size and the compilers that "
        "built the units; clear: remove what fmubeam wrote there (units, compiled loops, "
        "worker caches, measurements)",
    )
    parser.add_argument(
        "--cache-dir",
        metavar="DIR",
        help="the unit cache (default: $FMUBEAM_CACHE or ~/.cache/fmubeam/fmus)",
    )


@command("cache", "show what the unit cache holds, or clear it", arguments)
def run(args: argparse.Namespace) -> int:
    from fmubeam.fmu.cache import cache_summary, clear_cache

    summary = cache_summary(args.cache_dir)
    if args.action == "info":
        print(summary.text())
    else:
        removed = clear_cache(summary.folder)
        print(f"removed {removed} files ({summary.units} units) from {summary.folder}")
    return EXIT_OK
