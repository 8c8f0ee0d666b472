"""Exit codes that mean something and checks before expensive work (docs/robustness.md,
section 2): a sweep with a failed run exits 3 and names it; bad outputs, options that do
nothing and values outside a variable's range exit 2 before anything is built."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

from fmubeam.cli import EXIT_RUNS_FAILED
from fmubeam.cli import main as fmubeam
from fmubeam.studies.batch import FAILED, OK


@pytest.fixture
def cache(fmu_cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = Path(os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir)
    monkeypatch.setenv("FMUBEAM_CACHE", str(folder))
    return folder


def test_a_sweep_with_a_failed_run_exits_3_and_names_it(
    cache: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    # kane1987 spun up to 10 rad/s in 5 s lags its tip by about 0.86 m, to 2 rad/s by about
    # 0.21 m: a bound of 0.5 m fails exactly the faster run
    status = fmubeam([
        "-q", "sweep", "--grid", "spinup.Omega_s=2,10", "--modes", "2", "--stop-time", "10",
        "--output-interval", "0.1", "--bound", "tip.v=0.5", "--workers", "1", "--plot",
        "none", "-o", str(tmp_path),
    ])  # fmt: skip
    err = capsys.readouterr().err
    assert status == EXIT_RUNS_FAILED == 3
    assert "1 run(s) failed" in err and "kane at spinup.Omega_s = 10" in err and "tip.v" in err
    with (tmp_path / "sweep.csv").open(newline="") as handle:
        rows = {row["spinup.Omega_s [rad/s]"]: row for row in csv.DictReader(handle)}
    assert rows["2.0"]["status"] == OK and rows["10.0"]["status"] == FAILED
    assert "tip.v" in rows["10.0"]["message"]
