"""``fmubeam sweep [SCENE]``: run units over a grid of parameters and formulations.

Writes ``sweep.csv`` (and ``sweep.parquet`` with pyarrow) and ``sweep.png`` to the output
folder; rerunning into the same folder resumes, finished runs are not redone.
"""

from __future__ import annotations

import argparse
import math
import os
from pathlib import Path
from typing import Any

from fmubeam.cli.registry import (
    EXIT_OK,
    EXIT_USAGE,
    UsageError,
    command,
    default_output,
    error,
    figure_format_argument,
    output_folder,
    positive_integer,
    positive_number,
    quiet,
    runs_failed,
)


def parse_values(text: str) -> list[float] | list[str]:
    """``start:stop:step`` (stop included), ``a,b,c``, or one value; words stay words."""
    if text.count(":") == 2:
        start, stop, step = (float(part) for part in text.split(":"))
        if step <= 0 or stop < start:
            raise ValueError(f"range {text!r} needs step > 0 and stop >= start")
        count = math.floor((stop - start) / step + 1e-9) + 1
        return [round(start + i * step, 12) for i in range(count)]
    parts = [part.strip() for part in text.split(",") if part.strip()]
    try:
        return [float(part) for part in parts]
    except ValueError:
        return parts


def parse_assignment(text: str) -> tuple[str, str]:
    name, sep, value = text.partition("=")
    if not sep or not name.strip() or not value.strip():
        raise argparse.ArgumentTypeError(f"expected NAME=VALUES, got {text!r}")
    return name.strip(), value.strip()


def arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("scene", nargs="?", help="scene file (TOML) or shipped scene; without "
                        "it, --formulation and --beam describe the unit")  # fmt: skip
    parser.add_argument("--grid", action="append", type=parse_assignment, default=[],
                        metavar="NAME=VALUES", help="swept values: start:stop:step, a,b,c or "
                        "one value; 'formulation=kane,vigneron' sweeps formulations")  # fmt: skip
    parser.add_argument("--formulation", default=None, help="without a scene: formulation "
                        "key(s), comma separated (default kane); with a scene, use --grid "
                        "formulation=KEYS")  # fmt: skip
    parser.add_argument("--beam", default=None, help="without a scene: beam preset "
                        "(default kane1987); a scene has its own beam")  # fmt: skip
    parser.add_argument("--modes", type=positive_integer("modes"), default=None,
                        help="in-plane bending modes (overrides the scene's)")  # fmt: skip
    parser.add_argument("--stop-time", type=positive_number("the stop time"), default=None,
                        metavar="SECONDS", help="stop time of every run (default: the "
                        "scene's, or the unit's default experiment)")  # fmt: skip
    parser.add_argument("--output-interval", type=positive_number("the output interval"),
                        default=None, metavar="SECONDS", help="communication step of every "
                        "run (default: the scene's, or the unit's default experiment)")  # fmt: skip
    parser.add_argument("--bound", action="append", type=parse_assignment, default=[],
                        metavar="OUTPUT=LIMIT", help="fail a run if |OUTPUT| > LIMIT")  # fmt: skip
    parser.add_argument("--at", action="append", type=parse_assignment, default=[],
                        metavar="OUTPUT=TIMES", help="record OUTPUT at these times")  # fmt: skip
    parser.add_argument("--time-limit", type=positive_number("the time limit"), default=None,
                        metavar="SECONDS", help="stop a run after this wall time (recorded as "
                        "failed)")  # fmt: skip
    parser.add_argument("--workers", type=positive_integer("workers"),
                        default=os.cpu_count() or 1,
                        help="worker processes (default: the number of cores)")  # fmt: skip
    parser.add_argument("--scheduler", default=None, help="Dask scheduler address, or 'local'")
    parser.add_argument("--chunk-size", type=positive_integer("the chunk size"), default=None,
                        help="runs per task (default: about eight tasks per worker)")  # fmt: skip
    parser.add_argument("--retry-failed", action="store_true", help="redo failed runs")
    parser.add_argument("-o", "--output", default=str(default_output("sweep")),
                        help="output folder (default: out/sweep)")  # fmt: skip
    parser.add_argument("--plot", default="peak_tip_v", help="summary column to plot against "
                        "the first swept parameter, or 'none' (default peak_tip_v)")  # fmt: skip
    figure_format_argument(parser)
    parser.add_argument("--no-progress", action="store_true", help="no progress line on stderr")


def models_of(args: argparse.Namespace, formulations: list[str]) -> dict[str, Any]:
    """The models of the sweep's units (nothing built yet), their start values and the
    default stop time and output interval: from the scene when one is given, else from
    --formulation and --beam. Bad input raises SceneError or ValueError here."""
    from dataclasses import replace

    from fmubeam.studies.batch import unit_models
    from fmubeam.studies.scenes import SceneError, load_scene

    if not args.scene:
        from fmubeam.model.modes import Modes

        modes = Modes(inplane=args.modes) if args.modes else None
        keys = formulations or (args.formulation or "kane").split(",")
        models = unit_models(keys, beam=args.beam or "kane1987", modes=modes)
        return {"models": models, "scene": None, "unit_values": {}, "stop_time": None,
                "output_interval": None}  # fmt: skip
    for option, value, instead in (
        ("--formulation", args.formulation, "--grid formulation=KEYS"),
        ("--beam", args.beam, "the scene's [beam] table"),
    ):
        if value is not None:
            raise UsageError(
                f"{option} {value} describes the unit when no scene is given; with the scene "
                f"{args.scene}, use {instead}"
            )
    scene = load_scene(args.scene)
    if scene.inputs:
        raise SceneError(
            f"{args.scene} drives its units through input signals, which sweeps do not feed yet"
        )
    if formulations:
        scene = replace(scene, formulations=tuple(formulations))
    if args.modes:
        scene = replace(scene, modes=replace(scene.modes, inplane=args.modes))
    models = scene.models()
    return {
        "models": models,
        "scene": scene,
        "unit_values": {key: scene.start_values_for(model) for key, model in models.items()},
        "stop_time": scene.stop_time,
        "output_interval": scene.output_interval,
    }


def build(found: dict[str, Any]) -> dict[str, Any]:
    """The units of the sweep's models (from the cache when built before)."""
    from fmubeam.fmu import build_fmu
    from fmubeam.studies.batch import build_units

    scene = found["scene"]
    if scene is None:
        return build_units([], models=found["models"])
    return {key: build_fmu(model, solver=scene.solver) for key, model in found["models"].items()}


@command(
    "sweep",
    "run units over a grid of parameters and formulations",
    arguments,
    description="Sweep parameters and formulations of a scene's units; writes sweep.csv (and "
    "sweep.parquet with pyarrow) and sweep.png to the output folder. Rerunning into the "
    "same folder resumes: finished runs are not redone. Every name and value is checked "
    "before a unit is built.",
)
def run(args: argparse.Namespace) -> int:
    from fmubeam.studies.batch import (
        OK,
        SUMMARY_NAMES,
        check_names,
        column_units,
        plot_sweep,
        sample_column,
        sweep,
    )
    from fmubeam.studies.scenes import SceneError

    grid: dict[str, list] = {}
    formulations: list[str] = []
    try:
        for name, text in args.grid:
            values = parse_values(text)
            if name == "formulation":
                formulations = [str(v) for v in values]
            elif values and isinstance(values[0], str):
                raise ValueError(f"values of {name} must be numbers, got {text!r}")
            else:
                grid[name] = values
        bounds = {name: float(value) for name, value in args.bound}
        samples = {name: [float(v) for v in parse_values(value)] for name, value in args.at}
        found = models_of(args, formulations)
        check_names(found["models"], settable=grid, recorded=[*bounds, *samples])
        plottable = [*SUMMARY_NAMES, *(sample_column(n, t) for n, ts in samples.items()
                                       for t in ts)]  # fmt: skip
        if args.plot not in (*plottable, "none"):
            raise ValueError(
                f"--plot {args.plot!r} is not a summary column; allowed: "
                f"{', '.join(plottable)} or none"
            )
    except (SceneError, ValueError) as problem:
        error("sweep", problem)
        return EXIT_USAGE
    folder = output_folder(args.output)
    units = build(found)
    folder.mkdir(parents=True, exist_ok=True)
    rows = sweep(
        units, grid, unit_values=found["unit_values"],
        stop_time=args.stop_time if args.stop_time is not None else found["stop_time"],
        output_interval=args.output_interval or found["output_interval"],
        bounds=bounds, samples=samples, time_limit=args.time_limit,
        workers=args.workers, scheduler=args.scheduler,
        chunk_size=args.chunk_size, output=folder / "sweep.csv",
        retry_failed=args.retry_failed, progress=not (args.no_progress or quiet(args)),
    )  # fmt: skip
    failed = [row for row in rows if row["status"] != OK]
    print(f"{len(rows)} runs, {len(failed)} failed: {folder / 'sweep.csv'}")
    if args.plot != "none" and grid and rows:
        figure = folder / f"sweep.{args.format}"
        path = plot_sweep(rows, x=next(iter(grid)), y=args.plot, path=figure,
                          units=column_units(units, list(rows[0])))  # fmt: skip
        print(f"plot: {path}")
    if failed:
        return report_failed(failed, list(grid), folder / "sweep.csv")
    return EXIT_OK


def report_failed(
    failed: list[dict[str, Any]], swept: list[str], table: Path, shown: int = 20
) -> int:
    """Name the failed runs on stderr (unit, swept values, reason), the first ``shown``."""
    lines = []
    for row in failed:
        values = ", ".join(f"{name} = {row[name]:g}" for name in swept if name in row)
        where = f"{row['unit']}" + (f" at {values}" if values else "")
        lines.append(f"{where}: {row['message']}")
    heading = f"{len(failed)} run(s) failed (status 'failed' in {table}):"
    return runs_failed("sweep", heading, lines, shown)
