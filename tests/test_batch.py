"""Batch runs: sweeps agree with single runs, failures are recorded, sweeps resume.

Units are Kane's spin-up beam with two in-plane modes (kane and conventional), built once
per session (or taken from ``$FMUBEAM_CACHE``); runs stop at 20 s to stay fast.
"""

from __future__ import annotations

import csv
import math
import multiprocessing
import os
from pathlib import Path

import numpy as np
import pytest

from fmubeam.cli import main as fmubeam
from fmubeam.cli.sweep import parse_values
from fmubeam.model.modes import Modes
from fmubeam.runtime.simulate import simulate
from fmubeam.studies import batch, metrics
from fmubeam.studies.batch import FAILED, OK, build_units, sweep

STOP = 20.0
INTERVAL = 0.05
OMEGAS = [2.0, 4.0, 6.0, 10.0]


@pytest.fixture(scope="module")
def cache_dir(fmu_cache_dir: Path) -> Path:
    return Path(os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir)


@pytest.fixture(scope="module")
def units(cache_dir: Path) -> dict[str, Path]:
    return build_units(["kane", "conventional"], modes=Modes(inplane=2), cache_dir=cache_dir)


def same(a: object, b: object) -> bool:
    """Equal, or both NaN."""
    return a == b or (isinstance(a, float) and isinstance(b, float) and a != a and b != b)


def same_rows(a: list[dict], b: list[dict], ignore: tuple[str, ...] = ()) -> bool:
    return len(a) == len(b) and all(
        x.keys() == y.keys() and all(same(x[c], y[c]) for c in x if c not in ignore)
        for x, y in zip(a, b, strict=True)
    )


def values_of(rows: list[dict], name: str) -> np.ndarray:
    return np.array([r[name] for r in rows], dtype=float)


@pytest.mark.parametrize("workers", [1, 2])
def test_sweep_gives_the_values_of_single_runs(units: dict[str, Path], workers: int) -> None:
    kane = {"kane": units["kane"]}
    grid = {"spinup.Omega_s": [4.0, 10.0], "spinup.T_s": [10.0, 15.0]}
    rows = sweep(kane, grid, stop_time=STOP, output_interval=INTERVAL, workers=workers,
                 samples={"tip.v": [12.5]}, chunk_size=1)  # fmt: skip
    assert [(r["spinup.Omega_s"], r["spinup.T_s"]) for r in rows] == [
        (4.0, 10.0), (4.0, 15.0), (10.0, 10.0), (10.0, 15.0)
    ]  # fmt: skip
    for row in rows:
        assert row["status"] == OK and row["message"] == "" and row["end_time"] == STOP
        start = {"spinup.Omega_s": row["spinup.Omega_s"], "spinup.T_s": row["spinup.T_s"]}
        single = simulate(units["kane"], start_values=start, stop_time=STOP,
                          output_interval=INTERVAL)  # fmt: skip
        t, tip_v = single["time"], single["tip.v"]
        after = t >= row["spinup.T_s"] - 1e-9
        # the same numbers as the metrics of the single run, which are read off its samples
        assert row["peak_tip_v"] == pytest.approx(metrics.peak(t, tip_v)[0], rel=1e-10)
        assert abs(row["peak_tip_v"]) >= np.max(np.abs(tip_v))  # refined between samples
        assert abs(row["peak_tip_v"]) < 1.001 * np.max(np.abs(tip_v))
        assert row["residual_amplitude_tip_v"] == pytest.approx(
            0.5 * np.ptp(tip_v[after]), rel=1e-10
        )
        assert row["peak_tip_u"] == pytest.approx(metrics.peak(t, single["tip.u"])[0], rel=1e-10)
        assert row["peak_hub_torque"] == pytest.approx(
            metrics.peak(t, single["hub.torque"])[0], rel=1e-10
        )
        assert row["final_hub_omega"] == pytest.approx(single["hub.omega"][-1], rel=1e-12)
        assert row["tip.v@12.5"] == pytest.approx(tip_v[np.argmin(abs(t - 12.5))], rel=1e-10)
        assert row["wall_time"] > 0
    # the residual is a small fraction of the peak for a stiffening formulation
    residual, peak = values_of(rows, "residual_amplitude_tip_v"), values_of(rows, "peak_tip_v")
    assert np.all(residual < 0.1 * np.abs(peak))
    if workers == 2:
        assert len({r["worker"] for r in rows}) >= 1


def test_failing_runs_are_recorded_and_the_others_complete(units: dict[str, Path]) -> None:
    # conventional diverges once the spin passes the first bending frequency (3.8 rad/s);
    # one Dormand-Prince step per 1 s communication step is too few: the unit discards
    sets = [{}, {"solver.max_steps": 1}]
    rows = sweep(units, {"spinup.Omega_s": [2.0, 10.0]}, parameter_sets=sets, stop_time=STOP,
                 output_interval=1.0, bounds={"tip.v": 5.0}, workers=2)  # fmt: skip
    status = {(r["unit"], r["spinup.Omega_s"], r["solver.max_steps"] == 1): r for r in rows}
    assert len(rows) == 8
    for (unit, omega, starved), row in status.items():
        expected_failure = starved or (unit == "conventional" and omega == 10.0)
        assert row["status"] == (FAILED if expected_failure else OK), row
        if not expected_failure:
            assert row["end_time"] == STOP and math.isfinite(row["peak_tip_v"])
            continue
        assert row["message"] and math.isnan(row["peak_tip_v"])
        assert 0.0 <= row["end_time"] < STOP
    diverged = status[("conventional", 10.0, False)]
    assert "diverged: |tip.v|" in diverged["message"] and "bound 5" in diverged["message"]
    starved = status[("kane", 10.0, True)]["message"]
    assert "step from t = 0 s failed" in starved and "solver.max_steps" in starved, starved
    assert "discard" in starved


def test_time_limit_stops_a_long_run(units: dict[str, Path]) -> None:
    # 2000 communication steps at 1 ms take far longer than 1 µs
    (row,) = sweep({"kane": units["kane"]}, {"spinup.Omega_s": [4.0]}, stop_time=2.0,
                   output_interval=0.001, time_limit=1e-6)  # fmt: skip
    assert row["status"] == FAILED and "time limit" in row["message"]
    assert 0.0 < row["end_time"] < 2.0


def test_interrupted_sweep_resumes_without_repeating_or_losing_runs(
    units: dict[str, Path], tmp_path: Path
) -> None:
    output = tmp_path / "sweep.csv"
    grid = {"spinup.Omega_s": OMEGAS, "spinup.T_s": [10.0, 15.0]}
    options = dict(stop_time=STOP, output_interval=INTERVAL, output=output, workers=2,
                   chunk_size=2, bounds={"tip.v": 5.0})  # fmt: skip
    first: list[str] = []

    def stop_after_five(rows: list[dict]) -> None:
        first.extend(r["key"] for r in rows)
        if len(first) >= 5:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(units, grid, on_rows=stop_after_five, **options)
    assert 5 <= len(first) < 16
    with output.open("a") as handle:  # a row cut short by the interruption
        handle.write("0123456789abcdef,kane,4.0,1")

    second: list[str] = []
    rows = sweep(units, grid, on_rows=lambda rows: second.extend(r["key"] for r in rows),
                 **options)  # fmt: skip
    assert not set(first) & set(second)
    assert len(first) + len(second) == len(rows) == 16
    assert {r["key"] for r in rows} == set(first) | set(second)
    with output.open(newline="") as handle:
        stored = list(csv.DictReader(handle))
    assert sorted(r["key"] for r in stored) == sorted(r["key"] for r in rows)

    # the rows read back from the file equal those of a fresh sweep
    fresh = sweep(units, grid, **{**options, "output": None})
    assert same_rows(rows, fresh, ignore=("wall_time", "cpu_time", "worker"))

    # a third call has nothing left to do
    third: list[dict] = []
    again = sweep(units, grid, on_rows=third.extend, **options)
    assert third == [] and same_rows(again, rows)


def test_worker_crash_restarts_the_pool_and_fails_only_the_crashing_run(
    units: dict[str, Path], monkeypatch: pytest.MonkeyPatch
) -> None:
    if multiprocessing.get_start_method() != "fork":
        pytest.skip("the crash is injected through a patch that forked workers inherit")
    real_run = batch.UnitSession.run

    def crash_at_seven(self, parameters, settings):
        if parameters.get("spinup.Omega_s") == 7.0:
            os._exit(3)
        return real_run(self, parameters, settings)

    monkeypatch.setattr(batch.UnitSession, "run", crash_at_seven)
    rows = sweep({"kane": units["kane"]}, {"spinup.Omega_s": [2.0, 3.0, 5.0, 7.0, 8.0, 9.0]},
                 stop_time=5.0, output_interval=0.1, workers=2, chunk_size=2)  # fmt: skip
    failed = [r for r in rows if r["status"] != OK]
    assert [r["spinup.Omega_s"] for r in failed] == [7.0]
    assert "crashed" in failed[0]["message"]
    assert all(math.isfinite(r["peak_tip_v"]) for r in rows if r["status"] == OK)


@pytest.mark.slow
def test_sweep_on_a_dask_cluster_of_separate_processes(
    units: dict[str, Path], tmp_path: Path
) -> None:
    """A scheduler and two workers started as their own processes on the loopback
    interface, each worker in its own empty folder with its own empty unit cache: the
    sweep ships the units' bytes, each worker keeps them once under their SHA-256, and the
    rows equal those of a run in this process."""
    pytest.importorskip("dask.distributed", reason="dask.distributed is not installed")
    from fmubeam.studies.batch.loopback import loopback_cluster

    grid = {"spinup.Omega_s": [2.0, 10.0, 4.0, 6.0]}
    options = dict(stop_time=STOP, output_interval=INTERVAL, bounds={"tip.v": 5.0})
    with loopback_cluster(2, tmp_path / "cluster") as cluster:
        on_dask = sweep(units, grid, scheduler=cluster.address, chunk_size=1, **options)
    here = sweep(units, grid, workers=1, **options)
    assert [r["status"] for r in on_dask] == [r["status"] for r in here]
    assert FAILED in [r["status"] for r in here]
    for a, b in zip(on_dask, here, strict=True):
        assert a["key"] == b["key"] and a["message"] == b["message"]
        np.testing.assert_equal(a["peak_tip_v"], b["peak_tip_v"])
    digests = {batch.executors.unit_digest(Path(path).read_bytes()) for path in units.values()}
    shipped = [
        {p.stem for p in (folder / "cache" / "shipped").glob("*.fmu")}
        for folder in cluster.worker_folders
        if (folder / "cache" / "shipped").is_dir()
    ]
    assert shipped and all(names <= digests for names in shipped)
    assert set().union(*shipped) == digests  # every unit reached a worker as bytes
    assert {r["worker"] for r in on_dask} != {r["worker"] for r in here}


def test_a_shipped_unit_runs_where_its_path_does_not_exist(
    units: dict[str, Path], tmp_path: Path
) -> None:
    data = units["kane"].read_bytes()
    digest = batch.executors.unit_digest(data)
    run = batch.Run(key="k", unit="kane", fmu_path="/nowhere/kane.fmu",
                    parameters={"spinup.Omega_s": 4.0})  # fmt: skip
    settings = batch.RunSettings(stop_time=STOP, output_interval=INTERVAL)
    (row,) = batch.executors.run_shipped_chunk(
        [run], settings, {"/nowhere/kane.fmu": (digest, data)}
    )
    assert row["status"] == OK
    with pytest.raises(ValueError, match="does not match its digest"):
        batch.executors.shipped_unit_path(digest, data + b"x", tmp_path)
    first = batch.executors.shipped_unit_path(digest, data, tmp_path)
    assert Path(first).read_bytes() == data
    assert batch.executors.shipped_unit_path(digest, data, tmp_path) == first


def test_unknown_parameter_is_refused_before_any_run(units: dict[str, Path]) -> None:
    with pytest.raises(ValueError, match=r"no settable variable beam\.XY"):
        sweep(units, {"beam.XY": [1.0]})


def test_grid_values_and_points() -> None:
    assert parse_values("1:2:0.25") == [1.0, 1.25, 1.5, 1.75, 2.0]
    assert parse_values("1:12:0.5")[-1] == 12.0 and len(parse_values("1:12:0.5")) == 23
    assert parse_values("4, 6,10") == [4.0, 6.0, 10.0]
    assert parse_values("kane,vigneron") == ["kane", "vigneron"]
    assert batch.grid_points({"a": [1, 2], "b": [3]}) == [{"a": 1, "b": 3}, {"a": 2, "b": 3}]
    table = batch.to_structured_array([{"unit": "kane", "x": 1.0, "n": 2}])
    assert table.dtype.names == ("unit", "x", "n") and table["x"][0] == 1.0


def test_sweep_command_writes_the_table_and_the_plot(
    units: dict[str, Path], cache_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FMUBEAM_CACHE", str(cache_dir))
    from matplotlib.figure import Figure

    labels, savefig = [], Figure.savefig

    def recording_savefig(figure, *args, **kwargs):
        labels.extend((axes.get_xlabel(), axes.get_ylabel()) for axes in figure.axes[:1])
        return savefig(figure, *args, **kwargs)

    monkeypatch.setattr(Figure, "savefig", recording_savefig)
    status = fmubeam([
        "-q", "sweep", "--grid", "spinup.Omega_s=2:6:2", "--grid", "formulation=kane,conventional",
        "--modes", "2", "--stop-time", "10", "--output-interval", "0.1", "--bound", "tip.v=5",
        "--at", "tip.v=5", "--workers", "1", "-o", str(tmp_path),
    ])  # fmt: skip
    # conventional (no stiffening) diverges past its critical spin: its 6 rad/s run fails
    # the bound, so the sweep finished with a failed run (exit 3)
    assert status == 3
    with (tmp_path / "sweep.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert len(rows) == 6 and {r["unit"] for r in rows} == {"kane", "conventional"}
    # every column with a physical quantity names its unit, the unit's own for parameters
    for column in ("spinup.Omega_s [rad/s]", "peak_tip_v [m]", "peak_hub_torque [N.m]",
                   "final_hub_omega [rad/s]", "tip.v@5 [m]", "wall_time [s]"):  # fmt: skip
        assert column in rows[0], column
    assert "unit" in rows[0] and "status" in rows[0]  # words have none
    # the summary is the signed peak: the tip lags the spin-up (negative v)
    assert all(float(r["peak_tip_v [m]"]) < 0 for r in rows if r["unit"] == "kane")
    assert (tmp_path / "sweep.png").stat().st_size > 10_000
    assert labels == [("spinup.Omega_s [rad/s]", "peak_tip_v [m]")]  # the plot's axes too


def test_sweep_command_loads_a_scene(
    cache_dir: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    monkeypatch.setenv("FMUBEAM_CACHE", str(cache_dir))
    scene = tmp_path / "small_spinup.toml"
    scene.write_text(
        'name = "small_spinup"\nformulation = ["kane", "conventional"]\n'
        'outputs = ["tip.u", "tip.v", "hub.omega", "hub.torque"]\n'
        '[beam]\npreset = "kane1987"\n[hub]\nkind = "spinup"\nOmega_s = 4.0\nT_s = 5.0\n'
        "[modes]\ninplane = 2\n[simulation]\nstop_time = 8.0\noutput_interval = 0.1\n"
    )
    status = fmubeam([
        "sweep", str(scene), "--grid", "spinup.Omega_s=2,10", "--grid", "formulation=kane",
        "--workers", "1", "--no-progress", "--plot", "residual_amplitude_tip_v",
        "-o", str(tmp_path),
    ])  # fmt: skip
    assert status == 0
    with (tmp_path / "sweep.csv").open(newline="") as handle:
        rows = list(csv.DictReader(handle))
    assert [(r["unit"], r["status"], r["end_time [s]"]) for r in rows] == [("kane", OK, "8.0")] * 2
    residual, peak = "residual_amplitude_tip_v [m]", "peak_tip_v [m]"
    assert all(float(r[residual]) < abs(float(r[peak])) for r in rows)


def test_parquet_next_to_the_csv(units: dict[str, Path], tmp_path: Path) -> None:
    pyarrow_parquet = pytest.importorskip("pyarrow.parquet", reason="pyarrow is not installed")
    rows = sweep({"kane": units["kane"]}, {"spinup.Omega_s": [2.0, 3.0]}, stop_time=2.0,
                 output=tmp_path / "sweep.csv")  # fmt: skip
    table = pyarrow_parquet.read_table(tmp_path / "sweep.parquet")
    assert table.column("key").to_pylist() == [r["key"] for r in rows]
