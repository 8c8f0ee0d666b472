"""Beam units of every formulation and hub motion: valid FMI 2.0, run as CS and ME, and
equal to the Python (IDAS) path on Kane's case."""

from __future__ import annotations

from pathlib import Path

import fmpy
import numpy as np
import pytest
from fmpy.validation import validate_fmu

from fmubeam.fmu import SolverMethod, SolverSettings, build_fmu
from fmubeam.model import formulations
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import KINDS, HubMotion
from fmubeam.model.modes import Modes
from fmubeam.runtime.oracle import simulate_model


def hub_for(kind: str) -> HubMotion:
    return HubMotion(kind=kind, J=40.0) if kind == "free" else HubMotion(kind=kind)


def inputs_for(kind: str) -> np.ndarray | None:
    """A gentle input signal for the hub kinds that take one."""
    times = np.linspace(0.0, 1.0, 11)
    if kind == "input":
        names, values = ["hub.omega", "hub.alpha"], [0.5 * times, 0.5 + 0 * times]
    elif kind == "input3d":
        names = ["hub.omega[3]", "hub.alpha[3]", "hub.accel[2]"]
        values = [0.5 * times, 0.5 + 0 * times, 0.1 + 0 * times]
    elif kind == "free":
        names, values = ["hub.torque"], [10.0 + 0 * times]
    else:
        return None
    signal = np.zeros(times.size, dtype=[("time", float)] + [(n, float) for n in names])
    signal["time"] = times
    for name, value in zip(names, values, strict=True):
        signal[name] = value
    return signal


def _formulations_and_hub_motions():
    """Every formulation with every hub kind: the default tier builds a diagonal of the
    table (each formulation once, each hub kind at least once), the slow tier the rest."""
    for row, key in enumerate(formulations.KEYS):
        for column, kind in enumerate(KINDS):
            diagonal = column == row % len(KINDS)
            yield pytest.param(key, kind, id=f"{key}-{kind}",
                               marks=() if diagonal else pytest.mark.slow)  # fmt: skip


@pytest.mark.parametrize(("key", "kind"), list(_formulations_and_hub_motions()))
def test_every_formulation_and_hub_motion_is_a_valid_unit(
    key: str, kind: str, fmu_cache_dir: Path
) -> None:
    modes = Modes(inplane=2, outofplane=1 if kind == "input3d" else 0, axial=1)
    fmu = build_fmu(build_model(key, hub=hub_for(kind), modes=modes), cache_dir=fmu_cache_dir)
    assert validate_fmu(str(fmu)) == []
    # FMPy's own ME solver resolves the axial ringing (~760 rad/s): a shorter run there
    for fmi_type, stop_time in (("CoSimulation", 1.0), ("ModelExchange", 0.05)):
        result = fmpy.simulate_fmu(
            str(fmu),
            fmi_type=fmi_type,
            stop_time=stop_time,
            output_interval=stop_time / 10,
            input=inputs_for(kind),
            start_values=SolverSettings(method=SolverMethod.RADAU5).values(),
        )
        assert len(result) == 11
        for name in result.dtype.names:
            assert np.all(np.isfinite(result[name])), (fmi_type, name)


@pytest.mark.parametrize("key", formulations.KEYS)
def test_unit_matches_the_python_path_on_kanes_case(key: str, fmu_cache_dir: Path) -> None:
    axial = 2 if formulations.get(key).axial_strain in ("moderate", "green") else 1
    model = build_model(key, hub=HubMotion(Omega_s=4.0), modes=Modes(inplane=3, axial=axial))
    fmu = build_fmu(model, cache_dir=fmu_cache_dir)
    method = SolverMethod.RADAU5 if formulations.get(key).has_axial_field else SolverMethod.DOPRI5
    unit = fmpy.simulate_fmu(
        str(fmu),
        stop_time=9.0,
        output_interval=0.05,
        output=["tip.v", "hub.torque"],
        start_values=SolverSettings(method=method, rtol=1e-12, atol=1e-12).values(),
    )
    oracle = simulate_model(model, stop_time=9.0, output_interval=0.05, rtol=1e-12, atol=1e-12)
    assert np.max(np.abs(unit["tip.v"] - oracle["tip.v"])) < 1e-8
    torque_scale = np.max(np.abs(oracle["hub.torque"]))
    assert np.max(np.abs(unit["hub.torque"] - oracle["hub.torque"])) < 1e-7 * torque_scale


@pytest.mark.parametrize("fmi_version", [2, 3])
def test_likins_nominal_spin_follows_the_profile_unless_set(
    fmu_cache_dir: Path, fmi_version: int
) -> None:
    """Likins' steady load is that of the nominal spin ``likins.Omega``. Set at run time,
    ``spinup.Omega_s`` alone must move it too (in the unit, not only in Python): at 6 rad/s
    with the load of 4 rad/s the first chordwise mode has ω₁² + 1.19·4² − 6² < 0 and the
    tip runs away; with the load of 6 rad/s it stays within a metre. ``likins.Omega`` set
    itself keeps its value. FMI 2.0 and 3.0 units share the C core that does this."""
    from fmubeam.runtime.instance import UnitInstance
    from fmubeam.runtime.simulate import simulate

    model = build_model("likins", hub=HubMotion(Omega_s=4.0), modes=Modes(inplane=2))
    fmu = build_fmu(model, cache_dir=fmu_cache_dir, fmi_version=fmi_version)
    solver = SolverSettings(method=SolverMethod.DOPRI5, rtol=1e-10, atol=1e-10).values()
    runs = {}
    for label, values in (
        ("follows", {"spinup.Omega_s": 6.0}),
        ("both", {"spinup.Omega_s": 6.0, "likins.Omega": 6.0}),
        ("pinned", {"spinup.Omega_s": 6.0, "likins.Omega": 4.0}),
    ):
        with UnitInstance(fmu) as unit:
            runs[label] = simulate(unit, {**solver, **values}, 30.0, 0.05, output=["tip.v"])
            assert unit.get(["likins.Omega"])[0] == values.get("likins.Omega", 6.0)
    assert np.max(np.abs(runs["follows"]["tip.v"])) < 1.0
    assert np.array_equal(runs["follows"]["tip.v"], runs["both"]["tip.v"])
    assert np.max(np.abs(runs["pinned"]["tip.v"])) > 10.0  # the load of 4 rad/s is too weak
    # the Python path follows the same rule
    oracle = simulate_model(model, 30.0, 0.05, parameters={"spinup.Omega_s": 6.0}, rtol=1e-10)
    assert np.max(np.abs(oracle["tip.v"] - runs["follows"]["tip.v"])) < 1e-6
    fixed = build_model("likins", hub=HubMotion(Omega_s=6.0), fixed={"spinup.Omega_s": 6.0})
    assert fixed.parameters[fixed.parameter_names.index("likins.Omega")].follows is None
