"""Progress and output for people and for logs: a tqdm bar on a terminal and plain lines
otherwise, tables instead of dicts, CSV headers with units and the scene's outputs only
(all on request), figures as png, svg or pdf."""

from __future__ import annotations

import csv
import io
import os
from pathlib import Path

import pytest

from fmubeam.cli import main as fmubeam
from fmubeam.cli.build import budget_table
from fmubeam.studies import progress as progress_module
from fmubeam.studies.progress import EVERY_STEP, Progress

SCENE = (
    'name = "tiny"\nformulation = "kane"\noutputs = ["tip.v"]\n[beam]\npreset = "kane1987"\n'
    '[hub]\nkind = "spinup"\nOmega_s = 4.0\nT_s = 5.0\n[modes]\ninplane = 2\n'
    "[simulation]\nstop_time = 1.0\noutput_interval = 0.1\n"
)


@pytest.fixture
def cache(fmu_cache_dir: Path, monkeypatch: pytest.MonkeyPatch) -> Path:
    folder = Path(os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir)
    monkeypatch.setenv("FMUBEAM_CACHE", str(folder))
    return folder


class Terminal(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_plain_lines_when_not_a_terminal(monkeypatch: pytest.MonkeyPatch) -> None:
    log = io.StringIO()
    monkeypatch.setattr(progress_module.sys, "stderr", log)
    few = Progress(3, what="build", unit="unit")
    for name in ("a", "b", "c"):
        few(f"building {name}")
    few.done()
    lines = log.getvalue().splitlines()
    assert "\r" not in log.getvalue() and len(lines) == 3
    assert lines[0].startswith("build: [1/3 units,") and lines[-1].endswith("building c")
    log.truncate(0), log.seek(0)
    many = Progress(10 * EVERY_STEP, what="sweep", unit="run")
    for _ in range(10 * EVERY_STEP):
        many.update(1, failed=0)
    # one line per tenth (the first step begins the first tenth), not 1000 lines
    assert 10 <= len(log.getvalue().splitlines()) <= 11 and "\r" not in log.getvalue()
    assert log.getvalue().splitlines()[-1].startswith("sweep: [1000/1000 runs, failed 0,")


def test_a_bar_on_a_terminal_and_nothing_when_disabled(monkeypatch: pytest.MonkeyPatch) -> None:
    terminal = Terminal()
    monkeypatch.setattr(progress_module.sys, "stderr", terminal)
    bar = Progress(4, what="campbell", unit="point")
    for _ in range(4):
        bar("kane at 2 rad/s")
    bar.done()
    assert "\r" in terminal.getvalue() and "4/4" in terminal.getvalue()
    terminal.truncate(0), terminal.seek(0)
    silent = Progress(4, enabled=False)
    silent("nothing")
    silent.done()
    assert terminal.getvalue() == ""


def test_the_error_budget_choice_is_a_table_not_a_dict() -> None:
    choice = {
        "formulation": "vigneron",
        "modes": {"inplane": 2, "outofplane": 0, "axial": 1},
        "solver": {"solver.method": 0, "solver.step": 0.01, "solver.substeps": 1},
        "measured_error": 7.7e-4,
    }
    text = budget_table(choice)
    assert "{" not in text and "'" not in text
    rows = {line.split("  ")[1].strip(): line for line in text.splitlines()[2:]}
    assert rows["modes"].endswith("2 in-plane, 0 out-of-plane, 1 axial")
    assert rows["solver"].endswith("RK4 fixed step (step 0.01, substeps 1)")
    assert rows["measured error [m]"].endswith("0.00077")


def test_simulate_writes_the_scene_outputs_with_units_all_on_request_and_svg_or_pdf(
    cache: Path, tmp_path: Path
) -> None:
    scene = tmp_path / "tiny.toml"
    scene.write_text(SCENE)
    out = tmp_path / "out"
    assert fmubeam(["-q", "simulate", str(scene), "-o", str(out), "--format", "svg"]) == 0
    with (out / "tiny_kane.csv").open(newline="") as handle:
        rows = list(csv.reader(handle))
    assert rows[0] == ["time [s]", "tip.v [m]"] and len(rows) == 12
    assert (out / "tiny.svg").read_text().lstrip().startswith("<?xml")
    argv = ["-q", "simulate", str(scene), "-o", str(out), "--format", "pdf", "--all-outputs"]
    assert fmubeam(argv) == 0
    with (out / "tiny_kane.csv").open(newline="") as handle:
        header = next(csv.reader(handle))
    assert header[0] == "time [s]" and "tip.v [m]" in header and "q.v[1] [m]" in header
    assert (out / "tiny.pdf").read_bytes().startswith(b"%PDF")


def test_sweep_progress_in_a_log_has_no_carriage_returns(
    cache: Path, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    argv = ["sweep", "--grid", "spinup.Omega_s=2,3", "--modes", "2", "--stop-time", "1",
            "--workers", "1", "--plot", "none", "-o", str(tmp_path)]  # fmt: skip
    assert fmubeam(argv) == 0
    first = capsys.readouterr().err
    assert "\r" not in first and "sweep: [2/2 runs, failed 0," in first
    assert fmubeam(argv) == 0  # resumed: the finished runs are read back, none is redone
    again = capsys.readouterr().err
    assert "\r" not in again and "sweep: reading the finished runs: [2/2 rows," in again


def test_format_that_does_nothing_is_refused(tmp_path: Path, capsys) -> None:
    assert fmubeam(["-q", "linearize", "kane_spinup", "--format", "svg"]) == 2
    assert "applies to the Campbell diagram only" in capsys.readouterr().err
