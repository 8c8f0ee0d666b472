"""Run an SSP file in two other tools, as a user of each would, and return the results in
fmubeam's naming (``time``, ``<unit>.<variable>``, one row per communication point).

- libcosim (Open Simulation Platform) through libcosimpy: ``CosimExecution.from_ssp_file``
  with the file alone (the algorithm and its step come from the file); times are integer
  nanoseconds.
- FMPy's ``simulate_ssp`` with the file, a stop time and a step (it reads neither from the
  file) and nothing else; it labels each row with the start of its step, shifted here to
  the end, where the values belong.
"""

from __future__ import annotations

import zipfile
from pathlib import Path

import numpy as np
import pytest

NANOSECONDS = 1e9


def run_libcosim(ssp: Path, stop_time: float, record: dict[str, list[str]]) -> np.ndarray:
    pytest.importorskip("libcosimpy", reason="libcosimpy (in the test extra) is not installed")
    from libcosimpy.CosimEnums import CosimVariableType
    from libcosimpy.CosimExecution import CosimExecution
    from libcosimpy.CosimLogging import CosimLogLevel, log_output_level
    from libcosimpy.CosimObserver import CosimObserver

    # FMI Library reports a missing start of the independent `time` variable as an error:
    # its own bug (a `time` variable must have none); the run is unaffected.
    log_output_level(CosimLogLevel.FATAL)
    execution = CosimExecution.from_ssp_file(str(ssp))
    observer = CosimObserver.create_time_series(buffer_size=10**6)
    execution.add_observer(observer)
    references = {}
    for unit, names in record.items():
        index = execution.slave_index_from_instance_name(unit)
        variables = {v.name.decode(): v.reference for v in execution.slave_variables(index)}
        for name in names:
            references[f"{unit}.{name}"] = (index, variables[name])
            observer.start_time_series(index, variables[name], CosimVariableType.REAL)
    assert execution.simulate_until(round(stop_time * NANOSECONDS))
    columns, times = {}, None
    for key, (index, reference) in references.items():
        stamps, _, values = observer.time_series_real_samples(
            index, reference, from_step=0, sample_count=10**6
        )
        columns[key], times = np.asarray(values), np.asarray(stamps) / NANOSECONDS
    result = np.zeros(len(times), dtype=[("time", float)] + [(k, float) for k in columns])
    result["time"] = times
    for key, values in columns.items():
        result[key] = values
    return result


def run_fmpy(ssp: Path, stop_time: float, step: float) -> np.ndarray:
    from fmpy.ssp.simulation import simulate_ssp

    result = simulate_ssp(str(ssp), stop_time=stop_time, step_size=step)
    result["time"] += step
    return result


def rewrite_member(archive: Path, member: str, edit) -> None:
    """Replace one member of a zip archive by ``edit(bytes)``."""
    with zipfile.ZipFile(archive) as source:
        contents = {info.filename: source.read(info) for info in source.infolist()}
    contents[member] = edit(contents[member])
    with zipfile.ZipFile(archive, "w", zipfile.ZIP_DEFLATED) as target:
        for name, data in contents.items():
            target.writestr(name, data)
