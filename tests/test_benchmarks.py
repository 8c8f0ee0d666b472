"""The benchmarks' entry point: every benchmark listed, results untracked unless asked,
every result file stamped with commit, machine, load and date."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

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
