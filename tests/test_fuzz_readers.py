"""The unit's readers of outside bytes, fuzzed with libFuzzer under AddressSanitizer and
UndefinedBehaviorSanitizer (docs/robustness.md, F32): resources/start_values.txt and the
serialized FMU state, FMI 2.0 and 3.0 (tests/fuzz/fuzz_unit.c, driven by
tests/robustness_helpers/libfuzzer.py; a long run is recorded in docs/robustness.md)."""

from __future__ import annotations

import os
from pathlib import Path

import pytest

from tests.robustness_helpers.libfuzzer import (
    CORPUS,
    build_harness,
    fuzzer_runtime_missing,
    run_harness,
)

SECONDS = 20  # per FMI version: about 10 000 to 20 000 inputs on 2 cores

MISSING = fuzzer_runtime_missing()


@pytest.mark.slow
@pytest.mark.skipif(MISSING is not None, reason=f"cannot build the fuzz harness: {MISSING}")
@pytest.mark.parametrize("fmi_version", [2, 3])
def test_start_values_and_state_readers_survive_fuzzing(
    fmi_version: int, fmu_cache_dir: Path, tmp_path: Path
) -> None:
    cache = Path(os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir)
    binary = build_harness(fmi_version, tmp_path, cache)
    run = run_harness(binary, fmi_version, SECONDS, tmp_path)
    assert run.findings == [], run.output[-6000:]
    # every seed was run and the fuzzer went well beyond them
    seeds = sum(1 for p in CORPUS.iterdir() if p.is_file())
    assert run.inputs > 50 * seeds and run.corpus >= seeds
