"""Every SSP file the project writes runs as written, to its stop time and to three times
it, in FMPy's ``simulate_ssp``, libcosim and fmubeam's master, and stays settled.

Each tool runs the file at its step for Jacobi masters (the ``osp:FixedStepAlgorithm``
step, chosen from the stability map with a margin of two); fmubeam runs it with its own
method. The settled attitude error must stay below the system's bound and must not grow:
its largest value over the last window of the long run is at most that over the window
ending at the stop time (plus a floor of what the units' solvers resolve, 1e-9 rad). The
bounds are the systems' own: the slew settles into 1e-4 rad by 40 s; slew3d into its
settle band of 1e-3 rad by 50 s; the jitter study's imbalance holds the error near
1.1e-6 rad, bound 1e-5 rad. The spin-up has no attitude to settle: its error is the bus
rate's relative difference from the monolithic unit (the same beam on a free hub, no
coupling), 1e-4 from 2 s on in every master, bound 1e-3. Its undamped appendage may gain
what the stability map allows a Jacobi step (1 % per stop time: 3 % by three times it),
and its relative error follows the first frequency, which the spin stiffens by a few
percent between 0.6 and 1.9 rad/s: from the stop time to three times it the error may
grow by 10 %, no more (measured: 4 % in fmubeam, 2 % in FMPy; an unstable coupling grows
without bound).
"""

from __future__ import annotations

import functools
import os
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import pytest

from fmubeam.runtime.simulate import simulate
from fmubeam.studies import metrics, spacecraft
from fmubeam.studies.cosim import System, cosimulate, write_ssp
from fmubeam.studies.spacecraft.pointing import (
    build_study_units,
    jitter_study,
    slew3d_study,
    study_system,
)
from tests.ssp_tools import run_fmpy, run_libcosim

FLOOR = 1e-9
QUATERNION = [f"bus.q[{i}]" for i in (1, 2, 3, 4)]


@dataclass(frozen=True)
class Case:
    system: Callable[[str], System]
    record: dict[str, list[str]]
    error: Callable[[np.ndarray], np.ndarray]
    settled: float  # time from which the error is bounded
    bound: float
    window: float
    growth: float = 1.0  # allowed ratio of the last window's error to the stop time's


def _slew(cache: str) -> System:
    return spacecraft.slew_system(spacecraft.build_units(appendages=2, cache_dir=cache))


def _spinup(cache: str) -> System:
    return spacecraft.spinup_system(spacecraft.build_units(appendages=1, cache_dir=cache),
                                    stop_time=10.0)  # fmt: skip


def _study(make) -> Callable[[str], System]:
    return lambda cache: study_system(make(), build_study_units(make(), cache_dir=cache))


def _pointing(commanded) -> Callable[[np.ndarray], np.ndarray]:
    def error(result: np.ndarray) -> np.ndarray:
        q = np.column_stack([result[f"bus.{name}"] for name in QUATERNION])
        return metrics.pointing_error(q, np.asarray(commanded))

    return error


@functools.cache
def _monolithic_spinup(unit: str) -> np.ndarray:
    """The spin-up as one unit, to three times its stop time: the coupling-free reference."""
    return simulate(unit, start_values={"hub.torque": 50.0}, stop_time=30.0,
                    output_interval=1e-3)  # fmt: skip


def _spinup_error(result: np.ndarray) -> np.ndarray:
    unit = spacecraft.build_units(appendages=1, cache_dir=os.environ.get("FMUBEAM_CACHE"))
    reference = _monolithic_spinup(str(unit["monolithic"]))
    rate = np.interp(result["time"], reference["time"], reference["hub.omega"])
    return np.abs(result["bus.bus.omega"] - rate) / np.maximum(np.abs(rate), 1e-12)


CASES = {
    "slew": Case(_slew, {"bus": ["bus.theta"]},
                 lambda r: np.abs(r["bus.bus.theta"] - 0.5), 40.0, 1e-4, 10.0),
    "slew3d": Case(_study(slew3d_study), {"bus": QUATERNION},
                   _pointing(slew3d_study().commanded), 50.0, 1e-3, 10.0),
    "jitter": Case(_study(jitter_study), {"bus": QUATERNION},
                   _pointing(jitter_study().commanded), 30.0, 1e-5, 10.0),
    "spinup": Case(_spinup, {"bus": ["bus.omega"]}, _spinup_error, 2.0, 1e-3, 2.0, 1.1),
}  # fmt: skip


@pytest.fixture(scope="module", params=list(CASES))
def written(request, fmu_cache_dir, tmp_path_factory):
    cache = os.environ.get("FMUBEAM_CACHE") or str(fmu_cache_dir)
    case = CASES[request.param]
    system = case.system(cache)
    path = write_ssp(system, tmp_path_factory.mktemp(request.param) / f"{request.param}.ssp")
    return case, system, path


def run(tool: str, system: System, path, stop_time: float, record) -> np.ndarray:
    step = system.explicit_step_size
    if tool == "libcosim":
        return run_libcosim(path, stop_time, record)
    if tool == "fmpy":
        return run_fmpy(path, stop_time, step)
    return cosimulate(system, stop_time=stop_time, record=record)


def windows(case: Case, result: np.ndarray, stop_time: float) -> tuple[float, float]:
    """Largest error from the settled time on, and over the last window."""
    time, error = result["time"], case.error(result)
    settled = time >= case.settled
    last = time >= stop_time - case.window - 1e-9
    return float(error[settled].max()), float(error[last].max())


@pytest.mark.slow
@pytest.mark.parametrize("tool", ["fmubeam", "libcosim", "fmpy"])
def test_settled_to_three_times_the_stop_time(written, tool):
    case, system, path = written
    stop = system.stop_time
    short = run(tool, system, path, stop, case.record)
    long = run(tool, system, path, 3 * stop, case.record)
    # libcosim's observer keeps the samples up to the last step's start
    assert long["time"][-1] == pytest.approx(3 * stop, abs=1.5 * system.explicit_step_size)
    assert np.all(np.isfinite(case.error(long)))
    settled, at_stop = windows(case, short, stop)
    settled_long, at_end = windows(case, long, 3 * stop)
    assert settled < case.bound and settled_long < case.bound
    assert at_end <= case.growth * at_stop + FLOOR  # does not grow
