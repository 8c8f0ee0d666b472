"""Build and run the libFuzzer harness tests/fuzz/fuzz_unit.c against a beam unit.

    python -m tests.robustness_helpers.libfuzzer --seconds 600 [--fmi-version 2 3]

builds the small beam unit (Kane's formulation, two in-plane modes, derivative code) for
each FMI version, compiles the harness with clang and -fsanitize=fuzzer,address,undefined
against the unit's sources, and runs it on a copy of the seed corpus tests/fuzz/corpus/
(new inputs go to the copy, not into the repository) for the given time. It prints the
inputs tried, the corpus size and the findings (crash-* files, sanitizer reports); exit
code 0 when there were none. ``tests/test_fuzz_readers.py`` runs it briefly in the slow
tier; docs/robustness.md records a long run.
"""

from __future__ import annotations

import argparse
import re
import shutil
import subprocess
import sys
import tempfile
import zipfile
from dataclasses import dataclass
from pathlib import Path

FUZZ = Path(__file__).resolve().parent.parent / "fuzz"
HARNESS = FUZZ / "fuzz_unit.c"
CORPUS = FUZZ / "corpus"
SANITIZERS = "-fsanitize=fuzzer,address,undefined"


@dataclass
class FuzzRun:
    """What one run of the harness did."""

    fmi_version: int
    inputs: int  # inputs executed (libFuzzer's count)
    corpus: int  # inputs in the corpus at the end (seeds and what coverage added)
    findings: list[str]  # crash / leak / timeout files and sanitizer reports
    output: str  # libFuzzer's log (stderr)


def fuzzer_runtime_missing(clang: str = "clang") -> str | None:
    """Why the harness cannot be built here (no clang, no libFuzzer runtime), or None."""
    if shutil.which(clang) is None:
        return f"{clang} is not installed (apt-get install clang)"
    with tempfile.TemporaryDirectory() as folder:
        source = Path(folder, "probe.c")
        source.write_text(
            "#include <stddef.h>\n#include <stdint.h>\n"
            "int LLVMFuzzerTestOneInput(const uint8_t *d, size_t n) { return 0; }\n"
        )
        done = subprocess.run(
            [clang, SANITIZERS, str(source), "-o", str(Path(folder, "probe"))],
            capture_output=True,
            text=True,
        )
        if done.returncode != 0:
            return f"{clang} has no libFuzzer/sanitizer runtime: {done.stderr.strip()[-300:]}"
    return None


def unit_sources(fmi_version: int, folder: Path, cache_dir: Path | None = None) -> Path:
    """The C sources of the fuzzed unit, extracted into ``folder``."""
    from fmubeam.fmu import build_fmu
    from fmubeam.fmu.solver import SolverMethod, SolverSettings
    from fmubeam.model.assembly import build_model
    from fmubeam.model.modes import Modes

    model = build_model("kane", modes=Modes(inplane=2))
    path = build_fmu(
        model,
        cache_dir=cache_dir,
        solver=SolverSettings(method=SolverMethod.RADAU5),
        derivatives=True,
        fmi_version=fmi_version,
    )
    with zipfile.ZipFile(path) as archive:
        archive.extractall(folder)
    return folder / "sources"


def build_harness(fmi_version: int, folder: Path, cache_dir: Path | None = None) -> Path:
    """The fuzzer binary for one FMI version, built in ``folder``."""
    from fmubeam.fmu.build import fmi_headers_dir

    sources = unit_sources(fmi_version, folder / f"unit{fmi_version}", cache_dir)
    binary = folder / f"fuzz_fmi{fmi_version}"
    subprocess.run(
        ["clang", "-g", "-O1", SANITIZERS, "-fno-sanitize-recover=undefined",
         f"-DFUZZ_FMI_VERSION={fmi_version}", f"-I{fmi_headers_dir()}", f"-I{sources}",
         str(HARNESS), str(sources / "model_equations.c"), "-lm", "-o", str(binary)],
        check=True, capture_output=True, text=True,
    )  # fmt: skip
    return binary


def run_harness(binary: Path, fmi_version: int, seconds: int, work: Path) -> FuzzRun:
    """Run ``binary`` for ``seconds`` on a copy of the seed corpus, in ``work``."""
    corpus = work / f"corpus{fmi_version}"
    shutil.copytree(CORPUS, corpus, dirs_exist_ok=True)
    artifacts = work / f"findings{fmi_version}"
    artifacts.mkdir(exist_ok=True)
    done = subprocess.run(
        [str(binary), str(corpus), f"-max_total_time={seconds}", "-timeout=20",
         "-rss_limit_mb=2048", "-max_len=65536", "-print_final_stats=1",
         f"-artifact_prefix={artifacts}/"],
        capture_output=True, text=True, timeout=seconds + 300,
    )  # fmt: skip
    log = done.stderr
    executed = re.findall(r"stat::number_of_executed_units:\s*(\d+)", log)
    findings = sorted(p.name for p in artifacts.iterdir())
    findings += re.findall(r"(ERROR: \w+Sanitizer[^\n]*|runtime error:[^\n]*)", log)
    if done.returncode != 0 and not findings:
        findings.append(f"the fuzzer exited with {done.returncode}")
    return FuzzRun(
        fmi_version,
        int(executed[-1]) if executed else 0,
        sum(1 for p in corpus.iterdir() if p.is_file()),
        findings,
        log,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--seconds", type=int, default=60, help="per FMI version")
    parser.add_argument("--fmi-version", type=int, nargs="+", default=[2, 3], choices=(2, 3))
    args = parser.parse_args(argv)
    missing = fuzzer_runtime_missing()
    if missing:
        print(f"cannot fuzz: {missing}", file=sys.stderr)
        return 2
    failed = 0
    with tempfile.TemporaryDirectory(prefix="fmubeam-fuzz-") as folder:
        for version in args.fmi_version:
            binary = build_harness(version, Path(folder))
            run = run_harness(binary, version, args.seconds, Path(folder))
            print(f"FMI {version}.0: {run.inputs} inputs in {args.seconds} s, corpus "
                  f"{run.corpus}, findings: {run.findings or 0}")  # fmt: skip
            failed += bool(run.findings)
            if run.findings:
                print(run.output[-8000:], file=sys.stderr)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
