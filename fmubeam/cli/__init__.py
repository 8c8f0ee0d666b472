"""The ``fmubeam`` command.

    fmubeam demo                          # the main job: Kane's spin-up, every formulation
    fmubeam build kane_spinup -o out/units
    fmubeam simulate kane_free_hub
    fmubeam info kane_spinup              # what the scene's units keep and drop
    fmubeam linearize kane_spinup --campbell 0:12:0.25   # linear models, Campbell diagram
    fmubeam formulations                  # the table of formulations
    fmubeam optimize kane_free_hub --hub-inertia 400   # an optimal spin-up torque
    fmubeam cosim slew -o out             # bus + appendages + controller + wheel
    fmubeam cache info                    # the unit cache: units, size, compilers
    fmubeam stability --docs docs/cosimulation.md   # stable macro steps of the systems
    fmubeam ssp set slew.ssp controller.reference=0.3   # bindings and unit copies alike
    fmubeam validate slew.ssp             # bindings that differ from the units' values

One module per command, each registered with :func:`fmubeam.cli.registry.command` (see
that module for the convention). Exit codes: 0 everything asked for was done, 1 the work
failed (compiler, solver, files), 2 bad usage or bad input (found before any work), 3 some
runs failed (named on stderr, marked in the results), 130 interrupted (Ctrl-C), 143
terminated (SIGTERM); errors go to stderr.

The library logs through the ``fmubeam`` logger tree (each module's
``logging.getLogger(__name__)``, the units' messages under ``fmubeam.unit``); the command
shows its warnings on stderr, with ``-v`` its info lines too, with ``-vv`` everything
(debug), with ``-q`` errors only (and no progress display).
"""

from __future__ import annotations

import argparse
import contextlib
import logging
import os
import signal
import sys
import threading
from collections.abc import Collection, Iterator

from fmubeam.cli import (  # noqa: F401  (importing a command module registers it)
    build,
    cache,
    cosim,
    demo,
    formulations,
    info,
    linearize,
    optimize,
    simulate,
    ssp,
    stability,
    sweep,
    validate,
)
from fmubeam.cli.registry import (
    COMMANDS,
    EXIT_FAILURE,
    EXIT_INTERRUPTED,
    EXIT_OK,
    EXIT_RUNS_FAILED,
    EXIT_TERMINATED,
    EXIT_USAGE,
    UsageError,
    command,
)

__all__ = [
    "COMMANDS",
    "EXIT_FAILURE",
    "EXIT_INTERRUPTED",
    "EXIT_OK",
    "EXIT_RUNS_FAILED",
    "EXIT_TERMINATED",
    "EXIT_USAGE",
    "command",
    "main",
    "make_parser",
]


def make_parser(declare: Collection[str] | None = None) -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand.

    The options of the commands in ``declare`` (default: all) are declared; the others
    are listed with their help line only. ``main`` declares only the command it runs, so
    ``fmubeam --help`` and ``fmubeam build --help`` load none of the numerical layers (a
    command's options may name what a study module offers, e.g. cosim's systems).
    """
    parser = argparse.ArgumentParser(
        prog="fmubeam",
        description="Flexible beams on a moving hub, every geometric-stiffening formulation, "
        "as FMI 2.0 (or 3.0) units. Units are cached by content hash in $FMUBEAM_CACHE "
        "(default ~/.cache/fmubeam/fmus).",
    )
    parser.add_argument(
        "-q", "--quiet", action="store_true", help="errors only: no warnings, no progress display"
    )
    parser.add_argument(
        "-v", "--verbose", action="count", default=0,
        help="also the library's info lines (-vv: debug lines too)",
    )  # fmt: skip
    parser.add_argument("--version", action="version", version=f"fmubeam {_version()}")
    subparsers = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    for entry in COMMANDS.values():
        sub = subparsers.add_parser(
            entry.name, help=entry.help, description=entry.description or entry.help
        )
        if declare is None or entry.name in declare:
            entry.arguments(sub)
        sub.set_defaults(run=entry.run)
    return parser


def _version() -> str:
    from importlib.metadata import PackageNotFoundError, version

    try:
        return version("fmubeam")
    except PackageNotFoundError:
        return "(not installed)"


LOG_FORMAT = "fmubeam: %(levelname)s: %(message)s"
DEBUG_FORMAT = "fmubeam: %(levelname)s: %(name)s: %(message)s"


def log_level(quiet: bool, verbose: int) -> int:
    """The level of the ``fmubeam`` logger: warnings by default, -v info, -vv debug, -q
    errors only."""
    if quiet:
        return logging.ERROR
    return (logging.WARNING, logging.INFO)[verbose] if verbose < 2 else logging.DEBUG


@contextlib.contextmanager
def logging_to_stderr(level: int) -> Iterator[None]:
    """Show the records of the ``fmubeam`` logger tree from ``level`` up on stderr while the
    command runs (then the logger is as it was: ``main`` may run many times in a process)."""
    logger = logging.getLogger("fmubeam")
    handler = logging.StreamHandler(sys.stderr)
    handler.setFormatter(logging.Formatter(DEBUG_FORMAT if level <= logging.DEBUG else LOG_FORMAT))
    previous = logger.level
    logger.addHandler(handler)
    logger.setLevel(level)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        logger.setLevel(previous)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised as an exception so that a terminated command cleans up as an
    interrupted one does (temporary files, compiler processes, pool workers)."""


def _terminated(number: int, frame: object) -> None:
    raise Terminated(number)


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit code (0 ok, 1 failure, 2 bad usage/scene,
    3 some runs failed, 130 interrupted, 143 terminated by SIGTERM)."""
    argv = sys.argv[1:] if argv is None else argv
    # the options before the command are flags only, so the first other word names it
    named = next((word for word in argv if not word.startswith("-")), None)
    args = make_parser(declare=[named] if named in COMMANDS else []).parse_args(argv)
    from fmubeam.studies.scenes import SceneError  # after parsing: --help loads nothing

    previous = None
    if threading.current_thread() is threading.main_thread():
        previous = signal.signal(signal.SIGTERM, _terminated)
    try:
        with logging_to_stderr(log_level(args.quiet, args.verbose)):
            return args.run(args)
    except (SceneError, UsageError) as error:
        print(f"fmubeam: error: {error}", file=sys.stderr)
        return EXIT_USAGE
    except BrokenPipeError:  # the reader of our output went away (e.g. `| head`)
        sys.stdout = open(os.devnull, "w")  # noqa: SIM115  (keep Python quiet at exit)
        return EXIT_OK
    except Terminated:
        print("fmubeam: terminated (SIGTERM)", file=sys.stderr)
        return EXIT_TERMINATED
    except KeyboardInterrupt:
        print("fmubeam: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as error:  # the work failed: compiler, solver, files
        print(f"fmubeam: {args.command} failed: {type(error).__name__}: {error}", file=sys.stderr)
        return EXIT_FAILURE
    finally:
        if previous is not None:
            signal.signal(signal.SIGTERM, previous)
