"""Systems with units of other tools: ``fmubeam cosim`` on an SSP file written elsewhere
whose unit cannot save its state, and ``write_ssp`` with a unit it did not build.

The file is the spin-up (bus + one appendage) without fmubeam's master annotation (so the
system's default, iterative coupling, applies) and with the bus unit's
``canGetAndSetFMUstate`` set to false, as a unit made by another tool may have it. The
command must fall back to Jacobi, say so, run to the end, and warn that the default step
(0.01 s) is outside the Jacobi region of this loop over its 10 s (stable to about 0.006 s
with linear extrapolation, docs/cosimulation.md), naming the largest stable step.
"""

from __future__ import annotations

import io
import os
import re
import zipfile
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from fmubeam.cli import EXIT_OK, main
from fmubeam.studies import spacecraft
from fmubeam.studies.cosim import (
    MASTER_ANNOTATION,
    System,
    cosimulate,
    read_csv,
    read_ssp,
    write_ssp,
)
from tests.ssp_tools import rewrite_member


def without_state_saving(unit: bytes) -> bytes:
    """A unit (bytes of a .fmu) whose description says it cannot get and set its state."""
    buffer = io.BytesIO(unit)
    with zipfile.ZipFile(buffer) as source:
        contents = {info.filename: source.read(info) for info in source.infolist()}
    text = contents["modelDescription.xml"].decode()
    text, count = re.subn(r'canGetAndSetFMUstate="true"', 'canGetAndSetFMUstate="false"', text)
    assert count >= 1
    contents["modelDescription.xml"] = text.encode()
    out = io.BytesIO()
    with zipfile.ZipFile(out, "w", zipfile.ZIP_DEFLATED) as target:
        for name, data in contents.items():
            target.writestr(name, data)
    return out.getvalue()


def without_master_annotation(ssd: bytes) -> bytes:
    text = ssd.decode()
    text, count = re.subn(
        rf'<ssc:Annotation type="{re.escape(MASTER_ANNOTATION)}">.*?</ssc:Annotation>',
        "",
        text,
        flags=re.DOTALL,
    )
    assert count == 1
    return text.encode()


@pytest.fixture(scope="module")
def foreign_ssp(fmu_cache_dir, tmp_path_factory) -> Path:
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    units = spacecraft.build_units(appendages=1, cache_dir=cache)
    system = spacecraft.spinup_system(units, stop_time=10.0)  # as `fmubeam cosim spinup`
    path = write_ssp(system, tmp_path_factory.mktemp("foreign") / "spinup.ssp")
    rewrite_member(path, "resources/bus.fmu", without_state_saving)
    rewrite_member(path, "SystemStructure.ssd", without_master_annotation)
    return path


def test_the_foreign_file_asks_for_the_default_method(foreign_ssp):
    system = read_ssp(foreign_ssp)
    assert system.method == "iterative"
    assert system.step_size == 0.01 and system.stop_time == 10.0


def test_cosim_runs_a_unit_without_state_saving_with_jacobi(foreign_ssp, tmp_path, capsys):
    output = tmp_path / "out"
    assert main(["cosim", str(foreign_ssp), "-o", str(output)]) == EXIT_OK
    errors = capsys.readouterr().err
    assert "coupled with jacobi (linear extrapolation) at 0.01 s" in errors
    match = re.search(r"warning: .*outside the stable region of jacobi with linear inputs.*"
                      r"the largest stable step is ([0-9.e-]+) s", errors)  # fmt: skip
    assert match is not None, errors
    assert 1e-3 < float(match.group(1)) < 0.01
    header = (output / "result.csv").read_text().splitlines()[0].split(",")
    assert "bus.bus.omega [rad/s]" in header
    values = read_csv(output / "result.csv")
    assert values["time"][-1] == pytest.approx(10.0)
    assert np.all(np.isfinite(values["bus.bus.omega"]))


def another_tools_unit(unit: Path, target: Path) -> Path:
    """A copy of ``unit`` without the source of fmubeam's instantiation: to write_ssp, a
    unit of another tool (which reads no carried start values)."""
    with zipfile.ZipFile(unit) as source:
        contents = {i.filename: source.read(i) for i in source.infolist()}
    del contents["sources/unit_core.c"]
    with zipfile.ZipFile(target, "w", zipfile.ZIP_DEFLATED) as archive:
        for name, data in contents.items():
            archive.writestr(name, data)
    return target


def test_write_ssp_binds_the_parameters_of_another_tools_unit(fmu_cache_dir, tmp_path):
    """Its parameter (bus.J) and input (torque.external) become the component's binding,
    the unit goes in unchanged, and a master applying bindings runs with them:
    ω(1 s) = τ·1 s / J exactly (a rigid bus)."""
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    bus = spacecraft.build_units(appendages=1, cache_dir=cache)["bus"]
    foreign = another_tools_unit(bus, tmp_path / "bus.fmu")
    values = {"bus.J": 300.0, "torque.external": 5.0}
    system = System("bus_only", units={"bus": foreign}, connections=[],
                    start_values={"bus": values}, stop_time=1.0, step_size=0.1)  # fmt: skip
    path = write_ssp(system, tmp_path / "bus_only.ssp")
    with zipfile.ZipFile(path) as archive:
        binding = archive.read("resources/bus.ssv").decode()
        assert archive.read("resources/bus.fmu") == foreign.read_bytes()
    assert 'name="bus.J"' in binding and 'name="torque.external"' in binding
    read = read_ssp(path)
    assert read.start_values["bus"] == values
    result = cosimulate(read, method="jacobi", record={"bus": ["bus.omega"]})
    assert result["bus.bus.omega"][-1] == pytest.approx(5.0 / 300.0, rel=1e-9)
    with pytest.raises(ValueError, match=r"bus\.omega are neither"):
        write_ssp(replace(system, start_values={"bus": {"bus.omega": 0.1}}), tmp_path / "x.ssp")
