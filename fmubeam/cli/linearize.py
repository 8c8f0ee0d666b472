"""``fmubeam linearize SCENE``: linear models (A, B, C, D) and modes; a Campbell diagram.

    fmubeam linearize kane_spinup                        # steady spin at the scene's rate
    fmubeam linearize kane_spinup --spin 6               # at 6 rad/s
    fmubeam linearize kane_free_hub --state hub.omega=4 --input hub.torque=0
    fmubeam linearize kane_spinup --campbell 0:12:0.25   # frequencies against spin rate

Each formulation's model goes to DIR (default out/<scene>/linear) as ``<unit>.npz`` and
``<unit>.mat``, and its lowest modes are printed. ``--campbell`` writes ``campbell.png``
and ``campbell.csv`` there instead; a spin rate where a formulation has no steady spin
(Newton's method fails) is left out of the diagram, named on stderr and marked ``failed``
in the CSV, and the exit code is 3 (some runs failed).
"""

from __future__ import annotations

import argparse
import math
from typing import TYPE_CHECKING

from fmubeam.cli.registry import (
    EXIT_FAILURE,
    EXIT_OK,
    EXIT_USAGE,
    Progress,
    command,
    default_output,
    error,
    figure_format_argument,
    formulations_argument,
    load,
    output_folder,
    positive_integer,
    quiet,
    runs_failed,
    scene_argument,
)

if TYPE_CHECKING:
    import numpy as np


def _assignment(text: str) -> tuple[str, float]:
    name, equals, value = text.partition("=")
    try:
        number = float(value)
    except ValueError:
        number = float("nan")
    if not equals or not name or not math.isfinite(number):
        raise argparse.ArgumentTypeError(f"{text!r} is not NAME=NUMBER (a finite number)")
    return name, number


def spin_range(text: str) -> np.ndarray:
    """``MIN:MAX:STEP`` as the spin rates MIN, MIN + STEP, ... up to MAX (included)."""
    import numpy as np  # parsed only when linearize runs: --help loads no numpy

    parts = text.split(":")
    try:
        low, high, step = (float(p) for p in parts)
    except ValueError:
        low = high = step = float("nan")
    if len(parts) != 3 or not all(np.isfinite([low, high, step])) or step <= 0 or high < low:
        raise argparse.ArgumentTypeError(
            f"{text!r} is not OMEGA_MIN:OMEGA_MAX:STEP with finite numbers, STEP > 0 and "
            "OMEGA_MAX >= OMEGA_MIN"
        )
    count = int(np.floor((high - low) / step + 1e-9)) + 1
    if count > 10000:
        raise argparse.ArgumentTypeError(f"{text!r} gives {count} spin rates; at most 10000")
    return low + step * np.arange(count)


def arguments(parser: argparse.ArgumentParser) -> None:
    scene_argument(parser)
    figure_format_argument(parser)
    parser.add_argument(
        "-o", "--output", metavar="DIR", help="folder for the files (default: out/<scene>/linear)"
    )
    formulations_argument(parser)
    parser.add_argument(
        "--spin",
        type=float,
        metavar="OMEGA",
        help="steady spin rate [rad/s] of the operating point (default: the scene's constant "
        "or final spin rate)",
    )
    parser.add_argument(
        "--state",
        type=_assignment,
        action="append",
        metavar="NAME=VALUE",
        help="linearise at this state instead of the steady spin (repeatable; states not "
        "given keep their start values)",
    )
    parser.add_argument(
        "--input",
        type=_assignment,
        action="append",
        metavar="NAME=VALUE",
        help="an input of that operating point (repeatable; inputs not given keep their start "
        "values)",
    )
    parser.add_argument(
        "--time", type=float, default=None, help="time of that operating point (default 0)"
    )
    parser.add_argument(
        "--modes",
        type=positive_integer("--modes"),
        default=None,
        metavar="N",
        help="how many of the lowest modes to print (a whole number >= 1; default 8)",
    )
    parser.add_argument(
        "--campbell",
        type=spin_range,
        metavar="OMEGA_MIN:OMEGA_MAX:STEP",
        help="draw frequency against spin rate for every formulation of the scene, with the "
        "published rotating-beam frequencies as points (campbell.png, campbell.csv)",
    )
    parser.add_argument(
        "--branches",
        type=positive_integer("--branches"),
        default=None,
        metavar="N",
        help="with --campbell: the N lowest bending modes in each direction (default 1)",
    )


@command("linearize", "linear models (A, B, C, D), modes and Campbell diagrams", arguments)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.linear import (
        campbell,
        linearize_scene,
        mode_table,
        plot_campbell,
        write_campbell_csv,
        write_linear_models,
    )

    given = args.state is not None or args.input is not None
    if args.campbell is not None and (given or args.spin is not None):
        error(
            "linearize", "--campbell sweeps the spin rate: it takes no --spin, --state or --input"
        )
        return EXIT_USAGE
    if given and args.spin is not None:
        error("linearize", "--spin sets a steady spin; --state and --input a given point: not both")
        return EXIT_USAGE
    if args.spin is not None and not math.isfinite(args.spin):
        error("linearize", f"--spin {args.spin} is not a finite number")
        return EXIT_USAGE
    if args.format != "png" and args.campbell is None:
        error("linearize", f"--format {args.format} applies to the Campbell diagram only: "
              "give --campbell SPINS, or drop --format")  # fmt: skip
        return EXIT_USAGE
    unused = [option for option, value in (("--time", args.time), ("--modes", args.modes))
              if value is not None] if args.campbell is not None else []  # fmt: skip
    if unused:
        error("linearize", f"--campbell draws frequencies against the spin: {', '.join(unused)} "
              "(an operating point, the printed modes) would do nothing; drop it")  # fmt: skip
        return EXIT_USAGE
    if args.branches is not None and args.campbell is None:
        error("linearize", "--branches chooses the curves of the Campbell diagram: give "
              "--campbell SPINS, or drop --branches")  # fmt: skip
        return EXIT_USAGE
    if args.time is not None and not math.isfinite(args.time):
        error("linearize", f"--time {args.time} is not a finite number")
        return EXIT_USAGE
    scene = load(args)
    output = output_folder(args.output or default_output(scene.name) / "linear")
    if args.campbell is not None:
        points = len(scene.formulations) * len(args.campbell)
        progress = Progress(points, enabled=not quiet(args), what="campbell", unit="point")
        try:
            diagram = campbell(scene, args.campbell, branches=args.branches or 1, progress=progress)
        except (RuntimeError, ValueError) as problem:
            progress.done()
            error("linearize", problem)
            return EXIT_FAILURE
        progress.done()
        print(plot_campbell(diagram, output / f"campbell.{args.format}"))
        print(write_campbell_csv(diagram, output / "campbell.csv"))
        if diagram.failures:
            heading = (f"no steady spin at {len(diagram.failures)} of {points} points (left "
                       "out of the diagram, their rows 'failed' in campbell.csv):")  # fmt: skip
            return runs_failed("linearize", heading, [str(f) for f in diagram.failures])
        return EXIT_OK
    progress = Progress(enabled=not quiet(args), what="linearize")
    progress(f"linearising {len(scene.formulations)} formulations")
    try:
        models = linearize_scene(
            scene,
            spin=args.spin,
            states=dict(args.state) if args.state else None if not given else {},
            inputs=dict(args.input) if args.input else None if not given else {},
            time=args.time or 0.0,
        )
    except KeyError as problem:
        progress.done()
        error("linearize", problem.args[0])
        return EXIT_USAGE
    except (RuntimeError, ValueError) as problem:
        progress.done()
        error("linearize", problem)
        return EXIT_FAILURE
    progress.done()
    for linear in models.values():
        point = linear.point
        where = f"steady spin at {point.spin:g} rad/s" if point.spin is not None else (
            f"the given point at t = {point.time:g} s")  # fmt: skip
        print(f"{linear.name}: {len(linear.states)} states, {len(linear.inputs)} inputs, "
              f"{len(linear.outputs)} outputs; {where}")  # fmt: skip
        print(mode_table(linear, args.modes or 8))
    for path in write_linear_models(models, output):
        print(path)
    return EXIT_OK
