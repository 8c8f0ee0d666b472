"""Where the runs of a sweep run: this process, a process pool or a Dask cluster.

A worker keeps one :class:`UnitSession` per unit (extracted once, one instance reused:
reset, set, initialise, step) and returns one row per run. Never an FMU object travels
(ctypes objects do not pickle): workers of a process pool get the path of the unit (one
machine), workers of a Dask cluster its bytes, scattered once and keyed by their SHA-256,
which each worker writes once into its own unit cache (``$FMUBEAM_CACHE/shipped``), so a
worker on another machine needs only fmubeam installed. Runs travel in chunks to
amortise the cost of a task. A worker process that crashes is replaced; the runs it had in
flight are rerun one at a time, and only a run that crashes a worker on its own is
recorded as failed. A pool worker ends when its parent does (even when the parent is
killed with SIGKILL), deletes its extracted units on SIGTERM, and leaves Ctrl-C to the
parent, which stops the workers when it is interrupted.
"""

from __future__ import annotations

import atexit
import contextlib
import dataclasses
import hashlib
import itertools
import math
import multiprocessing.util
import os
import shutil
import signal
import tempfile
import time
from collections.abc import Iterable, Iterator, Mapping, Sequence
from concurrent.futures import FIRST_COMPLETED, Future, ProcessPoolExecutor, wait
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any

import numpy as np
from fmpy.fmi1 import FMICallException

from fmubeam.fmu.cache import default_cache_dir
from fmubeam.fmu.processes import die_with_parent
from fmubeam.runtime.instance import UnitCallError, UnitInstance
from fmubeam.runtime.simulate import UnitStepError, run_cosimulation
from fmubeam.runtime.timegrid import time_grid
from fmubeam.studies import metrics
from fmubeam.studies.batch.plan import (
    FAILED,
    OK,
    SUMMARY_COLUMNS,
    Chunk,
    Row,
    Run,
    RunSettings,
    blank_values,
    sample_column,
    worker_name,
)

CRASH_MESSAGE = "the worker process crashed on this run (rerun alone, it crashed again)"


class UnitSession:
    """A worker's unit: one :class:`UnitInstance` that runs many parameter sets.

    The unit's log is kept by the instance (cleared at each run), so that a failing run can
    report why. A run after a failed one starts from ``fmi2Reset`` too; if the unit refuses
    the reset, the instance is replaced.
    """

    def __init__(self, fmu_path: str | os.PathLike) -> None:
        self.fmu_path = str(fmu_path)
        self.unit = UnitInstance(self.fmu_path, instance_name="fmubeam-batch", validate=False)
        self.variables = self.unit.variables
        experiment = self.unit.model_description.defaultExperiment
        self.default_stop_time = float(experiment.stopTime) if experiment else 1.0
        self.default_output_interval = (
            float(experiment.stepSize) if experiment and experiment.stepSize else None
        )

    def _fresh_unit(self) -> UnitInstance:
        """The instance, reset to the state right after instantiation (or a new one)."""
        try:
            self.unit.reset()
        except UnitCallError:
            directory = self.unit.directory
            self.unit.close()
            self.unit = UnitInstance(directory, instance_name="fmubeam-batch", validate=False)
        return self.unit

    def time_grid(self, settings: RunSettings) -> np.ndarray:
        """Communication points: a regular grid, the stop time and the sample times."""
        start = settings.start_time
        stop = settings.stop_time if settings.stop_time is not None else self.default_stop_time
        interval = settings.output_interval or self.default_output_interval or (stop - start) / 500
        return time_grid(start, stop, interval, include=[at for _, at in settings.samples])

    def run(self, parameters: Mapping[str, float | int], settings: RunSettings) -> Row:
        """Simulate once; returns the summary columns and the status columns."""
        started, cpu_started = time.perf_counter(), time.process_time()
        row = blank_values(settings)
        end_time = math.nan
        try:
            times = self.time_grid(settings)
            summary, end_time = self._simulate(parameters, settings, times)
            row.update(summary)
            row.update(status=OK, message="")
        except RunFailed as failure:
            end_time = failure.time
            row.update(status=FAILED, message=str(failure))
        except UnitStepError as error:
            end_time = error.time
            row.update(status=FAILED, message=f"step from t = {error.time:g} s failed: "
                       f"{_explain(error)}")  # fmt: skip
        except UnitCallError as error:
            row.update(status=FAILED, message=_explain(error))
        except Exception as error:  # a run must never stop the sweep
            row.update(status=FAILED, message=f"{type(error).__name__}: {error}")
        row["end_time"] = end_time
        row["wall_time"] = time.perf_counter() - started
        row["cpu_time"] = time.process_time() - cpu_started
        row["worker"] = worker_name()
        return row

    def _typed(self, parameters: Mapping[str, float | int]) -> dict[str, float | int]:
        for name in parameters:
            if name not in self.variables:
                raise ValueError(f"the unit has no variable {name!r}")
        return dict(parameters)

    def _simulate(
        self, parameters: Mapping[str, float | int], settings: RunSettings, times: np.ndarray
    ) -> tuple[dict[str, float], float]:
        deadline = math.inf if settings.time_limit is None else settings.time_limit
        deadline += time.perf_counter()
        recorded = list(dict.fromkeys(
            [o for _, o in SUMMARY_COLUMNS] + [n for n, _ in settings.samples]
            + [n for n, _ in settings.bounds]
        ))  # fmt: skip
        missing = [n for n, _ in (*settings.samples, *settings.bounds) if n not in self.variables]
        if missing:
            raise ValueError(f"the unit has no output {', '.join(missing)}")
        recorded = [n for n in recorded if n in self.variables]
        column = {name: i for i, name in enumerate(recorded)}
        bound_columns = np.array([column[n] for n, _ in settings.bounds], dtype=int)
        bound_limits = np.array([b for _, b in settings.bounds], dtype=float)

        def check(history: np.ndarray, first: int, end: int) -> None:
            """Finite outputs within their bounds (checked in blocks: cheaper)."""
            block = history[first:end]
            bad = ~np.isfinite(block).all(axis=1)
            if bound_columns.size:
                bad |= (np.abs(block[:, bound_columns]) > bound_limits).any(axis=1)
            if bad.any():
                k = first + int(np.argmax(bad))
                self._refuse(history[k], float(times[k]), recorded, settings.bounds,
                             bound_columns)  # fmt: skip
            if end < times.size and time.perf_counter() > deadline:
                raise RunFailed(
                    f"stopped at t = {times[end - 1]:g} s: longer than the time limit of "
                    f"{settings.time_limit:g} s of wall time",
                    float(times[end - 1]),
                )

        history = run_cosimulation(
            self._fresh_unit(), times, recorded, start_values=self._typed(parameters),
            monitor=check,
        )  # fmt: skip
        return self._summarise(history, column, times, parameters, settings), float(times[-1])

    @staticmethod
    def _refuse(
        values: np.ndarray,
        at_time: float,
        recorded: list[str],
        bounds: tuple[tuple[str, float], ...],
        bound_columns: np.ndarray,
    ) -> None:
        """Raise RunFailed for a row with a non-finite value or a value past its bound."""
        if not np.all(np.isfinite(values)):
            bad = recorded[int(np.flatnonzero(~np.isfinite(values))[0])]
            raise RunFailed(f"{bad} is not finite at t = {at_time:g} s", at_time)
        for (name, limit), index in zip(bounds, bound_columns, strict=True):
            if abs(values[index]) > limit:
                raise RunFailed(
                    f"diverged: |{name}| = {abs(values[index]):.4g} exceeds the bound "
                    f"{limit:g} at t = {at_time:g} s",
                    at_time,
                )

    def _summarise(
        self,
        history: np.ndarray,
        column: dict[str, int],
        times: np.ndarray,
        parameters: Mapping[str, float | int],
        settings: RunSettings,
    ) -> dict[str, float]:
        summary: dict[str, float] = {}

        def series(name: str) -> np.ndarray | None:
            return history[:, column[name]] if name in column else None

        tip_v, tip_u = series("tip.v"), series("tip.u")
        torque, omega = series("hub.torque"), series("hub.omega")
        if tip_v is not None:
            summary["peak_tip_v"] = metrics.peak(times, tip_v)[0]
            settle = settings.settle_time
            if settle is None:
                settle = parameters.get("spinup.T_s", self._start_value("spinup.T_s"))
            if settle is not None:
                summary["residual_amplitude_tip_v"] = metrics.residual_amplitude(
                    times, tip_v, settle
                )
        if tip_u is not None:
            summary["peak_tip_u"] = metrics.peak(times, tip_u)[0]
        if torque is not None:
            summary["peak_hub_torque"] = metrics.peak(times, torque)[0]
        if omega is not None:
            summary["final_hub_omega"] = float(omega[-1])
        for name, at in settings.samples:
            index = int(np.argmin(np.abs(times - at)))
            summary[sample_column(name, at)] = float(history[index, column[name]])
        return summary

    def _start_value(self, name: str) -> float | None:
        variable = self.variables.get(name)
        if variable is None or variable.start is None:
            return None
        return float(variable.start)

    def close(self) -> None:
        """Free the instance and delete the extracted files."""
        self.unit.close()


def _explain(error: UnitCallError) -> str:
    """The unit's last reason with the failed call: "<reason> (fmi2DoStep failed ...)"."""
    call = str(FMICallException(error.function, error.status))
    return f"{error.reasons[-1]} ({call})" if error.reasons else call


class RunFailed(Exception):
    """A run stopped before its end: a failing step, a non-finite output, a bound."""

    def __init__(self, message: str, at_time: float) -> None:
        super().__init__(message)
        self.time = at_time


_sessions: dict[str, UnitSession] = {}
_cleanup_registered_in: int | None = None  # pid of the process that registered the cleanup


def _close_sessions() -> None:
    while _sessions:
        _, session = _sessions.popitem()
        session.close()


# A forked worker must not close (and delete) the sessions of its parent.
os.register_at_fork(after_in_child=_sessions.clear)


def session_for(fmu_path: str) -> UnitSession:
    """This process's session of a unit, created (extracted) at first use."""
    global _cleanup_registered_in
    if _cleanup_registered_in != os.getpid():
        # Pool workers leave through os._exit, which skips atexit, and a forked child
        # starts with an empty finalizer registry: register both here, in this process.
        atexit.register(_close_sessions)
        multiprocessing.util.Finalize(None, _close_sessions, exitpriority=10)
        _cleanup_registered_in = os.getpid()
    session = _sessions.get(fmu_path)
    if session is None:
        session = _sessions[fmu_path] = UnitSession(fmu_path)
    return session


def run_chunk(runs: Sequence[Run], settings: RunSettings) -> list[Row]:
    """Run several runs in this process (a worker's task); one row per run, in order."""
    rows = []
    for run in runs:
        try:
            session = session_for(run.fmu_path)
        except Exception as error:
            row = blank_values(settings)
            row.update(status=FAILED, message=f"cannot load the unit: {error}", end_time=math.nan,
                       wall_time=0.0, cpu_time=0.0, worker=worker_name())  # fmt: skip
        else:
            row = session.run(run.parameters, settings)
        rows.append({"key": run.key, "unit": run.unit, **run.parameters, **row})
    return rows


SHIPPED_FOLDER = "shipped"  # under the worker's unit cache: units received as bytes


def unit_digest(data: bytes) -> str:
    """The key of a shipped unit: the SHA-256 of its bytes."""
    return hashlib.sha256(data).hexdigest()


def shipped_unit_path(digest: str, data: bytes, cache_dir: str | os.PathLike | None = None) -> str:
    """The local file of a unit received as bytes: written once per worker (atomically)
    into ``<cache>/shipped/<digest>.fmu`` and reused while its content matches."""
    if unit_digest(data) != digest:
        raise ValueError(f"the unit received does not match its digest {digest[:16]}…")
    folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
    target = folder / SHIPPED_FOLDER / f"{digest}.fmu"
    if target.is_file() and unit_digest(target.read_bytes()) == digest:
        return str(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle, temporary = tempfile.mkstemp(prefix=".shipped-", dir=target.parent)
    try:
        with os.fdopen(handle, "wb") as stream:
            stream.write(data)
        os.replace(temporary, target)
    except BaseException:
        with contextlib.suppress(FileNotFoundError):
            os.remove(temporary)
        raise
    return str(target)


def run_shipped_chunk(
    runs: Sequence[Run], settings: RunSettings, units: Mapping[str, tuple[str, bytes]]
) -> list[Row]:
    """:func:`run_chunk` on a worker that got the units as bytes: ``units`` maps each
    run's ``fmu_path`` (the name it had where the sweep started) to (digest, bytes)."""
    local = {}
    for path in dict.fromkeys(run.fmu_path for run in runs):
        digest, data = units[path]
        local[path] = shipped_unit_path(digest, data)
    return run_chunk([dataclasses.replace(r, fmu_path=local[r.fmu_path]) for r in runs], settings)


def _failed_rows(runs: Sequence[Run], settings: RunSettings, message: str) -> list[Row]:
    rows = []
    for run in runs:
        row: Row = {"key": run.key, "unit": run.unit, **run.parameters, **blank_values(settings)}
        row.update(status=FAILED, message=message, end_time=math.nan, wall_time=math.nan,
                   cpu_time=math.nan, worker="")  # fmt: skip
        rows.append(row)
    return rows


_worker_folder: str | None = None  # a pool worker's temporary folder (its extracted units)


def _worker_started(parent: int) -> None:
    """Initializer of a pool worker. Its units are extracted into a temporary folder of
    its own, deleted when it exits and on SIGTERM, which also ends it (the pool would turn
    an exception raised by the signal into a failed task, not an exit). It ends so when
    its parent ends, even by SIGKILL. Ctrl-C is left to the parent, which stops it."""
    global _worker_folder
    _worker_folder = tempfile.mkdtemp(prefix="fmubeam-worker-")
    tempfile.tempdir = _worker_folder
    multiprocessing.util.Finalize(None, _remove_worker_folder, exitpriority=5)
    signal.signal(signal.SIGTERM, _worker_terminated)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    die_with_parent(parent)


def _remove_worker_folder() -> None:
    if _worker_folder is not None:
        shutil.rmtree(_worker_folder, ignore_errors=True)


def _worker_terminated(number: int, frame: object) -> None:
    try:
        _close_sessions()
    finally:
        _remove_worker_folder()  # also what a unit being extracted or loaded left
        os._exit(128 + number)


def _new_pool(workers: int) -> ProcessPoolExecutor:
    return ProcessPoolExecutor(
        max_workers=workers, initializer=_worker_started, initargs=(os.getpid(),)
    )


def _stop_pool(pool: ProcessPoolExecutor) -> None:
    """Shut the pool down; workers still busy get SIGTERM (they clean up and exit) rather
    than being waited for."""
    processes = getattr(pool, "_processes", None) or {}
    for process in list(processes.values()):
        if process.is_alive():
            process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)


def run_in_process(chunks: Iterable[Chunk], settings: RunSettings) -> Iterator[list[Row]]:
    for chunk in chunks:
        yield run_chunk(chunk, settings)


def run_in_pool(
    chunks: Iterable[Chunk], settings: RunSettings, workers: int
) -> Iterator[list[Row]]:
    """A process pool; a crash (BrokenProcessPool) restarts it and reruns the runs then in
    flight one at a time, so that only a run that crashes a worker on its own fails."""
    pending = iter(chunks)
    in_flight: dict[Future, Chunk] = {}
    suspects: list[Run] = []
    pool = _new_pool(workers)
    finished = False
    try:
        while True:
            while len(in_flight) < 2 * workers and not suspects:
                chunk = next(pending, None)
                if chunk is None:
                    break
                in_flight[pool.submit(run_chunk, chunk, settings)] = chunk
            if not in_flight and not suspects:
                finished = True
                return
            if in_flight:
                done, _ = wait(in_flight, return_when=FIRST_COMPLETED)
                broken = False
                for future in done:
                    chunk = in_flight.pop(future)
                    try:
                        yield future.result()
                    except BrokenProcessPool:
                        broken = True
                        suspects.extend(chunk)
                if broken:  # every other future of a broken pool fails too
                    for future, chunk in in_flight.items():
                        try:
                            yield future.result()
                        except BrokenProcessPool:
                            suspects.extend(chunk)
                    in_flight.clear()
                    pool.shutdown(wait=True)
                    pool = _new_pool(workers)
                continue
            # Rerun the suspects alone, one at a time, to find the run that crashes.
            run = suspects.pop(0)
            try:
                yield pool.submit(run_chunk, [run], settings).result()
            except BrokenProcessPool:
                yield _failed_rows([run], settings, CRASH_MESSAGE)
                pool.shutdown(wait=True)
                pool = _new_pool(workers)
    finally:
        if finished:
            pool.shutdown(wait=True)
        else:  # interrupted (Ctrl-C, SIGTERM) or closed early: stop the workers now
            _stop_pool(pool)


def _dask_client(scheduler: str, workers: int):
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:
        raise ImportError(
            'a Dask scheduler needs dask.distributed: pip install "fmubeam[dask]" '
            '(or "dask[distributed]")'
        ) from None
    if scheduler == "local":
        import logging

        cluster = LocalCluster(
            n_workers=workers, threads_per_worker=1, processes=True,
            dashboard_address=None, silence_logs=logging.ERROR,
        )  # fmt: skip
        return Client(cluster), cluster
    return Client(scheduler), None


def run_on_dask(
    chunks: Iterable[Chunk], settings: RunSettings, workers: int, scheduler: str
) -> Iterator[list[Row]]:
    """A Dask cluster (``"local"``: a LocalCluster of ``workers`` processes). A chunk whose
    worker keeps dying (KilledWorker) is rerun as single runs; a single run that kills its
    workers fails."""
    from dask.distributed import as_completed
    from distributed.scheduler import KilledWorker

    client, cluster = _dask_client(scheduler, workers)
    slots = 2 * max(workers, len(client.scheduler_info().get("workers", {})) or 1)
    pending = iter(chunks)
    chunk_of: dict[Any, Chunk] = {}
    shipped: dict[str, tuple[str, Any]] = {}  # fmu_path -> (digest, future of the bytes)
    completed = as_completed()
    try:

        def submit(chunk: Chunk) -> None:
            for path in dict.fromkeys(run.fmu_path for run in chunk):
                if path not in shipped:
                    data = Path(path).read_bytes()
                    digest = unit_digest(data)
                    shipped[path] = (digest, client.scatter(data, hash=False))
            units = {run.fmu_path: shipped[run.fmu_path] for run in chunk}
            future = client.submit(run_shipped_chunk, chunk, settings, units, pure=False)
            chunk_of[future] = chunk
            completed.add(future)

        for chunk in itertools.islice(pending, slots):
            submit(chunk)
        for future in completed:
            chunk = chunk_of.pop(future)
            try:
                yield future.result()
            except KilledWorker:
                if len(chunk) > 1:
                    for run in chunk:
                        submit([run])
                else:
                    yield _failed_rows(chunk, settings, "Dask workers kept dying on this run "
                                       "(KilledWorker)")  # fmt: skip
            next_chunk = next(pending, None)
            if next_chunk is not None:
                submit(next_chunk)
    finally:
        for future in chunk_of:
            future.cancel()
        client.close()
        if cluster is not None:
            cluster.close()
