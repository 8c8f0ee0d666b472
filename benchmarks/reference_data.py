"""Regenerate the converged reference data shipped in fmubeam/studies/reference/data/.

For every case of :data:`fmubeam.studies.reference.converged.CASES` it runs
:func:`fmubeam.studies.reference.refinement_study` (meshes of 16, 32, 64 and 128 elements at
dt = 0.01 s; steps 0.04, 0.02 and 0.01 s on 128 elements; Radau IIA of order 5), prints
every run as it finishes, writes ``<case>.npz`` and ends with the table of estimated
errors published in docs/reference.md. About 2.5 minutes of CPU per case.

    python -m benchmarks reference_data [--cases kane_4 wu_haug_10] [--output DIR]
"""

from __future__ import annotations

import argparse
import datetime
import importlib.metadata
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

from benchmarks.outputs import DATA_DIR as OUTPUT_DATA_DIR
from fmubeam.studies.reference import converged, refinement_study
from fmubeam.studies.reference.converged import (
    CASES,
    converged_case,
    read_converged,
    save_converged,
)

DATA_DIR = Path(converged.__file__).resolve().parent / converged.DATA_FOLDER
ELEMENTS = (16, 32, 64, 128)
DT = 0.01
TIME_LEVELS = 3
NEWTON_TOLERANCE = 1e-12


def provenance(command: str) -> dict[str, str]:
    try:
        version = importlib.metadata.version("fmubeam")
    except importlib.metadata.PackageNotFoundError:
        version = "unknown"
    load = ", ".join(f"{value:.1f}" for value in os.getloadavg())
    git = ["git", "-C", str(Path(__file__).resolve().parents[1])]
    try:
        commit = subprocess.run(
            [*git, "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        changed = subprocess.run(
            [
                *git,
                "status",
                "--porcelain",
                "--untracked-files=no",
                "--",
                "fmubeam",
                f":!{DATA_DIR}",
            ],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        source = f"{commit}{' with uncommitted changes' if changed else ''}"
    except (OSError, subprocess.CalledProcessError):
        source = "unknown"
    return {
        "fmubeam_version": version,
        "source_commit": source,
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "machine": f"{os.cpu_count()} cores, {platform.machine()}, {platform.system()}, "
        f"Python {platform.python_version()}, load average at the end {load}",
        "command": command,
    }


def table_row(case: str, path: Path) -> str:
    """A markdown row: the stored case with its errors, orders and CPU time."""
    result = read_converged(path)
    estimate = result.error
    space, step = estimate.space, estimate.time

    def order(value: float | None) -> str:
        return "—" if value is None else f"{value:.1f}"

    return (
        f"| {case} | {result.peak_tip_v()[0]:+.7f} | {estimate.error['tip_v']:.1e} | "
        f"{estimate.error['tip_u']:.1e} | {space.error['tip_v']:.1e} "
        f"(p = {order(space.observed_order['tip_v'])}) | {step.error['tip_v']:.1e} "
        f"(p = {order(step.observed_order['tip_v'])}) | {estimate.error['theta']:.1e} | "
        f"{estimate.error['omega']:.1e} | {estimate.error['torque']:.1e} | "
        f"{estimate.cpu_time:.0f} |"
    )


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--cases", nargs="+", default=list(CASES), help="case names")
    parser.add_argument(
        "--output",
        type=Path,
        default=OUTPUT_DATA_DIR,
        help="directory of the .npz (default: the package's data with --update-results)",
    )
    arguments = parser.parse_args()
    for case in arguments.cases:
        converged_case(case)  # unknown names fail before any run
    command = "python -m benchmarks reference_data " + " ".join(sys.argv[1:])
    paths = {}
    for case in arguments.cases:
        spec = CASES[case]
        print(f"{case}: {spec.title}", flush=True)
        started = time.perf_counter()
        result = refinement_study(
            spec.beam,
            spec.hub,
            elements=ELEMENTS,
            dt=DT,
            time_levels=TIME_LEVELS,
            newton_tolerance=NEWTON_TOLERANCE,
            progress=lambda line: print("   ", line, flush=True),
            **spec.simulate_options(),
        )
        paths[case] = save_converged(result, case, arguments.output, provenance(command))
        errors = result.error.error
        print(
            f"    estimated error: tip v {errors['tip_v']:.2e} m, tip u {errors['tip_u']:.2e} m"
            f" ({time.perf_counter() - started:.0f} s) -> {paths[case]}",
            flush=True,
        )
    print(
        "\n| case | peak tip v (m) | error tip v (m) | error tip u (m) | space part, tip v | "
        "time part, tip v | error θ (rad) | error ω (rad/s) | error torque (N·m) | CPU (s) |"
    )
    print("|---|---:|---:|---:|---:|---:|---:|---:|---:|---:|")
    for case, path in paths.items():
        print(table_row(case, path))


if __name__ == "__main__":
    main()
