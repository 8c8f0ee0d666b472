"""Model Exchange under an importer's defaults: the unit's description says how stiff its
state equations are, and the non-stiff form runs Kane's spin-up under FMPy's CVode."""

from __future__ import annotations

import re

import fmpy
import numpy as np
import pytest

from fmubeam.fmu import build_fmu
from fmubeam.fmu.build import generate_unit_sources
from fmubeam.fmu.defaults import RK4_STABLE, largest_eigenvalue
from fmubeam.model.assembly import build_model
from fmubeam.model.hub import HubMotion
from fmubeam.model.modes import Modes
from fmubeam.studies.reference import load_converged


def kane_model(field: str):
    modes = Modes(inplane=4, axial=1, axial_field=field)
    return build_model("kane", "kane1987", HubMotion(kind="spinup"), modes, outputs=("tip.v",))


def description_of(model) -> str:
    text = generate_unit_sources(model).model_description
    return re.search(r'description="([^"]*)"', text).group(1)


def test_the_description_says_what_model_exchange_costs() -> None:
    """With the axial field as states the explicit step bound is that of the axial mode
    (2.5 / |λ|, |λ| near Kane's first axial frequency, 759 rad/s) and the description names
    the non-stiff form; quasi-static, the bound is the bending modes' and no advice."""
    for field, advice in (("dynamic", True), ("quasi_static", False)):
        model = kane_model(field)
        text = description_of(model)
        bound = RK4_STABLE / largest_eigenvalue(model)
        assert f"explicit solver needs steps below {bound:.2g} s" in text
        assert ("axial_field = quasi_static" in text) == advice


@pytest.mark.slow
def test_the_quasi_static_unit_runs_model_exchange_with_fmpy_defaults(fmu_cache_dir) -> None:
    """FMPy's simulate_fmu(fmi_type="ModelExchange") with its default options integrates the
    non-stiff unit over the 30 s spin-up without a solver failure, at the error against the
    converged reference that the same unit has in Co-Simulation (the 4-mode model's own,
    about 2e-4 m; within a quarter of it)."""
    path = build_fmu(kane_model("quasi_static"), cache_dir=fmu_cache_dir)
    reference = load_converged("kane_4")
    errors = {}
    for fmi_type in ("CoSimulation", "ModelExchange"):
        result = fmpy.simulate_fmu(path, stop_time=30.0, fmi_type=fmi_type, output=["tip.v"])
        assert result["time"][-1] == pytest.approx(30.0)
        exact = np.interp(result["time"], reference.t, reference.tip_v)
        errors[fmi_type] = np.max(np.abs(result["tip.v"] - exact))
    assert errors["ModelExchange"] < 1.25 * errors["CoSimulation"]
