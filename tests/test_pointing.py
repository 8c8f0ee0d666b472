"""The three-axis pointing studies, as ``fmubeam cosim slew3d -o DIR`` runs them.

- the files: CSVs of the co-simulation, monolithic and rigid runs (one naming), figure,
  report, SSP file;
- the slew reaches the commanded attitude, and the report's figures agree with the
  monolithic run within the coupling error it states;
- the SSP file runs as written in libcosim and FMPy's simulate_ssp (Jacobi, inputs held
  over a step): within the coupling error fmubeam's master makes with the same scheme,
  and the attitude reached;
- the jitter study: the flexible arrays raise the jitter above the rigid craft's.
"""

from __future__ import annotations

import math
import os
from dataclasses import replace

import numpy as np
import pytest

from fmubeam.cli import main
from fmubeam.studies import metrics
from fmubeam.studies.cosim import cosimulate, read_csv, read_ssp
from fmubeam.studies.spacecraft.craft import CraftDesign
from fmubeam.studies.spacecraft.pointing import (
    RUNS,
    Run,
    StudyOutcome,
    attitude,
    coupling_error,
    jitter_study,
    measure,
    slew3d_study,
)
from fmubeam.studies.spacecraft.pointing_report import agreement, write_report
from fmubeam.studies.spacecraft.study import run_study
from tests.ssp_tools import run_fmpy, run_libcosim

STUDY = slew3d_study()
QUATERNION = [f"bus.q[{i}]" for i in (1, 2, 3, 4)]


def table(path) -> np.ndarray:
    return read_csv(path)


@pytest.fixture(scope="module")
def output(tmp_path_factory, fmu_cache_dir):
    os.environ.setdefault("FMUBEAM_CACHE", str(fmu_cache_dir))
    folder = tmp_path_factory.mktemp("slew3d")
    assert main(["cosim", "slew3d", "-o", str(folder)]) == 0
    return folder


def error_of(result: np.ndarray) -> np.ndarray:
    return metrics.pointing_error(attitude(result), STUDY.commanded)


@pytest.mark.slow
def test_slew3d_writes_its_files_and_reaches_the_commanded_attitude(output, capsys):
    names = {p.name for p in output.iterdir()}
    assert {"result.csv", "monolithic.csv", "rigid.csv", "slew3d.png", "report.md"} <= names
    assert "slew3d.ssp" in names
    assert (output / "slew3d.png").stat().st_size > 20_000
    runs = {name: table(output / f"{name}.csv") for name in ("result", "monolithic", "rigid")}
    for result in runs.values():
        assert error_of(result)[0] == pytest.approx(0.5, abs=1e-12)
        assert error_of(result)[-1] < 1e-5  # 80 s: settled
    assert set(runs["result"].dtype.names) >= set(runs["monolithic"].dtype.names) - {"time"}


@pytest.mark.slow
def test_report_figures_agree_with_the_monolithic_run_within_the_coupling_error(output):
    cosim, mono = table(output / "result.csv"), table(output / "monolithic.csv")
    coupling = coupling_error(cosim, mono, STUDY)
    assert 1e-7 < coupling["pointing error"] < 1e-4  # a real, small coupling error
    report = (output / "report.md").read_text()
    assert "agree with the monolithic ones within it" in report
    assert f"{coupling['pointing error']:.3g} rad of pointing error" in report
    assert "NO" not in report.split("## Figures")[1]
    figures = {"co-simulation": measure(STUDY, cosim), "monolithic": measure(STUDY, mono)}
    for name in ("pointing error", "jitter"):
        gap = abs(figures["co-simulation"][name] - figures["monolithic"][name])
        assert gap <= coupling["pointing error"]
    # the commanded rate stays within the limit; the bus's own rate, behind the gyro's
    # filter and shaken by the arrays, may pass it by a little
    assert figures["co-simulation"]["peak rate"] <= 1.001 * STUDY.design.rate_limit


@pytest.fixture(scope="module")
def explicit(output):
    """fmubeam's master with the explicit scheme other tools use, at the file's step."""
    system = read_ssp(output / "slew3d.ssp", output / "units")
    assert system.start_values["controller"]["reference.q[1]"] == STUDY.commanded[0]
    step = system.explicit_step_size
    result = cosimulate(
        system,
        step_size=step,
        method="jacobi",
        extrapolation="constant",
        record={"bus": QUATERNION},
    )
    mono = table(output / "monolithic.csv")
    return step, metrics.max_difference(
        result["time"], error_of(result), mono["time"], error_of(mono)
    )


@pytest.mark.slow
@pytest.mark.parametrize(("tool", "lags"), [("libcosim", 1), ("fmpy", 4)])
def test_slew3d_ssp_runs_as_written_in_other_tools(output, explicit, tool, lags):
    """Within the coupling error of the explicit scheme. FMPy starts every connected input
    at 0, so that the chain sensor → controller → wheels, each with direct feedthrough,
    first commands torque a few steps late: its slew is the reference's, that many steps
    later (``lags``: the delays, in steps, tried)."""
    step, coupling = explicit
    path = output / "slew3d.ssp"
    if tool == "libcosim":
        result = run_libcosim(path, STUDY.stop_time, {"bus": QUATERNION})
    else:
        result = run_fmpy(path, STUDY.stop_time, step)
    mono = table(output / "monolithic.csv")
    early = mono["time"] <= STUDY.stop_time - lags * step
    difference = min(
        metrics.max_difference(
            result["time"] - lag * step,
            error_of(result),
            mono["time"][early],
            error_of(mono)[early],
        )
        for lag in range(lags)
    )
    assert difference < 1.1 * coupling
    assert error_of(result)[-1] < 1e-4


@pytest.mark.slow
def test_jitter_of_the_flexible_craft_exceeds_the_rigid_one(tmp_path):
    outcome = run_study(jitter_study(), tmp_path, stop_time=40.0)  # measured over 30-40 s
    assert not outcome.failed
    flexible = outcome.figures["monolithic"]["jitter"]
    assert flexible > 2 * outcome.figures["rigid"]["jitter"]
    found = agreement(outcome)
    assert all(ok for _, _, ok in found.values()), found


def test_the_report_states_the_numbers_the_study_used(tmp_path):
    """The report's prose comes from the study: a start attitude and rate, array count and
    imbalance other than the shipped ones appear as given (no run needed)."""
    start = {"bus.q[1]": math.cos(0.1), "bus.q[2]": math.sin(0.1), "bus.omega[3]": 0.01}
    study = replace(slew3d_study(CraftDesign(arrays=3)), start_values={"bus": start})
    outcome = StudyOutcome(study, {label: Run(label, failure="not run") for label in RUNS})
    text = write_report(outcome, tmp_path / "report.md").read_text()
    assert "from ω = (0, 0, 0.01) rad/s at (0.995004, 0.0998334, 0, 0)" in text
    assert "about (1, 1, 1)/√3 of a bus with 3 flexible solar arrays" in text
    assert "(1, 0, 0, 0)" not in text
    assert "imbalance of 0.002 kg·m²" in jitter_study(imbalance=2e-3).description
