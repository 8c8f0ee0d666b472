"""The stability map's prediction against runs of the master.

The settled slew (bus, two appendages, PD controller, wheel) is linearised at the end of
an accurate run; the eigenvalues of Jacobi's macro step with inputs held give the largest
stable step H*. A run at 0.9 H* must let the attitude error decay, a run at 1.1 H* must
let it grow, per 25 s, by the factor the largest eigenvalue predicts (the oscillation is
1e-5 rad: the loop is linear there to far better than the 2 % asked). Further checks:
the step map and the coupled matrix of two integrators against their closed forms.
"""

from __future__ import annotations

import itertools
import os

import numpy as np
import pytest

from fmubeam.studies import spacecraft
from fmubeam.studies.cosim import CoSimulation
from fmubeam.studies.cosim import stability as st

SETTLED = 60.0
HORIZON = 150.0
WINDOW = 25.0


@pytest.fixture(scope="module")
def settled_slew(fmu_cache_dir):
    cache = os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir
    system = spacecraft.slew_system(spacecraft.build_units(appendages=2, cache_dir=cache))
    with CoSimulation(system) as master:
        reference = master.run(SETTLED, 0.005, "jacobi", "linear",
                               record=st.recorded_variables(system))  # fmt: skip
    points = st.linearize_system(system, reference, [SETTLED])
    return system, st.LinearLoop(st.Loop.of(system), points, HORIZON)


def attitude_error_peaks(system, step: float) -> list[float]:
    """Largest |θ − 0.5| over consecutive windows of a long Jacobi run at ``step``."""
    with CoSimulation(system) as master:
        result = master.run(HORIZON, step, "jacobi", "constant", record={"bus": ["bus.theta"]})
    error, time = np.abs(result["bus.bus.theta"] - 0.5), result["time"]
    return [error[(time >= a) & (time < a + WINDOW)].max() for a in (75.0, 100.0, 125.0)]


@pytest.mark.slow
def test_steps_just_inside_and_outside_the_boundary_behave_as_predicted(settled_slew):
    system, linear = settled_slew
    boundary = linear.largest_stable_step("jacobi", "constant")
    assert 1e-3 < boundary < 5e-3  # the 0.005 s is outside
    assert not linear.stable(0.005, "jacobi", "constant")
    inside = HORIZON / round(HORIZON / (0.9 * boundary))
    outside = HORIZON / round(HORIZON / (1.1 * boundary))
    assert linear.stable(inside, "jacobi", "constant")
    assert not linear.stable(outside, "jacobi", "constant")

    peaks = attitude_error_peaks(system, inside)
    assert peaks[2] < peaks[1] < peaks[0]

    peaks = attitude_error_peaks(system, outside)
    matrix = st.step_matrix(linear.loop, linear.points[0], outside, "jacobi", "constant")
    predicted = st.growth(matrix) ** (WINDOW / outside)
    assert predicted > 1.1
    for earlier, later in itertools.pairwise(peaks):
        assert later / earlier == pytest.approx(predicted, rel=0.02)


@pytest.mark.slow
def test_iterative_and_linear_coupling_widen_the_stable_region(settled_slew):
    _, linear = settled_slew
    constant = linear.largest_stable_step("jacobi", "constant")
    assert linear.largest_stable_step("jacobi", "linear") > 3 * constant
    assert linear.largest_stable_step("iterative", "linear") == st.LARGEST_STEP


def test_coupled_matrix_of_two_integrators():
    """Two integrators ẋ = u, y = x, each fed the other's output: ẋ_a = x_b, ẋ_b = x_a."""
    first = st.UnitLinearization(("x",), ("u",), ("y",), np.zeros((1, 1)), np.ones((1, 1)),
                                 np.ones((1, 1)), np.zeros((1, 1)))  # fmt: skip
    system_loop = st.Loop(
        sources=[("a", "y"), ("b", "y")],
        inputs={"a": ["u"], "b": ["u"]},
        feeds={"a": [1], "b": [0]},
    )
    linears = {"a": first, "b": first}
    # ẋ_a = x_b, ẋ_b = x_a: eigenvalues ±1
    eigenvalues = np.sort(np.linalg.eigvals(st.coupled_matrix(system_loop, linears)).real)
    np.testing.assert_allclose(eigenvalues, [-1.0, 1.0], atol=1e-14)
    # Jacobi with inputs held: z⁺ = [[1, H], [H, 1]] z in the states; eigenvalues 1 ± H
    matrix = st.step_matrix(system_loop, linears, 0.1, "jacobi", "constant")
    assert st.growth(matrix) == pytest.approx(1.1, rel=1e-12)
    # the loop's own growth exp(H) exceeds Jacobi's 1 + H: stable in the map's sense
    assert st.LinearLoop(system_loop, [linears], 10.0).stable(0.1, "jacobi", "constant")


def test_the_map_is_written_between_its_markers(tmp_path):
    from fmubeam.studies.cosim import System
    from fmubeam.studies.spacecraft.stability import BEGIN, END, SystemMap, write_map

    largest = dict.fromkeys(st.MAP_METHODS, 0.02)
    largest[("jacobi", "constant")] = 0.003
    system = System("toy", units={}, connections=[], step_size=0.01, explicit_step_size=0.001)
    entry = SystemMap(system, st.StabilityMap("toy", (1.0,), largest))
    assert entry.own_margin == pytest.approx(2.0)  # iterative, 0.02 / 0.01
    assert entry.explicit_margin == pytest.approx(3.0)
    document = tmp_path / "doc.md"
    document.write_text(f"before\n{BEGIN}\nold\n{END}\nafter\n")
    text = write_map([entry], document).read_text()
    assert text.startswith("before\n") and text.endswith("after\n") and "old" not in text
    assert (
        "| toy | 0.003 | 0.02 | 0.02 | 0.02 | 0.02 | iterative 0.01 s (2) | 0.001 s (3) |" in text
    )
    assert "| toy, jacobi, constant | ✓ | ✓ | ✓ | ✓ | ✓ | ✗ |" in text


def test_the_stability_command_refuses_an_unknown_system(capsys):
    from fmubeam.cli import EXIT_USAGE, main

    assert main(["stability", "slew", "nothing"]) == EXIT_USAGE
    assert "unknown systems ['nothing']" in capsys.readouterr().err
