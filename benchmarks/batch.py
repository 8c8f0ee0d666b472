"""Batch runs: what a run costs through fmubeam.studies.batch against plain fmpy.simulate_fmu, how a
sweep scales from 1 to 2 workers, and a 1000-run sweep of Kane's spin-up beam in a
process pool, on a local Dask cluster and on a Dask cluster of a scheduler and two worker
processes on 127.0.0.1, each worker in its own empty folder and unit cache, which get the
unit as bytes (``fmubeam.studies.batch.loopback``).

    python -m benchmarks batch            # a few minutes on 2 cores
    python -m benchmarks batch --quick    # a smaller sweep, to check the script

Writes benchmarks/results/batch.csv (every measurement), batch_sweep.csv (the 1000-run
table), batch_sweep.png (peak tip deflection against Ω_s, one line per T_s) and
batch_overhead.png (wall time per run against communication steps).
"""

from __future__ import annotations

import argparse
import csv
import datetime as dt
import os
import platform
import sys
import tempfile
import time
from pathlib import Path

import fmpy
import numpy as np

from benchmarks.outputs import RESULTS_DIR
from fmubeam.studies.batch import (
    RunSettings,
    UnitSession,
    build_units,
    grid_points,
    plot_sweep,
    sweep,
)
from fmubeam.studies.batch.loopback import loopback_cluster

RESULTS = RESULTS_DIR  # benchmarks.outputs: untracked unless --update-results
STOP = 30.0
OUTPUTS = ["tip.u", "tip.v", "hub.omega", "hub.torque"]


def best_mean(function, repeats: int) -> float:
    """Mean wall time of ``repeats`` calls, the best of three rounds (less noise)."""
    rounds = []
    for _ in range(3):
        started = time.perf_counter()
        for _ in range(repeats):
            function()
        rounds.append((time.perf_counter() - started) / repeats)
    return min(rounds)


def per_run_costs(fmu: Path, records: list[dict]) -> dict[str, float]:
    """Fixed cost per run and cost per communication step, naive fmpy against a session."""
    start = {"spinup.Omega_s": 6.0}
    session = UnitSession(fmu)

    def naive(stop: float, interval: float) -> None:
        fmpy.simulate_fmu(str(fmu), start_values=start, stop_time=stop,
                          output_interval=interval, output=OUTPUTS)  # fmt: skip

    def reused(stop: float, interval: float) -> None:
        row = session.run(start, RunSettings(stop_time=stop, output_interval=interval))
        assert row["status"] == "ok", row

    results: dict[str, float] = {}
    # fixed cost: a run of one short communication step
    results["naive_fixed"] = best_mean(lambda: naive(1e-3, 1e-3), 20)
    results["session_fixed"] = best_mean(lambda: reused(1e-3, 1e-3), 200)
    # per step: slope of the wall time of a 30 s run against its number of steps
    steps, naive_times, session_times = [], [], []
    for interval in (0.1, 0.03, 0.01, 0.003, 0.001):
        steps.append(round(STOP / interval))
        naive_times.append(best_mean(lambda i=interval: naive(STOP, i), 2))
        session_times.append(best_mean(lambda i=interval: reused(STOP, i), 2))
        for path, value in (("naive", naive_times[-1]), ("session", session_times[-1])):
            records.append({"measurement": f"run_30s_{path}", "setting": f"{steps[-1]} steps",
                            "value": value, "unit": "s"})  # fmt: skip
    results["naive_per_step"] = float(np.polyfit(steps, naive_times, 1)[0])
    results["session_per_step"] = float(np.polyfit(steps, session_times, 1)[0])
    results["naive_run_0.05"] = best_mean(lambda: naive(STOP, 0.05), 5)
    results["session_run_0.05"] = best_mean(lambda: reused(STOP, 0.05), 5)

    # an FMU-state snapshot after initialisation against reset + set + initialise
    instance = session.unit.fmu
    vr = session.variables["spinup.Omega_s"].valueReference

    def reset_and_initialise() -> None:
        instance.reset()
        instance.setupExperiment(startTime=0.0)
        instance.setReal([vr], [6.0])
        instance.enterInitializationMode()
        instance.exitInitializationMode()

    reset_and_initialise()
    snapshot = instance.getFMUstate()
    results["reset_and_initialise"] = best_mean(reset_and_initialise, 2000)
    results["restore_snapshot"] = best_mean(lambda: instance.setFMUstate(snapshot), 2000)
    instance.freeFMUstate(snapshot)
    session.close()

    plot_overhead(steps, naive_times, session_times, RESULTS / "batch_overhead.png")
    return results


def plot_overhead(steps, naive_times, session_times, path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    figure, axes = plt.subplots(figsize=(6.5, 4.2), layout="constrained")
    axes.loglog(steps, np.array(naive_times) * 1e3, "o-", label="fmpy.simulate_fmu per run")
    axes.loglog(
        steps, np.array(session_times) * 1e3, "s-", label="fmubeam.studies.batch (reused instance)"
    )
    axes.set_xlabel("communication steps in a 30 s run of Kane's beam (Ω_s = 6 rad/s)")
    axes.set_ylabel("wall time per run (ms)")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend()
    figure.savefig(path, dpi=120)
    plt.close(figure)


def timed_sweep(units, grid, records: list[dict], label: str, **options) -> tuple[list, float]:
    first_result: list[float] = []
    started = time.perf_counter()

    def on_rows(rows) -> None:
        if not first_result:
            first_result.append(time.perf_counter() - started)

    rows = sweep(units, grid, on_rows=on_rows, **options)
    wall = time.perf_counter() - started
    failed = sum(r["status"] != "ok" for r in rows)
    run_time = sum(r["wall_time"] for r in rows)
    cpu_time = sum(r["cpu_time"] for r in rows)
    load = os.getloadavg()[0]
    print(f"  {label}: {len(rows)} runs in {wall:.2f} s ({failed} failed), "
          f"first result after {first_result[0]:.2f} s, sum of run wall times "
          f"{run_time:.2f} s, of run CPU times {cpu_time:.2f} s, load average {load:.1f}",
          flush=True)  # fmt: skip
    for name, value, unit in (("wall_time", wall, "s"), ("first_result", first_result[0], "s"),
                              ("sum_of_run_times", run_time, "s"),
                              ("sum_of_run_cpu_times", cpu_time, "s"), ("runs", len(rows), ""),
                              ("failed", failed, ""), ("load_average_1min", load, "")):  # fmt: skip
        records.append({"measurement": f"{label}_{name}", "setting": "", "value": value,
                        "unit": unit})  # fmt: skip
    return rows, wall


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="a 100-run sweep instead of 1000")
    parser.add_argument("--no-dask", action="store_true")
    parser.add_argument(
        "--executors",
        action="store_true",
        help="only the 1000-run sweep on the pool and the Dask clusters",
    )
    parser.add_argument("--rounds", type=int, default=2, help="rounds of --executors")
    args = parser.parse_args()
    if args.executors:
        return executors_only(args.rounds)
    RESULTS.mkdir(parents=True, exist_ok=True)
    records: list[dict] = []

    print(
        f"load average at the start: {os.getloadavg()[0]:.1f} (other work on the machine "
        "slows the runs down and hides the speed-up of a second worker)"
    )
    print(f"{platform.uname()}\nPython {sys.version.split()[0]}, fmpy {fmpy.__version__}, "
          f"{os.cpu_count()} cores, {dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC")  # fmt: skip
    started = time.perf_counter()
    units = build_units(["kane"], outputs=OUTPUTS)
    print(f"unit: {units['kane'].name} (built or cached in {time.perf_counter() - started:.1f} s; "
          f"4 in-plane modes, 1 axial, the default solver chosen from the model)")  # fmt: skip

    print("per-run cost, Kane's beam, Ω_s = 6 rad/s, one process:")
    costs = per_run_costs(units["kane"], records)
    for name, value in costs.items():
        records.append({"measurement": name, "setting": "", "value": value, "unit": "s"})
    print(f"  fixed cost per run: fmpy.simulate_fmu {costs['naive_fixed'] * 1e3:.2f} ms, "
          f"reused instance {costs['session_fixed'] * 1e6:.0f} µs "
          f"(ratio {costs['naive_fixed'] / costs['session_fixed']:.0f})")  # fmt: skip
    print(f"  cost per communication step (solver included): fmpy.simulate_fmu "
          f"{costs['naive_per_step'] * 1e6:.1f} µs, reused instance "
          f"{costs['session_per_step'] * 1e6:.1f} µs "
          f"(ratio {costs['naive_per_step'] / costs['session_per_step']:.2f})")  # fmt: skip
    print(f"  30 s run at 0.05 s: fmpy.simulate_fmu {costs['naive_run_0.05'] * 1e3:.1f} ms, "
          f"reused instance {costs['session_run_0.05'] * 1e3:.1f} ms "
          f"(ratio {costs['naive_run_0.05'] / costs['session_run_0.05']:.2f})")  # fmt: skip
    print(f"  reset + set + initialise {costs['reset_and_initialise'] * 1e6:.1f} µs, "
          f"restoring an FMU-state snapshot {costs['restore_snapshot'] * 1e6:.2f} µs")  # fmt: skip

    print("cost of a task: 400 runs of one 1 ms step (about 0.1 ms of work each):")
    tiny = {"spinup.Omega_s": [1.0 + 0.01 * i for i in range(400)]}
    for label, chosen in (("in_process", {"workers": 1}),
                          ("pool_chunk_1", {"workers": 2, "chunk_size": 1}),
                          ("pool_chunk_32", {"workers": 2, "chunk_size": 32})):  # fmt: skip
        started = time.perf_counter()
        sweep(units, tiny, stop_time=1e-3, output_interval=1e-3, **chosen)
        wall = time.perf_counter() - started
        print(f"  {label}: {wall:.3f} s, {wall / 400 * 1e3:.2f} ms per run "
              f"(pool start included)")  # fmt: skip
        records.append({"measurement": f"task_cost_{label}", "setting": "400 one-step runs",
                        "value": wall, "unit": "s"})  # fmt: skip

    omegas = np.arange(0.5, 20.0 + 1e-9, 0.5) if not args.quick else np.arange(1.0, 11.0, 1.0)
    spinup_times = np.arange(4.0, 16.0 + 1e-9, 0.5) if not args.quick else np.arange(5.0, 15.0, 1.0)
    grid = {"spinup.Omega_s": list(omegas), "spinup.T_s": list(spinup_times)}
    total = len(omegas) * len(spinup_times)
    options = dict(stop_time=STOP, output_interval=0.05, progress=False)

    print("scaling, the first 200 runs (every T_s for the first 8 Ω_s):")
    small = {"spinup.Omega_s": list(omegas[:8]), "spinup.T_s": list(spinup_times)}
    started, cpu_started = time.perf_counter(), time.process_time()
    for point in grid_points(small):
        fmpy.simulate_fmu(str(units["kane"]), start_values=point, stop_time=STOP,
                          output_interval=options["output_interval"], output=OUTPUTS)  # fmt: skip
    naive_wall, naive_cpu = time.perf_counter() - started, time.process_time() - cpu_started
    print(f"  fmpy.simulate_fmu loop: {len(grid_points(small))} runs in {naive_wall:.2f} s "
          f"(CPU {naive_cpu:.2f} s), load average {os.getloadavg()[0]:.1f}")  # fmt: skip
    records.append({"measurement": "scaling_naive_loop_wall_time", "setting": "",
                    "value": naive_wall, "unit": "s"})  # fmt: skip
    records.append({"measurement": "scaling_naive_loop_cpu_time", "setting": "",
                    "value": naive_cpu, "unit": "s"})  # fmt: skip
    _, in_process = timed_sweep(units, small, records, "scaling_in_process", workers=1,
                                **options)  # fmt: skip
    _, pool_2 = timed_sweep(units, small, records, "scaling_pool_2", workers=2, **options)
    print(
        f"  speed-up 1 -> 2 workers: {in_process / pool_2:.2f}; "
        f"fmpy.simulate_fmu loop / in-process sweep: {naive_wall / in_process:.2f}"
    )
    records.append({"measurement": "speedup_1_to_2_workers", "setting": "200 runs",
                    "value": in_process / pool_2, "unit": ""})  # fmt: skip

    print(f"sweep of {total} runs (Ω_s {omegas[0]:g}..{omegas[-1]:g} × T_s "
          f"{spinup_times[0]:g}..{spinup_times[-1]:g}, 30 s, output every 0.05 s):")  # fmt: skip
    output = RESULTS / "batch_sweep.csv"
    output.unlink(missing_ok=True)
    rows, pool_wall = executor_sweeps(units, grid, records, options, not args.no_dask, output)
    naive_estimate = total * costs["naive_run_0.05"]
    print(f"  naive fmpy.simulate_fmu, one process, estimated from the per-run cost: "
          f"{naive_estimate:.1f} s (ratio {naive_estimate / pool_wall:.2f})")  # fmt: skip
    records.append({"measurement": "sweep_naive_estimate", "setting": f"{total} runs",
                    "value": naive_estimate, "unit": "s"})  # fmt: skip
    plot_sweep(rows, x="spinup.Omega_s", y="peak_tip_v", path=RESULTS / "batch_sweep.png")
    write_records(records, RESULTS / "batch.csv")
    return 0


def write_records(records: list[dict], path: Path) -> None:
    with path.open("w", newline="") as handle:
        writer = csv.DictWriter(handle, ["measurement", "setting", "value", "unit"])
        writer.writeheader()
        writer.writerows(records)
    print(f"results in {path}")


def executor_sweeps(
    units,
    grid,
    records: list[dict],
    options: dict,
    with_dask: bool,
    output: Path | None = None,
    label: str = "",
) -> tuple[list, float]:
    """The sweep in a process pool of 2 and, with ``with_dask``, on a Dask LocalCluster of 2 and
    on a loopback cluster of 2 worker processes that get the unit as bytes; the pool's rows
    and wall time."""
    total = len(grid_points(grid))
    rows, pool_wall = timed_sweep(units, grid, records, f"sweep_pool_2{label}", workers=2,
                                  output=output, **options)  # fmt: skip
    walls = {"pool_2": pool_wall}
    if with_dask:
        try:
            import dask.distributed  # noqa: F401
        except ImportError:
            print("  dask.distributed is not installed: no Dask measurement")
            return rows, pool_wall
        dask_rows, walls["dask_local_2"] = timed_sweep(
            units, grid, records, f"sweep_dask_local_2{label}", scheduler="local", workers=2,
            **options)  # fmt: skip
        folder = tempfile.TemporaryDirectory(prefix="batch-loopback-")
        with folder, loopback_cluster(2, folder.name) as cluster:
            loop_rows, walls["dask_loopback_2"] = timed_sweep(
                units, grid, records, f"sweep_dask_loopback_2{label}", scheduler=cluster.address,
                **options)  # fmt: skip
        for name, other in (("LocalCluster", dask_rows), ("loopback cluster", loop_rows)):
            same = all(a["peak_tip_v"] == b["peak_tip_v"] for a, b in zip(rows, other,
                                                                          strict=True))  # fmt: skip
            print(f"  Dask {name}: identical values to the pool's: {same}")
    for name, wall in walls.items():
        print(f"  {name}: {total / wall:.1f} runs/s, wall time {wall / pool_wall:.2f} × the "
              f"pool's")  # fmt: skip
        records.append({"measurement": f"throughput_{name}{label}", "setting": f"{total} runs",
                        "value": total / wall, "unit": "runs/s"})  # fmt: skip
    return rows, pool_wall


def executors_only(rounds: int) -> int:
    """``--executors``: the 1000-run sweep on the three executors, ``rounds`` times in turn,
    into results/batch_executors.csv (the other results stay as they are)."""
    records: list[dict] = []
    units = build_units(["kane"], outputs=OUTPUTS)
    grid = {"spinup.Omega_s": list(np.arange(0.5, 20.0 + 1e-9, 0.5)),
            "spinup.T_s": list(np.arange(4.0, 16.0 + 1e-9, 0.5))}  # fmt: skip
    options = dict(stop_time=STOP, output_interval=0.05, progress=False)
    print(f"{platform.uname()}\nPython {sys.version.split()[0]}, {os.cpu_count()} cores, "
          f"{dt.datetime.now(dt.UTC):%Y-%m-%d %H:%M} UTC, load average "
          f"{os.getloadavg()[0]:.1f}; unit {units['kane'].name}")  # fmt: skip
    for round_ in range(rounds):
        print(f"round {round_ + 1} of {rounds}: {len(grid_points(grid))} runs")
        executor_sweeps(units, grid, records, options, True, label=f"_round{round_ + 1}")
    write_records(records, RESULTS / "batch_executors.csv")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
