"""What a unit's build costs against the instruction count of its equations.

    python -m benchmarks build_cost                 # the table below, about 25 min of CPU
    python -m benchmarks build_cost --quick         # up to 12 modes, about 5 min of CPU
    python -m benchmarks build_cost --fit-only      # refit results/build_cost.csv

Each row is measured in a fresh process: the instructions that fmubeam.fmu.cost counts,
the CPU time and peak memory of generating the unit's sources (generate_unit_sources:
CasADi's code generator, sparsity, description), and the CPU time and peak memory of
compiling the generated equations alone with the unit's flags (the wrapper compiles
alongside in a fraction of that). Rows already in the CSV file are kept, so an
interrupted run resumes. The fit, per quantity, over the rows with at least 5000
instructions (below, fixed costs dominate), is a power law with the exponent of a
least-squares line in log-log space, raised to the upper envelope of the rows; it prints
the constants fmubeam/fmu/cost.py uses and each row's measurement against its estimate.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from benchmarks.outputs import RESULTS_DIR, ROOT, csv_rows

RESULTS = RESULTS_DIR  # benchmarks.outputs: untracked unless --update-results
CSV = RESULTS / "build_cost.csv"
QUICK = [("kane", n) for n in (2, 4, 8, 12)] + [("nonlinear", n) for n in (4, 8, 10, 12)]
FULL = QUICK + [("kane", n) for n in (16, 20, 24, 30, 40)]
GENERATION_ONLY = [("nonlinear", n) for n in (16, 20, 24, 32, 40)]  # compiling takes hours
COLUMNS = ["formulation", "modes", "instructions", "generation_cpu_s", "generation_peak_mb",
           "compile_cpu_s", "compile_peak_mb", "source_mb", "load"]  # fmt: skip
FIT_FROM = 5000


def measure(formulation: str, modes: int, compile_it: bool) -> dict:
    """One row, in this process (run it in a fresh one)."""
    from fmubeam.fmu.build import generate_unit_sources
    from fmubeam.fmu.codegen import EQUATIONS_NAME
    from fmubeam.fmu.cost import instruction_count
    from fmubeam.model.assembly import build_model
    from fmubeam.model.modes import Modes

    model = build_model(formulation, "kane1987", modes=Modes(inplane=modes))
    row: dict = {"formulation": formulation, "modes": modes,
                 "instructions": instruction_count(model)}  # fmt: skip
    started = time.process_time()
    sources = generate_unit_sources(model)
    row["generation_cpu_s"] = round(time.process_time() - started, 3)
    row["generation_peak_mb"] = round(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024)
    row["source_mb"] = round(len(sources.files[f"{EQUATIONS_NAME}.c"]) / 1e6, 3)
    row["compile_cpu_s"] = row["compile_peak_mb"] = ""
    if compile_it:
        row["compile_cpu_s"], row["compile_peak_mb"] = compile_cost(sources.files)
    row["load"] = round(os.getloadavg()[0], 1)
    return row


def compile_cost(files: dict[str, str]) -> tuple[float, float]:
    """CPU seconds and peak MB of gcc compiling the generated equations, measured by GNU
    time (the compiler's own processes, not the fork of this interpreter)."""
    from fmubeam.fmu.build import COMPILE_FLAGS, fmi_headers_dir
    from fmubeam.fmu.codegen import EQUATIONS_NAME

    with tempfile.TemporaryDirectory() as folder:
        for name, text in files.items():
            Path(folder, name).write_text(text)
        command = ["/usr/bin/time", "-f", "%U %S %M", "gcc", *COMPILE_FLAGS,
                   f"-I{fmi_headers_dir()}", f"-I{folder}", "-c",
                   f"{folder}/{EQUATIONS_NAME}.c", "-o", f"{folder}/equations.o"]  # fmt: skip
        done = subprocess.run(command, check=True, capture_output=True, text=True)
    user, system, kilobytes = done.stderr.split()[-3:]
    return round(float(user) + float(system), 2), round(int(kilobytes) / 1024)


def fit(rows: list[dict], column: str, base: float = 0.0) -> tuple[float, float]:
    """(a, b) of column - base <= a * (instructions / 1e4) ** b: the exponent b of a
    least-squares line in log-log space, a raised until no row is above (an upper
    envelope: a limit must not let a build through that takes longer)."""
    points = [(r["instructions"] / 1e4, float(r[column]) - base) for r in rows
              if r[column] != "" and r["instructions"] >= FIT_FROM]  # fmt: skip
    x = np.log([p[0] for p in points])
    y = np.log([p[1] for p in points])
    b, _ = np.polyfit(x, y, 1)
    return float(np.exp(np.max(y - b * x))), float(b)


def read_rows() -> list[dict]:
    if not CSV.exists():
        return []
    with CSV.open(newline="") as handle:
        rows = list(csv_rows(handle))
    for row in rows:
        row["modes"], row["instructions"] = int(row["modes"]), int(row["instructions"])
    return rows


def report(rows: list[dict]) -> None:
    base = min(float(r["generation_peak_mb"]) for r in rows)
    laws = {
        "GENERATION_SECONDS": fit(rows, "generation_cpu_s"),
        "GENERATION_MEGABYTES": fit(rows, "generation_peak_mb", base),
        "COMPILE_SECONDS": fit(rows, "compile_cpu_s"),
        "COMPILE_MEGABYTES": fit(rows, "compile_peak_mb"),
    }
    print(f"GENERATION_BASE_MEGABYTES = {base:.0f}")
    for name, (a, b) in laws.items():
        print(f"{name} = ({a:.3g}, {b:.3g})")
    print(
        "\nformulation modes instructions | measured / estimated: generation s, MB; compile s, MB"
    )
    for r in sorted(rows, key=lambda r: r["instructions"]):
        scale = r["instructions"] / 1e4
        law = {name: a * scale**b for name, (a, b) in laws.items()}
        estimates = {
            "generation_cpu_s": law["GENERATION_SECONDS"],
            "generation_peak_mb": base + law["GENERATION_MEGABYTES"],
            "compile_cpu_s": law["COMPILE_SECONDS"],
            "compile_peak_mb": law["COMPILE_MEGABYTES"],
        }
        ratios = " ".join(
            f"{float(r[c]):9.4g}/{e:<9.4g}" if r[c] != "" else " " * 19
            for c, e in estimates.items()
        )
        print(f"{r['formulation']:>11} {r['modes']:5d} {r['instructions']:12d} | {ratios}")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="up to 12 modes")
    parser.add_argument("--fit-only", action="store_true", help="refit the stored rows")
    parser.add_argument("--row", nargs=3, metavar=("FORMULATION", "MODES", "COMPILE"),
                        help=argparse.SUPPRESS)  # fmt: skip
    args = parser.parse_args()
    if args.row:
        print(json.dumps(measure(args.row[0], int(args.row[1]), args.row[2] == "1")))
        return
    RESULTS.mkdir(exist_ok=True)
    rows = read_rows()
    if not args.fit_only:
        done = {(r["formulation"], r["modes"]) for r in rows}
        plan = [(f, n, True) for f, n in (QUICK if args.quick else FULL)]
        plan += [] if args.quick else [(f, n, False) for f, n in GENERATION_ONLY]
        for formulation, modes, compile_it in plan:
            if (formulation, modes) in done:
                continue
            output = subprocess.run(
                [sys.executable, "-m", "benchmarks.build_cost", "--row", formulation,
                 str(modes), str(int(compile_it))],
                check=True, capture_output=True, text=True, cwd=ROOT,
            ).stdout  # fmt: skip
            row = json.loads(output.strip().splitlines()[-1])
            print(row, flush=True)
            rows.append(row)
            new = not CSV.exists()
            with CSV.open("a", newline="") as handle:
                writer = csv.DictWriter(handle, COLUMNS)
                if new:
                    writer.writeheader()
                writer.writerow(row)
    print(f"\n{platform.platform()}, {os.cpu_count()} cores, Python {platform.python_version()}")
    report(rows)


if __name__ == "__main__":
    main()
