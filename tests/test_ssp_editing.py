"""One source of parameter values in an SSP file.

The spin-up's bus carries its external torque (50 N·m) in its unit copy and in its
binding (``resources/bus.ssv``). From rest the system is linear in the torque to far
better than the 1 % asked (the geometric stiffening goes with ω², here 1e-4 rad²/s²), so
halving the torque halves the bus rate reached at 0.2 s.

- an edit of the binding alone changes the run in libcosim (it applies bindings) and in
  fmubeam's reader, not in FMPy's ``simulate_ssp`` (it applies none), and ``fmubeam
  validate`` names the binding that disagrees with its unit;
- ``fmubeam ssp set`` changes binding and unit copy together: every master agrees, and
  ``validate`` is content.
"""

from __future__ import annotations

import os
import re

import pytest

from fmubeam.cli import EXIT_FAILURE, EXIT_OK, EXIT_USAGE, main
from fmubeam.studies import spacecraft
from fmubeam.studies.cosim import cosimulate, read_ssp, write_ssp
from tests.ssp_tools import rewrite_member, run_fmpy, run_libcosim

STOP = 0.2
pytestmark = pytest.mark.slow  # 5000 steps of 40 µs in libcosim and FMPy, four times


@pytest.fixture()
def spinup_ssp(fmu_cache_dir, tmp_path):
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    system = spacecraft.spinup_system(spacecraft.build_units(appendages=1, cache_dir=cache))
    return write_ssp(system, tmp_path / "spinup.ssp"), system.explicit_step_size


def final_rates(path, step) -> dict[str, float]:
    record = {"bus": ["bus.omega"]}
    return {
        "libcosim": run_libcosim(path, STOP, record)["bus.bus.omega"][-1],
        "fmpy": run_fmpy(path, STOP, step)["bus.bus.omega"][-1],
        "fmubeam": cosimulate(read_ssp(path), stop_time=STOP, step_size=step, method="jacobi",
                              extrapolation="constant", record=record)["bus.bus.omega"][-1],
    }  # fmt: skip


def edit_binding(ssd: bytes) -> bytes:
    text, count = re.subn(r'(name="torque.external">\s*<ssv:Real value=")50.0"', r'\g<1>25.0"',
                          ssd.decode())  # fmt: skip
    assert count == 1
    return text.encode()


def test_a_binding_edit_reaches_masters_that_apply_bindings_and_validate_names_it(
    spinup_ssp, capsys
):
    path, step = spinup_ssp
    assert main(["validate", str(path)]) == EXIT_OK
    before = final_rates(path, step)
    rewrite_member(path, "resources/bus.ssv", edit_binding)
    rates = final_rates(path, step)
    assert rates["libcosim"] == pytest.approx(before["libcosim"] / 2, rel=0.01)
    assert rates["fmubeam"] == pytest.approx(before["fmubeam"] / 2, rel=0.01)
    assert rates["fmpy"] == pytest.approx(before["fmpy"], rel=1e-12)  # the unit's own value
    capsys.readouterr()
    assert main(["validate", str(path)]) == EXIT_FAILURE
    out = capsys.readouterr().out
    assert "bus.torque.external: bound to 25.0 in resources/bus.ssv" in out
    assert "starts from 50.0" in out


def test_ssp_set_edits_binding_and_unit_alike(spinup_ssp, capsys):
    path, step = spinup_ssp
    before = final_rates(path, step)
    assert main(["ssp", "set", str(path), "bus.torque.external=25"]) == EXIT_OK
    assert main(["validate", str(path)]) == EXIT_OK
    rates = final_rates(path, step)
    for tool in ("libcosim", "fmpy", "fmubeam"):
        assert rates[tool] == pytest.approx(before[tool] / 2, rel=0.01), tool


def test_ssp_set_names_what_is_wrong(spinup_ssp, capsys):
    path, _ = spinup_ssp
    assert main(["ssp", "set", str(path), "bus.J=500"]) == EXIT_USAGE
    assert "component bus has no variable J (did you mean bus.J?)" in capsys.readouterr().err
    assert main(["ssp", "set", str(path), "craft.x=1"]) == EXIT_USAGE
    assert "names no component" in capsys.readouterr().err
