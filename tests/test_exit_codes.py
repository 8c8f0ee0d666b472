"""Exit codes that mean something and checks before expensive work (docs/robustness.md,
section 2): a sweep with a failed run exits 3 and names it; bad outputs, options that do
nothing and values outside a variable's range exit 2 before anything is built."""

from __future__ import annotations

import csv
import os
from pathlib import Path

import pytest

from fmubeam.cli import EXIT_RUNS_FAILED, EXIT_USAGE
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


@pytest.mark.parametrize(
    "command",
    [
        ["build", "kane_spinup"],
        ["simulate", "kane_spinup"],
        ["sweep", "--grid", "spinup.Omega_s=2,4", "--modes", "2"],
        ["linearize", "kane_spinup"],
        ["demo"],
    ],
    ids=lambda words: words[0],
)
def test_an_output_folder_that_cannot_be_written_exits_2_before_any_build(
    command: list[str], monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    from fmubeam.fmu import build as fmu_build

    def no_build(*args: object, **kwargs: object) -> None:
        raise AssertionError("a unit was built before the output folder was checked")

    monkeypatch.setattr(fmu_build, "build_fmu", no_build)
    monkeypatch.setattr("fmubeam.fmu.build_fmu", no_build)
    assert fmubeam(["-q", *command, "-o", "/proc/nope"]) == EXIT_USAGE
    assert "output folder /proc/nope cannot be written" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("option", "instead"),
    [(["--formulation", "kane"], "--grid formulation=KEYS"), (["--beam", "wu1992"], "[beam]")],
)
def test_sweep_options_that_do_nothing_with_a_scene_exit_2(
    option: list[str], instead: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    output = tmp_path / "out"
    assert fmubeam(["-q", "sweep", "kane_spinup", *option, "-o", str(output)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert f"{option[0]} {option[1]} describes the unit when no scene is given" in err
    assert instead in err and not output.exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["build", "kane_spinup", "--case", "kane1987_Omega4"], "--case kane1987_Omega4 chooses"),
        (["linearize", "kane_spinup", "--branches", "2"], "--branches chooses the curves"),
        (["linearize", "kane_spinup", "--campbell", "0:2:1", "--modes", "3"], "--modes (an"),
        (["optimize", "kane_free_hub", "--residual-bound", "1"], "--residual-bound bounds"),
        (["optimize", "kane_free_hub", "--replay-on", "likins", "--no-replay"], "not both"),
    ],
    ids=["build --case", "linearize --branches", "campbell --modes", "optimize bound",
         "optimize replay"],
)  # fmt: skip
def test_options_that_do_nothing_here_exit_2_with_the_reason(
    argv: list[str], message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    output = tmp_path / "out"
    assert fmubeam(["-q", *argv, "-o", str(output)]) == EXIT_USAGE
    assert message in capsys.readouterr().err and not output.exists()


@pytest.mark.parametrize(
    ("grid", "message"),
    [
        ("spinup.T_s=5,-1", "value -1 for spinup.T_s is outside its declared range (0, inf]"),
        ("beam.L=0", "value 0 for beam.L is outside its declared range (0, inf]"),
        ("solver.rtol=2", "solver.rtol = 2.0 is above its maximum 1"),
    ],
)
def test_swept_values_outside_the_declared_range_exit_2_before_any_build(
    grid: str, message: str, tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    output = tmp_path / "out"
    assert fmubeam(["-q", "sweep", "--grid", grid, "--modes", "2", "-o", str(output)]) == 2
    assert message in capsys.readouterr().err and not output.exists()


def test_scene_values_outside_the_declared_range_are_a_scene_error(
    tmp_path: Path, capsys: pytest.CaptureFixture[str]
) -> None:
    scene = tmp_path / "scene.toml"
    scene.write_text(
        'formulation = "kane"\n[beam]\npreset = "kane1987"\n[hub]\nkind = "spinup"\n'
        "Omega_s = 4.0\nT_s = 5.0\n[modes]\ninplane = 2\n"
        '[simulation.parameters]\n"beam.EI" = -3.0\n'
    )
    output = tmp_path / "out"
    assert fmubeam(["-q", "simulate", str(scene), "-o", str(output)]) == EXIT_USAGE
    err = capsys.readouterr().err
    assert "simulation.parameters.beam.EI: value -3 for beam.EI is outside" in err
    assert not output.exists()


def test_fmi3_and_fmi2_builds_into_one_folder_keep_both_units(cache: Path, tmp_path: Path) -> None:
    import fmpy

    scene = tmp_path / "small.toml"
    scene.write_text(
        'name = "small"\nformulation = "kane"\n[beam]\npreset = "kane1987"\n[hub]\n'
        'kind = "constant"\nOmega = 2.0\n[modes]\ninplane = 1\n'
    )
    assert fmubeam(["-q", "build", str(scene), "--fmi-version", "3", "-o", str(tmp_path)]) == 0
    assert fmubeam(["-q", "build", str(scene), "-o", str(tmp_path)]) == 0
    versions = {
        path.name: fmpy.read_model_description(str(path)).fmiVersion
        for path in tmp_path.glob("*.fmu")
    }
    assert versions == {"small_kane.fmu": "2.0", "small_kane_fmi3.fmu": "3.0"}


def test_validation_with_a_failed_run_exits_3_and_lists_it(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys: pytest.CaptureFixture[str]
) -> None:
    """The study's own runs are minutes long: its result is replaced by one with a failed
    run (as the full study has, docs/validation.md) to check what the command does."""
    from types import SimpleNamespace

    import fmubeam.studies.validation as validation

    failure = "kane_6 hanagud_sarkar: Radau5: more than solver.max_steps steps"
    monkeypatch.setattr(validation, "run_study", lambda settings, **_: SimpleNamespace(
        failures=[failure]))  # fmt: skip
    formats: list[str] = []

    def write_report(study, output, command, figure_format):
        formats.append(figure_format)
        return output

    monkeypatch.setattr(validation, "write_report", write_report)
    argv = ["-q", "validate-formulations", "--quick", "-o", str(tmp_path), "--format", "pdf"]
    assert fmubeam(argv) == EXIT_RUNS_FAILED
    err = capsys.readouterr().err
    assert "1 run(s) failed" in err and failure in err
    assert formats == ["pdf"]  # the figures in the format asked for
