"""The fmubeam command: help, exit codes, nothing written on a bad scene, the demo end to end."""

from __future__ import annotations

import argparse
import csv
import os
import subprocess
import sys
from pathlib import Path

import pytest

from fmubeam.cli import COMMANDS, EXIT_FAILURE, EXIT_OK, EXIT_USAGE, main, make_parser
from fmubeam.model import formulations


@pytest.fixture(scope="session")
def unit_cache(fmu_cache_dir) -> str:
    """The unit cache shared by the tests ($FMUBEAM_CACHE when set, as CI does)."""
    return os.environ.get("FMUBEAM_CACHE") or str(fmu_cache_dir)


@pytest.fixture
def cached(monkeypatch: pytest.MonkeyPatch, unit_cache: str) -> str:
    monkeypatch.setenv("FMUBEAM_CACHE", unit_cache)
    return unit_cache


@pytest.mark.parametrize("name", [None, *COMMANDS])
def test_help_of_every_subcommand(name, capsys) -> None:
    with pytest.raises(SystemExit) as exit_:
        main(["--help"] if name is None else [name, "--help"])
    assert exit_.value.code == 0
    assert "usage: fmubeam" in capsys.readouterr().out


# cosim's options name the systems and couplings its study modules offer
LIGHT_HELP = [None, *(name for name in COMMANDS if name != "cosim")]


def test_help_loads_none_of_the_numerical_layers() -> None:
    """``fmubeam --help`` and a command's ``--help`` answer at once: in a fresh interpreter
    they import neither numpy, CasADi, FMPy nor the model (before, ``--help`` imported all
    of them, about 1.2 s of CPU time)."""
    program = (
        "import sys\n"
        "from fmubeam.cli import main\n"
        "for argv in sys.argv[1:]:\n"
        "    try:\n"
        "        main(argv.split())\n"
        "    except SystemExit as exit_:\n"
        "        assert exit_.code == 0, argv\n"
        "heavy = ('numpy', 'casadi', 'fmpy', 'scipy', 'fmubeam.model', 'fmubeam.studies')\n"
        "loaded = [m for m in sys.modules if m.split('.')[0] in heavy or m.startswith(heavy)]\n"
        "print('loaded:', *sorted(loaded))\n"
    )
    words = ["--help" if name is None else f"{name} --help" for name in LIGHT_HELP]
    done = subprocess.run(
        [sys.executable, "-c", program, *words], capture_output=True, text=True, check=True
    )
    assert done.stdout.splitlines()[-1] == "loaded:"


def test_every_option_of_every_subcommand_has_help_text() -> None:
    parser = make_parser()
    (subparsers,) = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
    assert set(subparsers.choices) == set(COMMANDS)
    for name, sub in subparsers.choices.items():
        for action in sub._actions:
            if not isinstance(action, argparse._HelpAction):
                assert action.help, f"fmubeam {name}: {action.option_strings or action.dest}"


def test_default_output_folders_follow_one_convention() -> None:
    """fmus/<scene> for ``build`` (the units, beside the study scripts), out/<scene> for the
    other commands that run a scene's units, out/<command> otherwise; no command writes
    into the repository's tracked folders (docs/) unless told to."""
    expected = {
        ("demo",): "out/demo",
        ("validate-formulations",): "out/validation",
        ("sweep",): "out/sweep",
        ("cosim", "slew"): "out/cosim",
        ("optimize", "kane_free_hub"): "out/optimize",
        ("build", "kane_spinup"): None,  # fmus/<scene name>, known once the scene is read
        ("simulate", "kane_spinup"): None,
        ("linearize", "kane_spinup"): None,  # out/<scene name>/linear
    }
    parser = make_parser()
    for argv, folder in expected.items():
        output = parser.parse_args(list(argv)).output
        assert (None if output is None else Path(output)) == (folder and Path(folder)), argv
    for name, folder in (("build", "fmus/<scene name>"), ("simulate", "out/<scene name>")):
        sub = argparse.ArgumentParser()
        COMMANDS[name].arguments(sub)
        assert folder in sub.format_help().replace("\n", " ")


def test_python_dash_m_runs_the_command() -> None:
    completed = subprocess.run(
        [sys.executable, "-m", "fmubeam", "formulations"], capture_output=True, text=True
    )
    assert completed.returncode == EXIT_OK, completed.stderr
    assert "kane" in completed.stdout


def test_bad_usage_exits_with_2(capsys) -> None:
    for argv in ([], ["no-such-command"], ["build"], ["demo", "--stop-time", "soon"]):
        with pytest.raises(SystemExit) as exit_:
            main(argv)
        assert exit_.value.code == EXIT_USAGE


def test_formulations_prints_the_registry(capsys) -> None:
    assert main(["formulations"]) == EXIT_OK
    text = capsys.readouterr().out
    for key in formulations.KEYS:
        assert key in text
    assert main(["formulations", "--markdown"]) == EXIT_OK
    assert "| `kane` |" in capsys.readouterr().out


def test_info_shows_what_is_kept_and_dropped(capsys) -> None:
    argv = ["-q", "info", "kane_spinup", "--formulations", "kane", "--no-code-size"]
    assert main(argv) == EXIT_OK
    text = capsys.readouterr().out
    assert "dropped states: q.w[1]" in text
    assert "dropped inputs: hub.omega[1]" in text
    assert "fixed (numbers in the code): hub.R = 0, hub.J = 0" in text
    assert "instructions M, rhs" in text and "unpruned" in text


def test_bad_scene_exits_with_2_and_writes_nothing(tmp_path: Path, capsys) -> None:
    scene = tmp_path / "bad.toml"
    scene.write_text('formulation = "kane"\n[beam]\npreset = "kane1987"\n[hub]\nkind = "spin"\n')
    output = tmp_path / "out"
    for command in ("build", "simulate"):
        assert main(["-q", command, str(scene), "-o", str(output)]) == EXIT_USAGE
        message = capsys.readouterr().err
        assert str(scene) in message and "hub.kind" in message and "'spin'" in message
    assert main(["-q", "info", str(tmp_path / "absent.toml")]) == EXIT_USAGE
    assert not output.exists()


def test_formulation_not_in_the_scene_exits_with_2(tmp_path: Path, capsys) -> None:
    argv = ["-q", "build", "kane_free_hub", "--formulations", "likins", "-o", str(tmp_path)]
    assert main(argv) == EXIT_USAGE
    assert "likins" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []


def test_failed_work_exits_with_1(tmp_path: Path, monkeypatch, capsys) -> None:
    monkeypatch.setenv("CC", "no-such-c-compiler")
    monkeypatch.setenv("FMUBEAM_CACHE", str(tmp_path / "cache"))
    argv = ["-q", "build", "kane_spinup", "--formulations", "kane", "-o", str(tmp_path / "u")]
    assert main(argv) == EXIT_FAILURE
    assert "no-such-c-compiler" in capsys.readouterr().err


def test_build_and_simulate_write_units_csv_and_plot(tmp_path: Path, cached, capsys) -> None:
    units = tmp_path / "units"
    assert main(["-q", "build", "kane_spinup", "--formulations", "kane", "-o", str(units)]) == 0
    assert (units / "kane_spinup_kane.fmu").is_file()
    results = tmp_path / "results"
    argv = ["-q", "simulate", "kane_spinup", "--formulations", "kane", "likins"]
    assert main([*argv, "--stop-time", "2", "-o", str(results)]) == EXIT_OK
    names = sorted(p.name for p in results.iterdir())
    assert names == ["kane_spinup.png", "kane_spinup_kane.csv", "kane_spinup_likins.csv"]
    with open(results / "kane_spinup_kane.csv") as stream:
        rows = list(csv.reader(stream))
    assert rows[0][0] == "time [s]" and "tip.v [m]" in rows[0]
    assert float(rows[-1][0]) == pytest.approx(2.0)


def test_demo_end_to_end(tmp_path: Path, cached, capsys) -> None:
    output = tmp_path / "demo"
    argv = ["-q", "demo", "-o", str(output), "--formulations", "conventional", "kane"]
    assert main([*argv, "--stop-time", "20"]) == EXIT_OK
    assert {p.name for p in output.iterdir()} == {"demo.png", "demo.csv", "report.md"}
    assert (output / "demo.png").stat().st_size > 20_000
    with open(output / "demo.csv") as stream:
        rows = list(csv.reader(stream))
    assert rows[0] == [
        "time [s]",
        "hub.omega [rad/s]",
        "conventional.tip.u [m]",
        "conventional.tip.v [m]",
        "kane.tip.u [m]",
        "kane.tip.v [m]",
    ]
    assert float(rows[-1][0]) == pytest.approx(20.0)
    report = (output / "report.md").read_text()
    assert "| `conventional` |" in report and "(diverges)" in report
    kane_row = next(line for line in report.splitlines() if line.startswith("| `kane` |"))
    peak, when = kane_row.split("|")[2:4]
    assert float(peak) == pytest.approx(-0.400, abs=0.003)  # Kane et al.'s beam at 4 rad/s
    assert float(when) == pytest.approx(6.95, abs=0.1)
    assert "diverges" in capsys.readouterr().out


def test_demo_rejects_an_unknown_formulation(tmp_path: Path, capsys) -> None:
    argv = ["-q", "demo", "-o", str(tmp_path / "demo"), "--formulations", "kain"]
    assert main(argv) == EXIT_USAGE
    assert "kain" in capsys.readouterr().err
    assert not (tmp_path / "demo").exists()


def test_build_within_an_error_budget_picks_the_measured_cheapest_unit(
    tmp_path: Path, capsys
) -> None:
    from fmubeam.studies.recommend import recommend

    scene = "kane_spinup"  # Kane's beam at 4 rad/s: the shipped table of that case
    choice = recommend(1e-2, "kane_spinup_Omega4")
    assert main(["-q", "build", str(scene), "--error-budget", "1e-2", "-o", str(tmp_path)]) == 0
    built = sorted(p.name for p in tmp_path.glob("*.fmu"))
    assert built == [f"kane_spinup_{choice['formulation']}.fmu"]
    assert choice["formulation"] in capsys.readouterr().out
    assert (
        main(["-q", "build", str(scene), "--error-budget", "1e-9", "-o", str(tmp_path / "none")])
        == EXIT_USAGE
    )
    assert "below the smallest" in capsys.readouterr().err
    assert not (tmp_path / "none").exists()


def test_error_budget_uses_the_scenes_own_beam_and_motion(
    tmp_path: Path, cached: str, capsys
) -> None:
    """Wu & Haug's beam is not Kane's: the budget is met by measuring the scene's own
    formulations against the converged reference of that beam and motion (wu_haug_4), not
    by Kane's table; the measurement is cached; the unit built keeps the budget."""
    from fmubeam.runtime.simulate import simulate
    from fmubeam.studies import metrics
    from fmubeam.studies.recommend import within_budget
    from fmubeam.studies.reference import load_converged
    from fmubeam.studies.scenes import load_scene

    argv = ["-q", "build", "wu_haug_spinup", "--formulations", "vigneron", "--error-budget"]
    assert main([*argv, "1e-2", "-o", str(tmp_path)]) == EXIT_OK
    out = capsys.readouterr().out
    assert "on wu_haug_4 (measured on demand" in out
    (unit,) = tmp_path.glob("*.fmu")
    result = simulate(unit, stop_time=30.0, output_interval=0.01, output=["tip.v"])
    reference = load_converged("wu_haug_4")
    error = metrics.max_difference(result["time"], result["tip.v"], reference.t, reference.tip_v)
    assert error <= 1e-2
    heard: list[str] = []  # measured once: the second time nothing is run
    scene = load_scene("wu_haug_spinup").only(["vigneron"])
    _, choice = within_budget(scene, 1e-2, progress=heard.append)
    assert heard == [] and choice["case"] == "wu_haug_4"
    assert choice["measured_error"] == pytest.approx(error, rel=1e-6)


def test_error_budget_for_a_beam_or_motion_never_measured_is_refused(
    tmp_path: Path, capsys
) -> None:
    modified = tmp_path / "stiffer.toml"
    modified.write_text(
        'name = "stiffer"\nformulation = "vigneron"\n[beam]\npreset = "wu_haug1988"\n'
        'EI = 600.0\n[hub]\nkind = "spinup"\nOmega_s = 4.0\nT_s = 15.0\n'
    )
    for scene in ("kane_spinup_omega1", str(modified)):
        argv = ["-q", "build", scene, "--error-budget", "1e-2", "-o", str(tmp_path / "out")]
        assert main(argv) == EXIT_USAGE
        message = capsys.readouterr().err
        assert "no error measurements" in message and "wu_haug_4" in message
    assert not (tmp_path / "out").exists()


def test_error_budgets_down_to_1e_5_m_are_answered() -> None:
    """The measured table reaches 1e-5 m on Kane's spin-up (4 and 10 rad/s together) with
    the geometrically exact formulation; the error it promises was measured within it."""
    from fmubeam.studies.recommend import recommend

    choice = recommend(1e-5)
    assert choice["formulation"] == "exact"
    assert choice["measured_error"] <= 1e-5


TINY_SCENE = """\
name = "tiny"
formulation = "kane"
outputs = ["tip.v"]
[beam]
preset = "kane1987"
[hub]
kind = "spinup"
[modes]
inplane = 1
"""


def test_library_log_lines_reach_the_terminal_by_level(
    tmp_path: Path, monkeypatch: pytest.MonkeyPatch, capsys
) -> None:
    """Warnings by default, info lines with -v, nothing but errors with -q: the records of
    the library's loggers (fmubeam.fmu.build's, fmubeam.fmu.files') on stderr."""
    monkeypatch.setenv("FMUBEAM_CACHE", str(tmp_path / "cache"))
    scene = tmp_path / "tiny.toml"
    scene.write_text(TINY_SCENE)
    build = ["build", str(scene), "-o", str(tmp_path / "units")]
    assert main(["-v", *build]) == EXIT_OK
    errors = capsys.readouterr().err
    assert "fmubeam: INFO: built tiny_kane-" in errors, errors
    (lock,) = (tmp_path / "cache").glob("tiny_kane-*.lock")

    def plant_a_link() -> None:  # the library warns, replaces it and serves the cached unit
        lock.unlink()
        lock.symlink_to(tmp_path / "elsewhere")

    plant_a_link()
    assert main(build) == EXIT_OK
    errors = capsys.readouterr().err
    assert "fmubeam: WARNING: lock file" in errors and "symbolic link" in errors, errors
    assert "INFO" not in errors
    plant_a_link()
    assert main(["-q", *build]) == EXIT_OK
    assert "WARNING" not in capsys.readouterr().err
    assert not lock.is_symlink()


def test_version(capsys) -> None:
    from importlib.metadata import version

    with pytest.raises(SystemExit) as exit_:
        main(["--version"])
    assert exit_.value.code == 0
    assert capsys.readouterr().out.strip() == f"fmubeam {version('fmubeam')}"


def test_the_demo_draws_every_formulation_in_a_colour_of_its_own() -> None:
    """The figure tells the formulations apart: no two share a colour (as plot_demo
    counts them: conventional and exact have their own, the others take turns)."""
    from fmubeam.model import formulations
    from fmubeam.studies.demo import _style

    colours, others = [], 0
    for key in formulations.KEYS:
        colours.append(_style(key, others)["color"])
        others += key not in ("conventional", "exact")
    assert len(set(colours)) == len(formulations.KEYS)
