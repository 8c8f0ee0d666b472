"""The planar slew's SSP file runs as written in libcosim and in FMPy's simulate_ssp.

Both tools couple explicitly (Jacobi, inputs held at their last values) at the step the
file states for such masters. Their result is compared with fmubeam's own: the coupling
error of that scheme is what fmubeam's master makes with it (against an accurate run of
the same system, Gauss-Seidel with linear extrapolation at the same step), and the tools
must stay within it, and reach the commanded attitude. That they do at all shows the
start values reached the units: without them the bus would not move (reference 0).
"""

from __future__ import annotations

import os

import numpy as np
import pytest

from fmubeam.studies import metrics, spacecraft
from fmubeam.studies.cosim import cosimulate, write_ssp
from tests.ssp_tools import run_fmpy, run_libcosim

STOP_TIME = 40.0  # the slew of 0.5 rad settles to 1e-5 rad by then
# 100 000 steps of 0.4 ms in each tool (the file's stable step for Jacobi masters)
pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def slew(fmu_cache_dir, tmp_path_factory):
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    system = spacecraft.slew_system(spacecraft.build_units(appendages=2, cache_dir=cache))
    system.stop_time = STOP_TIME
    path = write_ssp(system, tmp_path_factory.mktemp("slew") / "slew.ssp")
    record = {"bus": ["bus.theta"]}
    step = system.explicit_step_size
    explicit = cosimulate(system, step_size=step, method="jacobi", extrapolation="constant",
                          record=record)  # fmt: skip
    accurate = cosimulate(system, step_size=step, method="gauss-seidel", extrapolation="linear",
                          record=record)  # fmt: skip
    coupling = max_difference(explicit, accurate)
    return path, system, explicit, accurate, coupling


def max_difference(result: np.ndarray, reference: np.ndarray) -> float:
    return metrics.max_difference(
        result["time"], result["bus.bus.theta"], reference["time"], reference["bus.bus.theta"]
    )


def test_libcosim_runs_the_slew_as_written(slew):
    path, system, explicit, accurate, coupling = slew
    result = run_libcosim(path, STOP_TIME, {"bus": ["bus.theta"]})
    assert result["time"][1] == pytest.approx(system.explicit_step_size)
    # first order in the step: 4.3e-4 rad at 5 ms (docs/cosimulation.md), 3.5e-5 at 0.4 ms
    assert 1.5e-5 < coupling < 1e-4
    assert max_difference(result, accurate) < 1.1 * coupling
    assert max_difference(result, explicit) < 0.01 * coupling  # the same scheme
    assert result["bus.bus.theta"][-1] == pytest.approx(0.5, abs=1e-4)


def test_fmpy_runs_the_slew_as_written(slew):
    path, system, _, accurate, coupling = slew
    result = run_fmpy(path, STOP_TIME, system.explicit_step_size)
    # FMPy starts every connected input at 0, not at its source's value: a first step off
    assert max_difference(result, accurate) < 1.1 * coupling
    assert result["bus.bus.theta"][-1] == pytest.approx(0.5, abs=1e-4)
