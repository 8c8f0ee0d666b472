"""Where the benchmarks write, and the stamp every result file gets.

A benchmark writes its tables, figures and data into :data:`RESULTS_DIR`: by default an
untracked folder, ``out/benchmarks/`` of the repository, so that a run rewrites nothing
git tracks; ``python -m benchmarks NAME --update-results`` makes it ``benchmarks/results/``
(and :data:`DOCS_DIR` ``docs/``, :data:`DATA_DIR` the package's reference data), the
tracked files the documentation quotes; ``--results DIR`` any other folder. The entry
point (:mod:`benchmarks.__main__`) sets these through environment variables before the
benchmark is imported, and afterwards stamps each file the run wrote (:func:`stamp_files`)
with the commit measured, the machine, its load and the date.
"""

from __future__ import annotations

import datetime
import json
import os
import platform
import subprocess
from pathlib import Path

BENCHMARKS_DIR = Path(__file__).resolve().parent
ROOT = BENCHMARKS_DIR.parent
TRACKED_RESULTS = BENCHMARKS_DIR / "results"
UNTRACKED_RESULTS = ROOT / "out" / "benchmarks"
RESULTS_ENV = "FMUBEAM_BENCHMARK_RESULTS"  # set by the entry point: the results folder
UPDATE_ENV = "FMUBEAM_BENCHMARK_UPDATE"  # "1": rewrite the tracked results, docs and data

UPDATING = os.environ.get(UPDATE_ENV) == "1"
RESULTS_DIR = Path(
    os.environ.get(RESULTS_ENV) or (TRACKED_RESULTS if UPDATING else UNTRACKED_RESULTS)
)
DOCS_DIR = ROOT / "docs" if UPDATING else RESULTS_DIR / "docs"
DATA_DIR = ROOT / "fmubeam" / "studies" / "reference" / "data" if UPDATING else RESULTS_DIR / "data"
STAMPS_FILE = "stamps.json"  # in the results folder: every file's stamp, by name


def source(name: str) -> Path:
    """An input a benchmark reads from an earlier run: the results folder's file, else the
    tracked one."""
    mine = RESULTS_DIR / name
    return mine if mine.exists() else TRACKED_RESULTS / name


def _git(*arguments: str) -> str:
    try:
        done = subprocess.run(
            ["git", "-C", str(ROOT), *arguments], capture_output=True, text=True, timeout=10
        )
    except (OSError, subprocess.TimeoutExpired):
        return ""
    return done.stdout.strip() if done.returncode == 0 else ""


def machine() -> str:
    """The CPU model and the number of cores, e.g. ``AMD EPYC 7B13, 2 cores``."""
    model = platform.processor() or platform.machine()
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                model = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    return f"{model}, {os.cpu_count()} cores"


def stamp(command: str = "") -> dict[str, str]:
    """What a result was measured on: commit (with ``+dirty`` for uncommitted changes),
    machine, load (1, 5 and 15 minute averages) and UTC date."""
    commit = _git("rev-parse", "--short=12", "HEAD") or "unknown"
    if _git("status", "--porcelain", "--untracked-files=no"):
        commit += "+dirty"
    try:
        load = " ".join(f"{value:.2f}" for value in os.getloadavg())
    except OSError:
        load = "unknown"
    return {
        "commit": commit,
        "machine": machine(),
        "load": load,
        "date": datetime.datetime.now(datetime.UTC).strftime("%Y-%m-%d %H:%M UTC"),
        "command": command,
    }


def stamp_line(values: dict[str, str]) -> str:
    return (
        f"measured at commit {values['commit']} on {values['machine']}, load "
        f"{values['load']}, {values['date']}"
        + (f": {values['command']}" if values.get("command") else "")
    )


def stamp_files(paths: list[Path], values: dict[str, str]) -> None:
    """Stamp the files a run wrote: a first comment line in Markdown (``<!-- -->``) and
    CSV (``# ``, which readers skip with :func:`csv_rows`), a ``stamp`` key in a JSON
    object, and every file's stamp in ``stamps.json`` of its folder (figures, data)."""
    by_folder: dict[Path, dict[str, dict[str, str]]] = {}
    for path in paths:
        if path.name == STAMPS_FILE:
            continue
        line = stamp_line(values)
        if path.suffix == ".md":
            text = path.read_text(encoding="utf-8")
            if not text.startswith("<!-- measured at"):
                path.write_text(f"<!-- {line} -->\n{text}", encoding="utf-8")
        elif path.suffix == ".csv":
            text = path.read_text(encoding="utf-8")
            if not text.startswith("# measured at"):
                path.write_text(f"# {line}\n{text}", encoding="utf-8")
        elif path.suffix == ".json":
            data = json.loads(path.read_text(encoding="utf-8"))
            if isinstance(data, dict):
                data["stamp"] = values
                path.write_text(json.dumps(data, indent=1) + "\n", encoding="utf-8")
        by_folder.setdefault(path.parent, {})[path.name] = values
    for folder, stamps in by_folder.items():
        index = folder / STAMPS_FILE
        known = json.loads(index.read_text(encoding="utf-8")) if index.exists() else {}
        known.update(stamps)
        index.write_text(json.dumps(dict(sorted(known.items())), indent=1) + "\n")


def csv_rows(handle) -> list[dict[str, str]]:
    """The rows of a result CSV (its stamp line skipped), as ``csv.DictReader`` gives them."""
    import csv

    return list(csv.DictReader(line for line in handle if not line.startswith("#")))
