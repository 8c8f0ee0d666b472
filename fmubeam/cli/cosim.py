"""``fmubeam cosim SYSTEM``: co-simulate an .ssp file or a built-in study.

A system (an .ssp file, or ``slew``, ``slew-monolithic``, ``spinup``) writes its result
(``result.csv``) and a figure (``cosim.png``, or ``--format svg|pdf``); a pointing study
(``slew3d``, ``jitter``) also runs its monolithic and rigid counterparts and writes
``result.csv``, ``monolithic.csv``, ``rigid.csv``, ``<study>.png``, ``report.md`` and the
SSP file; with ``--torsion`` a pointing study instead runs with its panels off the booms'
axes, torsion off and on (:mod:`fmubeam.studies.spacecraft.torsion`), and writes
``rigid.csv``, ``torsion_off.csv``, ``torsion_on.csv``, ``torsion.png`` and
``torsion.md``. Every CSV
header names its unit (``bus.bus.theta [rad]``, from the units' descriptions). Progress (a
bar on a terminal, plain lines in a log) and errors go to stderr. When a unit fails, what
was computed up to then is written all the same, with the reason (``failure.txt``, or in
the report), and the exit code is 1. After the run the coupled loop is linearised along it
(:mod:`fmubeam.studies.cosim.stability`): a step outside the stable region of the method
used gets a warning naming the largest stable step. The coupling used is printed (a system
whose units cannot save their state falls back from iterative to Jacobi).
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from fmubeam.cli.registry import (
    EXIT_FAILURE,
    EXIT_OK,
    EXIT_RUNS_FAILED,
    EXIT_USAGE,
    Progress,
    command,
    default_output,
    error,
    figure_format_argument,
    output_folder,
    positive_number,
    quiet,
)


def _studies() -> tuple[str, ...]:
    from fmubeam.studies.spacecraft.pointing import STUDIES

    return tuple(STUDIES)


def arguments(parser: argparse.ArgumentParser) -> None:
    from fmubeam.studies.cosim.ssp import ANNOTATIONS
    from fmubeam.studies.cosim.system import EXTRAPOLATIONS, METHODS
    from fmubeam.studies.spacecraft.systems import BUILT_IN_SYSTEMS

    parser.add_argument(
        "system",
        help=f".ssp file, a built-in system ({', '.join(BUILT_IN_SYSTEMS)}) or a pointing "
        f"study ({', '.join(_studies())})",
    )
    parser.add_argument("--method", choices=METHODS, help="coupling (default: the system's)")
    parser.add_argument(
        "--extrapolation",
        choices=EXTRAPOLATIONS,
        help="input extrapolation (default: the system's)",
    )
    parser.add_argument(
        "--acceleration",
        choices=("anderson", "fixed-point"),
        default="anderson",
        help="iterative coupling: Anderson acceleration or plain substitution",
    )
    parser.add_argument(
        "--step",
        type=positive_number("the macro step"),
        help="macro step, s (default: the system's)",
    )
    parser.add_argument(
        "--stop-time",
        type=positive_number("the stop time"),
        help="stop time, s (default: the system's)",
    )
    parser.add_argument(
        "--tolerance",
        type=positive_number("the tolerance"),
        default=1e-10,
        help="iterative coupling: relative residual tolerance (1e-10)",
    )
    parser.add_argument(
        "--annotations",
        action="append",
        choices=ANNOTATIONS,
        default=[],
        help="built-in systems and studies: a tool-specific annotation for the SSP file "
        "written, repeatable (omsimulator: what OMSimulator's SSP import needs; none by "
        "default)",
    )
    parser.add_argument(
        "--torsion",
        action="store_true",
        help="pointing studies: run with the panels 0.5 m off the booms' axes, the booms "
        "torsionally rigid and with torsion (GJ = EI/10), and compare (monolithic units)",
    )
    parser.add_argument(
        "-o",
        "--output",
        default=str(default_output("cosim")),
        help="output folder (default: out/cosim)",
    )
    figure_format_argument(parser)


def _say(args: argparse.Namespace):
    """A progress function printing to stderr (silent with ``fmubeam -q``)."""

    def say(message: str) -> None:
        if not quiet(args):
            print(message, file=sys.stderr, flush=True)

    return say


def _check_stability(system, result, coupling: tuple[str, str, float], say) -> None:
    """Warn when the run's step and method lie outside the loop's stable region, linearised
    along the run; say why when a unit cannot be linearised."""
    from fmubeam.studies.cosim.stability import (
        LinearLoop,
        Loop,
        NotLinearizable,
        linearize_system,
        operating_times,
    )

    method, extrapolation, step = coupling
    if len(result) < 2:
        return
    try:
        times = operating_times(float(result["time"][-1]), float(result["time"][0]))
        points = linearize_system(system, result, times)
        linear = LinearLoop(Loop.of(system), points, times[-1] - float(result["time"][0]))
    except NotLinearizable as reason:
        say(f"{system.name}: stability not checked: {reason}")
        return
    message = linear.warning(step, method, extrapolation)
    if message is None:
        say(f"{system.name}: the coupled loop is stable at {step:g} s (linearised along the run)")
    else:  # shown even with -q
        print(f"fmubeam cosim: warning: {system.name}: {message}", file=sys.stderr, flush=True)


def _run_torsion(args: argparse.Namespace) -> int:
    from fmubeam.studies.spacecraft.torsion import run_torsion_comparison

    progress = Progress(enabled=not quiet(args), what=f"cosim {args.system} --torsion")
    try:
        outcome = run_torsion_comparison(
            args.system,
            args.output,
            progress=progress,
            stop_time=args.stop_time,
            figure_format=args.format,
        )
    finally:
        progress.done()
    for path in outcome.files:
        print(f"wrote {path}")
    for label, figures in outcome.figures.items():
        print(f"{label}: " + ", ".join(f"{k} {v:.4g}" for k, v in figures.items()))
    print(
        f"largest difference of the pointing error: torsion on - off {outcome.difference:.3g} "
        f"rad, torsion off - rigid {outcome.flexibility:.3g} rad (ratio "
        f"{outcome.difference / outcome.flexibility:.3g}; added compliance c = "
        f"{outcome.compliance:.3g})"
    )
    for label, run in outcome.runs.items():
        if run.failure:
            error("cosim", f"{args.system}: the {label} run failed: {run.failure}")
    return EXIT_RUNS_FAILED if outcome.failed else EXIT_OK


def _run_study(args: argparse.Namespace, say) -> int:
    from fmubeam.studies.spacecraft.pointing import STUDIES
    from fmubeam.studies.spacecraft.study import run_study

    progress = Progress(enabled=not quiet(args), what=f"cosim {args.system}")
    try:
        outcome = run_study(
            STUDIES[args.system](),
            args.output,
            progress=progress,
            stop_time=args.stop_time,
            step_size=args.step,
            method=args.method,
            extrapolation=args.extrapolation,
            figure_format=args.format,
            annotations=tuple(args.annotations),
        )
    finally:
        progress.done()
    for path in outcome.files:
        print(f"wrote {path}")
    cosim = outcome.runs["co-simulation"].result
    if cosim is not None:
        from fmubeam.studies.spacecraft.pointing import build_study_units, study_system

        study = outcome.study
        system = study_system(study, build_study_units(study))
        coupling = (
            args.method or study.method,
            args.extrapolation or study.extrapolation,
            args.step or study.step_size,
        )
        _check_stability(system, cosim, coupling, say)
    for label, run in outcome.runs.items():
        if run.failure:
            error("cosim", f"{args.system}: the {label} run failed: {run.failure}")
    return EXIT_RUNS_FAILED if outcome.failed else EXIT_OK


@command(
    "cosim",
    "co-simulate a system of units (an .ssp file or a built-in study)",
    arguments,
    description="Co-simulate the units of an SSP file, a built-in system or a pointing study "
    "with a fixed-step master and write the results, figures and (studies) a report to the "
    "output folder.",
)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.cosim import (
        CoSimulation,
        CoSimulationError,
        SSPError,
        plot_result,
        read_ssp,
        result_units,
        write_csv,
        write_ssp,
    )
    from fmubeam.studies.cosim.stability import recorded_variables
    from fmubeam.studies.spacecraft.systems import BUILT_IN_SYSTEMS, built_in_system

    say = _say(args)
    if str(args.system) not in (*_studies(), *BUILT_IN_SYSTEMS) and not Path(args.system).is_file():
        error("cosim", f"no such file or built-in system: {args.system}")
        return EXIT_USAGE
    output = output_folder(args.output)
    output.mkdir(parents=True, exist_ok=True)
    if args.torsion and str(args.system) not in _studies():
        error(
            "cosim",
            f"--torsion needs a pointing study ({', '.join(_studies())}), got {args.system}",
        )
        return EXIT_USAGE
    if str(args.system) in _studies():
        return _run_torsion(args) if args.torsion else _run_study(args, say)
    if str(args.system) in BUILT_IN_SYSTEMS:
        say(f"{args.system}: building the units (cached ones are reused)")
        system = built_in_system(args.system)
        ssp_path = write_ssp(
            system, output / f"{system.name}.ssp", annotations=tuple(args.annotations)
        )
        print(f"wrote {ssp_path}")
    else:
        try:
            system = read_ssp(args.system, output / "units")
        except SSPError as failure:
            error("cosim", failure)
            return EXIT_USAGE

    progress = Progress(100, enabled=not quiet(args), what=f"cosim {system.name}", unit="percent")

    def report(now: float, end: float) -> None:
        percent = min(100, round(100 * now / end))
        if percent > progress.count:
            progress.update(percent - progress.count, message=f"t = {now:g} of {end:g} s")

    units = result_units(system.units)
    started = time.perf_counter()
    master = None
    try:
        with CoSimulation(system) as master:
            result = master.run(
                args.stop_time,
                args.step,
                args.method,
                args.extrapolation,
                tolerance=args.tolerance,
                acceleration=args.acceleration,
                record=recorded_variables(system),
                progress=report,
            )
            statistics = master.statistics
    except CoSimulationError as failure:
        progress.done()
        error("cosim", failure)
        (output / "failure.txt").write_text(f"{failure}\n")
        if failure.partial is not None and len(failure.partial):
            path = write_csv(failure.partial, output / "result.csv", units)
            error("cosim", f"kept the result up to t = {failure.partial['time'][-1]:g} s: {path}")
            if master is not None and master.coupling is not None:
                _check_stability(system, failure.partial, master.coupling, say)
        return EXIT_FAILURE
    finally:
        progress.done()
    method, extrapolation, step = master.coupling
    say(f"{system.name}: coupled with {method} ({extrapolation} extrapolation) at {step:g} s")
    _check_stability(system, result, master.coupling, say)
    elapsed = time.perf_counter() - started
    csv_path = write_csv(result, output / "result.csv", units)
    figure = plot_result(
        result, output / f"cosim.{args.format}", title=system.description or system.name
    )
    print(
        f"{system.name}: {statistics.macro_steps} macro steps, {statistics.unit_steps} unit "
        f"steps, {statistics.iterations} coupling iterations, "
        f"{statistics.unconverged_steps} unconverged, {elapsed:.2f} s"
    )
    print(f"wrote {csv_path} and {figure}")
    return EXIT_OK
