"""The benchmarks' entry point: every benchmark listed, results untracked unless asked,
every result file stamped with commit, machine, load and date."""

from __future__ import annotations

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent


def test_the_entry_point_lists_every_benchmark() -> None:
    listed = subprocess.run(
        [sys.executable, "-m", "benchmarks"], cwd=ROOT, capture_output=True, text=True, check=True
    ).stdout
    names = {line.split()[0] for line in listed.split("benchmarks:\n", 1)[1].splitlines()}
    scripts = {p.stem for p in (ROOT / "benchmarks").glob("*.py")} - {
        "common", "outputs", "__init__", "__main__"
    }  # fmt: skip
    assert scripts <= names and "peer_codes.exudyn_ancf" in names


def test_results_are_untracked_by_default_and_every_file_is_stamped(tmp_path: Path) -> None:
    from benchmarks import outputs

    assert outputs.RESULTS_DIR == outputs.UNTRACKED_RESULTS  # nothing tracked rewritten
    table, notes, figure = tmp_path / "t.csv", tmp_path / "t.md", tmp_path / "t.png"
    table.write_text("a,b\n1,2\n")
    notes.write_text("# Title\n")
    figure.write_bytes(b"\x89PNG")
    values = outputs.stamp("python -m benchmarks x")
    assert set(values) >= {"commit", "machine", "load", "date"} and values["commit"]
    outputs.stamp_files([table, notes, figure], values)
    outputs.stamp_files([table, notes], values)  # stamped once only
    assert table.read_text().count("# measured at commit") == 1
    assert notes.read_text().startswith(f"<!-- {outputs.stamp_line(values)} -->\n# Title")
    with table.open() as handle:
        assert outputs.csv_rows(handle) == [{"a": "1", "b": "2"}]
    stamps = json.loads((tmp_path / outputs.STAMPS_FILE).read_text())
    assert set(stamps) == {"t.csv", "t.md", "t.png"} and stamps["t.png"] == values


def test_the_3d_table_gives_each_unit_the_error_of_its_model_and_its_cost() -> None:
    """One short case, one formulation: the compiled unit (Radau5 at 1e-6) and its model
    (IDAS at 1e-10) are the same equations, so their errors against the rod differ by no
    more than the unit's solver error, a small multiple of 1e-6 of the peak deflection."""
    from benchmarks.response_3d import model_run, table, unit_run
    from fmubeam.model.modes import Modes
    from fmubeam.studies.reference import motions
    from fmubeam.studies.reference.rod_run import simulate_rod

    rod = motions.rigid_section(motions.KANE)
    case = motions.Case3d("short roll", rod, motions.ROLLING_SPINUP, 1.0, torsion=False)
    truth = simulate_rod(
        case.rod, case.motion.rates(), t_end=1.0, n_elements=4, dt=0.01,
        output_interval=motions.OUTPUT_INTERVAL,
    )  # fmt: skip
    truth.error = {name: 0.0 for name in ("tip_u", "tip_v", "tip_w", "tip_twist")}
    model = case.model("kane", Modes(2, 2, 1))
    model_result, unit_result = model_run(model, case, truth), unit_run(model, case, truth)
    assert set(model_result.errors) == set(unit_result.errors) == {"tip.u", "tip.v", "tip.w"}
    assert unit_result.solver and unit_result.cpu > 0
    peak = max(float(np.max(np.abs(truth.tip_v))), float(np.max(np.abs(truth.tip_w))))
    for name, error in model_result.errors.items():
        assert 0 < error < peak and abs(unit_result.errors[name] - error) <= 1e-4 * peak
    lines = table({case.name: case}, {case.name: truth}, ["kane"], [[model_result]],
                  [[unit_result]], (1.0, 1.0))  # fmt: skip
    number = r"\d\.\de[+-]\d\d"
    rows = [line for line in lines if line.startswith("| kane |")]
    assert re.fullmatch(rf"\| kane \| {number} / {number} / {number} / — \(\d+\.\d s\) \|", rows[0])
    assert re.fullmatch(rf"\| kane \| {number} / {number} / {number} / —, [\d.]+ ms \|", rows[1])
    assert f"every unit chose {unit_result.solver}" in "\n".join(lines)


def test_a_3d_table_cell_says_why_a_unit_was_not_built(monkeypatch) -> None:
    from benchmarks.response_3d import unit_run
    from fmubeam.model.modes import Modes
    from fmubeam.studies.reference import motions

    case = motions.Case3d(
        "short roll", motions.rigid_section(motions.KANE), motions.ROLLING_SPINUP, 1.0
    )
    monkeypatch.setenv("FMUBEAM_BUILD_MINUTES", "1e-9")  # every build is too large
    run = unit_run(case.model("kane", Modes(1, 1, 1)), case, truth=None)
    assert run.failure.startswith("not built (BuildTooLargeError: ") and "|" not in run.failure
    assert run.text() == run.failure
