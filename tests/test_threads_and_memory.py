"""Units in threads and in long-running processes, FMI 2.0 and 3.0 (docs/robustness.md,
M4-M6): 16 threads, each with its own instance of one unit, give the serial results bit
for bit; instances of two different units stepping together in threads share nothing;
resident memory stays flat over 10 000 instantiate/free cycles."""

from __future__ import annotations

import subprocess
import sys
import threading
from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.fmi2 import FMU2Slave
from fmpy.fmi3 import FMU3Slave

from fmubeam.fmu import build_fmu
from fmubeam.fmu.solver import SolverMethod, SolverSettings
from fmubeam.model.assembly import build_model
from fmubeam.model.modes import Modes

HELPERS = Path(__file__).parent / "robustness_helpers"
THREADS = 16
STEPS, STEP = 60, 0.05  # 3 s of the spin-up, the tip deflecting
OUTPUTS = ("tip.u", "tip.v", "hub.omega", "hub.torque")


@pytest.fixture(scope="module")
def units(fmu_cache_dir: Path, tmp_path_factory: pytest.TempPathFactory):
    """``units(formulation, version)``: the folder of Kane's or the conventional beam (two
    different units) as an FMI 2.0 or 3.0 unit, built and extracted on first use. Kane's
    runs Radau IIA with derivative code (the most solver memory per instance: Jacobians, LU
    factors; the beam unit of tests/test_robustness.py), the conventional one DOPRI5."""
    root = tmp_path_factory.mktemp("thread-units")
    methods = {"kane": SolverMethod.RADAU5, "conventional": SolverMethod.DOPRI5}
    found: dict[tuple[str, int], Path] = {}

    def folder(key: str, version: int) -> Path:
        if (key, version) not in found:
            model = build_model(key, modes=Modes(inplane=2))
            path = build_fmu(model, cache_dir=fmu_cache_dir, fmi_version=version,
                             solver=SolverSettings(method=methods[key]),
                             derivatives=key == "kane")  # fmt: skip
            found[key, version] = Path(fmpy.extract(str(path), str(root / f"{key}{version}")))
        return found[key, version]

    return folder


def run(directory: Path, version: int, spin: float, name: str, start=None) -> np.ndarray:
    """Every output after each step of the spin-up to ``spin`` rad/s, in a new instance;
    ``start`` (a barrier) lines the threads up before the first step."""
    description = fmpy.read_model_description(str(directory))
    vr = {v.name: v.valueReference for v in description.modelVariables}
    kind = FMU2Slave if version == 2 else FMU3Slave
    fmu = kind(guid=description.guid, unzipDirectory=str(directory), instanceName=name,
               modelIdentifier=description.coSimulation.modelIdentifier)  # fmt: skip
    fmu.instantiate()
    set_real = fmu.setReal if version == 2 else fmu.setFloat64
    get_real = fmu.getReal if version == 2 else fmu.getFloat64
    if version == 2:
        fmu.setupExperiment(startTime=0.0)
    set_real([vr["spinup.Omega_s"], vr["spinup.T_s"]], [spin, 2.0])
    if version == 2:
        fmu.enterInitializationMode()
    else:
        fmu.enterInitializationMode(startTime=0.0)
    fmu.exitInitializationMode()
    if start is not None:
        start.wait()
    rows = []
    for k in range(STEPS):
        fmu.doStep(k * STEP, STEP)
        rows.append(get_real([vr[n] for n in OUTPUTS]))
    fmu.terminate()
    fmu.freeInstance()
    return np.array(rows)


def in_threads(jobs: list[tuple]) -> list[np.ndarray]:
    """``run(*job)`` for every job, each in its own thread, all started together."""
    results: list = [None] * len(jobs)
    errors: list[BaseException] = []
    start = threading.Barrier(len(jobs))

    def work(index: int) -> None:
        try:
            results[index] = run(*jobs[index], start=start)
        except BaseException as failure:  # reported by the main thread
            errors.append(failure)
            start.abort()

    threads = [threading.Thread(target=work, args=(i,)) for i in range(len(jobs))]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    assert not errors, errors
    return results


@pytest.mark.parametrize("version", [2, 3])
def test_sixteen_threads_each_with_its_own_instance_give_the_serial_results(
    units, version: int
) -> None:
    directory = units("kane", version)
    jobs = [(directory, version, 2.0 + 0.5 * i, f"t{i}") for i in range(THREADS)]
    serial = [run(*job) for job in jobs]
    parallel = in_threads(jobs)
    for job, alone, together in zip(jobs, serial, parallel, strict=True):
        assert np.array_equal(alone, together), job  # bit for bit
    # the runs differ (so an instance taking another's values would show) and deflect
    assert len({a.tobytes() for a in serial}) == THREADS
    assert all(np.min(a[:, 1]) < -0.01 for a in serial)


@pytest.mark.slow  # builds two more units
def test_two_different_units_stepping_in_threads_share_nothing(units) -> None:
    """Kane's (Radau IIA) and the conventional beam (DOPRI5), FMI 2.0 and 3.0, 16 threads
    interleaving their steps: each equals its run alone."""
    combos = [("kane", 2), ("kane", 3), ("conventional", 2), ("conventional", 3)]
    jobs = [(units(*combos[i % 4]), combos[i % 4][1], 3.0 + 0.25 * i, f"m{i}")
            for i in range(THREADS)]  # fmt: skip
    parallel = in_threads(jobs)
    for job, together in zip(jobs, parallel, strict=True):
        assert np.array_equal(run(*job), together), job
    # the two formulations give different answers for the same spin (no shared memory
    # could make them agree): Kane's stiffened tip deflects less
    kane = run(units("kane", 2), 2, 6.0, "k")
    conventional = run(units("conventional", 2), 2, 6.0, "c")
    assert np.max(np.abs(kane[:, 1])) < np.max(np.abs(conventional[:, 1]))


# A leak grows both halves alike; the allocator may grow once by an arena. A lost instance
# (about 5 kB with Radau's memory) would grow each half by about 25 MB.
CYCLES = 10_000
RSS_GROWTH_BOUND = 128 * 1024  # per 5000 cycles: about 26 bytes a cycle


@pytest.mark.slow  # 3 to 10 s per version
@pytest.mark.parametrize("version", [2, 3])
def test_ten_thousand_instantiate_free_cycles_keep_memory_flat(units, version: int) -> None:
    completed = subprocess.run(
        [sys.executable, str(HELPERS / "memory_cycles.py"), str(units("kane", version)),
         str(version), str(CYCLES)],
        capture_output=True, text=True, timeout=600,
    )  # fmt: skip
    assert completed.returncode == 0, completed.stderr[-4000:]
    start, middle, end = map(int, completed.stdout.split())
    growth = min(middle - start, end - middle)
    assert growth < RSS_GROWTH_BOUND, (
        f"resident memory grew by {(middle - start) / 1024:.0f} kB and then "
        f"{(end - middle) / 1024:.0f} kB over two blocks of {CYCLES // 2} cycles"
    )
