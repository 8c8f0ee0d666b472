"""How a command of ``fmubeam`` is declared, and what the commands share.

A command is a module of :mod:`fmubeam.cli` with a function ``arguments(parser)`` that
declares its options (each with a help text) and a function ``run(args) -> exit code``
registered with :func:`command`. Numerical work is imported inside ``run``, and
``fmubeam.cli.main`` declares the options of the command it runs only, so that ``fmubeam
--help`` and a command's ``--help`` start without loading numpy, CasADi or FMPy. Exit
codes: :data:`EXIT_OK` (everything asked for was done), :data:`EXIT_FAILURE` (the work
failed: compiler, solver, files), :data:`EXIT_USAGE` (bad usage or bad input, found before
any work), :data:`EXIT_RUNS_FAILED` (the command finished, but some of its runs failed:
their count and names on stderr, their rows marked in the results), :data:`EXIT_INTERRUPTED`
(Ctrl-C) and :data:`EXIT_TERMINATED` (SIGTERM).
"""

from __future__ import annotations

import argparse
import math
import sys
import tempfile
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from fmubeam.studies.progress import Progress as Display

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2
EXIT_RUNS_FAILED = 3
EXIT_INTERRUPTED = 130  # 128 + SIGINT, as shells report it
EXIT_TERMINATED = 143  # 128 + SIGTERM

Arguments = Callable[[argparse.ArgumentParser], None]
Run = Callable[[argparse.Namespace], int]


@dataclass(frozen=True)
class Command:
    """A subcommand: its name, one line of help, a longer description, its arguments and
    what it does."""

    name: str
    help: str
    arguments: Arguments
    run: Run
    description: str | None = None


COMMANDS: dict[str, Command] = {}


def command(name: str, help: str, arguments: Arguments, description: str | None = None):
    """Register the decorated function ``run(args) -> exit code`` as subcommand ``name``."""

    def register(run: Run) -> Run:
        if name in COMMANDS:
            raise ValueError(f"subcommand {name!r} is registered twice")
        COMMANDS[name] = Command(name, help, arguments, run, description)
        return run

    return register


class UsageError(ValueError):
    """Bad usage a command finds before any work (an output folder it cannot write, an
    option that does nothing here): ``fmubeam.cli.main`` prints it and exits 2."""


def output_folder(path: str | Path) -> Path:
    """The output folder, checked to be writable before any work: a file is made and
    removed in it, or in its nearest existing parent when it does not exist yet (it is
    not created here, so a command refused later leaves nothing). A folder that cannot be
    written stops the command with a UsageError (exit 2) before any unit is built rather
    than after the work."""
    folder = Path(path)
    existing = folder.absolute()
    while not existing.exists() and existing != existing.parent:
        existing = existing.parent
    try:
        if not existing.is_dir():
            raise NotADirectoryError(20, "not a folder")
        with tempfile.TemporaryFile(dir=existing, prefix=".fmubeam-probe-"):
            pass
    except OSError as problem:
        reason = problem.strerror or str(problem)
        raise UsageError(
            f"the output folder {folder} cannot be written ({reason}); give -o a folder "
            "you can write"
        ) from None
    return folder


def table(rows: list[tuple[str, ...]], header: tuple[str, ...]) -> str:
    """Rows of text as an aligned plain-text table under ``header`` (for people; the
    commands write CSV files for programs)."""
    widths = [max(len(str(row[i])) for row in [header, *rows]) for i in range(len(header))]
    lines = ["  ".join(str(cell).ljust(width) for cell, width in zip(row, widths, strict=True))
             for row in [header, tuple("-" * w for w in widths), *rows]]  # fmt: skip
    return "\n".join("  " + line.rstrip() for line in lines)


def Progress(
    total: int | None = None, enabled: bool = True, what: str = "", unit: str = "step"
) -> Display:
    """The progress display of long work (a tqdm bar on a terminal, plain lines in a
    log), imported only when a command runs so that ``--help`` loads nothing."""
    from fmubeam.studies.progress import Progress as Display

    return Display(total, enabled, what, unit)


def error(command_name: str, message: object) -> None:
    """Print ``fmubeam <command>: <message>`` on stderr."""
    print(f"fmubeam {command_name}: {message}", file=sys.stderr)


def runs_failed(command_name: str, heading: str, failures: list[str], shown: int = 20) -> int:
    """Name the failed runs on stderr under ``heading`` (the first ``shown``) and return
    :data:`EXIT_RUNS_FAILED`: the one way every command reports runs that failed."""
    error(command_name, heading)
    for failure in failures[:shown]:
        print(f"  {failure}", file=sys.stderr)
    if len(failures) > shown:
        print(f"  ... and {len(failures) - shown} more", file=sys.stderr)
    return EXIT_RUNS_FAILED


# -- arguments several commands take ------------------------------------------------------

OUTPUT_ROOT = Path("out")  # every command writes into out/<scene or command> by default
UNITS_ROOT = Path("fmus")  # ... except ``build``: its units go to fmus/<scene>, beside the studies


def default_output(folder: str) -> Path:
    """The default output folder of a command: ``out/<folder>``, where ``folder`` is the
    scene's name for commands that run a scene's units (build, simulate) and the command's
    own name otherwise (demo, validation, sweep, cosim, optimize)."""
    return OUTPUT_ROOT / folder


def positive_number(what: str) -> Callable[[str], float]:
    """An argparse type: a finite number > 0, else a usage error (exit 2) naming ``what``,
    so a bad value stops the command before anything is built."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            value = math.nan
        if not (math.isfinite(value) and value > 0):
            raise argparse.ArgumentTypeError(f"{what} must be a number > 0, got {text!r}")
        return value

    return parse


def positive_integer(what: str) -> Callable[[str], int]:
    """An argparse type: a whole number >= 1, else a usage error (exit 2) naming ``what``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            value = 0
        if value < 1:
            raise argparse.ArgumentTypeError(f"{what} must be a whole number >= 1, got {text!r}")
        return value

    return parse


def scene_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "scene", help="scene file (TOML), or the name of a scene shipped with fmubeam"
    )


def formulations_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--formulations",
        nargs="+",
        metavar="KEY",
        help="only these formulations of the scene (default: all the scene lists)",
    )


def stop_time_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--stop-time",
        type=positive_number("stop time"),
        metavar="SECONDS",
        help="simulate this long instead (a number > 0)",
    )


FIGURE_FORMATS = ("png", "svg", "pdf")


def figure_format_argument(parser: argparse.ArgumentParser) -> None:
    parser.add_argument(
        "--format",
        choices=FIGURE_FORMATS,
        default="png",
        help="file format of the figures: png (the default), svg or pdf",
    )


def load(args: argparse.Namespace):
    """The scene of ``args.scene``, narrowed to ``args.formulations`` if given."""
    from fmubeam.studies.scenes import load_scene

    scene = load_scene(args.scene)
    chosen = getattr(args, "formulations", None)
    return scene.only(chosen) if chosen else scene


def quiet(args: argparse.Namespace) -> bool:
    """True with ``fmubeam -q``: no progress display."""
    return bool(getattr(args, "quiet", False))
