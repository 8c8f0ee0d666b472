"""How a command of ``fmubeam`` is declared, and what the commands share.

A command is a module of :mod:`fmubeam.cli` with a function ``arguments(parser)`` that
declares its options (each with a help text) and a function ``run(args) -> exit code``
registered with :func:`command`. Numerical work is imported inside ``run``, and
``fmubeam.cli.main`` declares the options of the command it runs only, so that ``fmubeam
--help`` and a command's ``--help`` start without loading numpy, CasADi or FMPy. Exit
codes: :data:`EXIT_OK`, :data:`EXIT_FAILURE` (the work failed: compiler, solver, files),
:data:`EXIT_USAGE` (bad usage or bad input).
"""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

EXIT_OK = 0
EXIT_FAILURE = 1
EXIT_USAGE = 2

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


def error(command_name: str, message: object) -> None:
    """Print ``fmubeam <command>: <message>`` on stderr."""
    print(f"fmubeam {command_name}: {message}", file=sys.stderr)


class Progress:
    """A one-line progress display on stderr: ``[3/9 12.4 s] building kane_spinup_kane``.

    On a terminal the line is rewritten in place; otherwise each step is one line.
    """

    def __init__(self, total: int | None = None, enabled: bool = True) -> None:
        self.total = total
        self.enabled = enabled
        self.count = 0
        self.started = time.perf_counter()
        self.terminal = sys.stderr.isatty()
        self.width = 0

    def __call__(self, message: str) -> None:
        if not self.enabled:
            return
        self.count += 1
        elapsed = time.perf_counter() - self.started
        step = f"{self.count}/{self.total}" if self.total else f"{self.count}"
        line = f"[{step} {elapsed:5.1f} s] {message}"
        if self.terminal:
            sys.stderr.write("\r" + line.ljust(self.width))
            self.width = len(line)
        else:
            sys.stderr.write(line + "\n")
        sys.stderr.flush()

    def done(self) -> None:
        if self.enabled and self.terminal and self.width:
            sys.stderr.write("\r" + " " * self.width + "\r")
            sys.stderr.flush()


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


def load(args: argparse.Namespace):
    """The scene of ``args.scene``, narrowed to ``args.formulations`` if given."""
    from fmubeam.studies.scenes import load_scene

    scene = load_scene(args.scene)
    chosen = getattr(args, "formulations", None)
    return scene.only(chosen) if chosen else scene


def quiet(args: argparse.Namespace) -> bool:
    """True with ``fmubeam -q``: no progress display."""
    return bool(getattr(args, "quiet", False))
