"""Concurrency, faults and big inputs: two sweeps into one folder, files other users read,
signals during builds and sweeps, parents killed with SIGKILL, builds too large to start,
cache entries of another unit, lock files that are links, malformed scenes and grids.

Each test is a row of docs/robustness.md, section 8 (and rows S27-S30 of section 1).
Signals and child processes are tested with tight timeouts on the tiny units of the
session's cache; a slow compiler is a shell script that sleeps.
"""

from __future__ import annotations

import contextlib
import csv
import os
import shutil
import signal
import subprocess
import sys
import textwrap
import time
import zipfile
from collections.abc import Callable, Iterator
from pathlib import Path

import pytest

import fmubeam.fmu.build as build
from fmubeam.cli import main as fmubeam
from fmubeam.fmu import build_fmu
from fmubeam.fmu.build import CacheNotWritableError
from fmubeam.fmu.files import LockFileError, locked, new_file_mode, open_lock_file
from fmubeam.model.modes import Modes
from fmubeam.studies.batch import SweepBusyError, build_units, sweep
from fmubeam.studies.batch.plan import column_units
from fmubeam.studies.batch.results import ResultsFile
from fmubeam.studies.scenes import SceneError, load_scene
from tests.test_fmu_units import oscillator_model, stiff_model

ROOT = Path(__file__).resolve().parent.parent
LINUX = sys.platform.startswith("linux")
SMALL_SCENE = textwrap.dedent(
    """\
    name = "tiny"
    formulation = "kane"
    outputs = ["tip.v"]
    [beam]
    preset = "kane1987"
    [hub]
    kind = "spinup"
    [modes]
    inplane = 1
    """
)


@pytest.fixture(scope="module")
def cache(fmu_cache_dir: Path) -> Path:
    return Path(os.environ.get("FMUBEAM_CACHE") or fmu_cache_dir)


@pytest.fixture(scope="module")
def oscillator_fmu(cache: Path) -> Path:
    return build_fmu(oscillator_model(), cache_dir=cache)


@pytest.fixture(scope="module")
def kane_unit(cache: Path) -> Path:
    """Kane's spin-up beam with two in-plane modes, the unit `fmubeam sweep --modes 2`
    builds (tests/test_batch.py builds the same)."""
    return build_units(["kane"], modes=Modes(inplane=2), cache_dir=cache)["kane"]


def wait_for(condition: Callable[[], object], timeout: float, what: str) -> object:
    """Poll ``condition`` until it is true; fail naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        time.sleep(0.05)
    pytest.fail(f"{what}: not within {timeout} s")


def children_of(pid: int) -> list[int]:
    """Process ids whose parent is ``pid`` (Linux /proc)."""
    found = []
    for entry in Path("/proc").iterdir():
        if entry.name.isdigit():
            try:
                fields = (entry / "stat").read_text().rsplit(")", 1)[1].split()
            except OSError:
                continue
            if int(fields[1]) == pid and fields[0] != "Z":
                found.append(int(entry.name))
    return found


def alive(pid: int) -> bool:
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except OSError:
        return False
    return state != "Z"


@pytest.fixture
def leftovers() -> Iterator[list[int]]:
    """Process ids a test starts: any still alive when the test ends (it failed) is killed,
    so that a failing test leaves no sweep, worker or compiler running."""
    pids: list[int] = []
    yield pids
    for pid in pids:
        if alive(pid):
            with contextlib.suppress(ProcessLookupError):
                os.kill(pid, signal.SIGKILL)


def as_in_a_terminal() -> None:
    """Give the child SIGINT's default action, as a shell gives its foreground commands.

    A process inherits an ignored SIGINT (a test session started in the background, under
    nohup or by a CI runner), and Python then keeps it ignored instead of raising
    KeyboardInterrupt: Ctrl-C would never reach the command under test. A command that is
    started with SIGINT ignored is meant not to stop on it, so the command is right to
    ignore it; the test has to start it as a terminal would.
    """
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def fmubeam_process(arguments: list[str], tmp: Path, **environment: str) -> subprocess.Popen:
    """``python -m fmubeam ARGUMENTS`` with this checkout, the session's unit cache and a
    temporary folder of its own (to see what it leaves behind)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp), **environment}
    return subprocess.Popen(
        [sys.executable, "-m", "fmubeam", *arguments], env=env, cwd=tmp,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
        preexec_fn=as_in_a_terminal,
    )  # fmt: skip


# -- scenes ----------------------------------------------------------------------------

_SCENE_HEAD = 'formulation = "kane"\n[beam]\npreset = "kane1987"\n[hub]\nkind = "spinup"\n'


@pytest.mark.parametrize(
    ("text", "words"),
    [
        pytest.param('formulation = "kane"\nx = ' + "[" * 100_000 + "]" * 100_000,
                     "nested too deeply", id="100 000 nested arrays"),
        pytest.param(_SCENE_HEAD + "[simulation]\nparameters = " + "{a = " * 5000 + "1"
                     + "}" * 5000, "nested too deeply", id="5000 nested inline tables"),
        pytest.param("x" + ".a" * 3000 + " = 1\n" + _SCENE_HEAD, "more than 32 parts",
                     id="a dotted key of 3000 parts"),
        pytest.param(_SCENE_HEAD + "[modes]\ninplane = " + "9" * 5001, "more digits",
                     id="a 5001-digit integer"),
        pytest.param(_SCENE_HEAD.replace('"kane1987"', '"kane1987"\nL = ' + "9" * 4000),
                     "beam.L = 99999", id="a 4000-digit length"),
        pytest.param(_SCENE_HEAD + "[solver]\nrtol = " + "9" * 4000, "solver.rtol = 9999",
                     id="a 4000-digit tolerance"),
        pytest.param(_SCENE_HEAD.replace('"kane1987"', '"kane1987"\nEI_shape = [1, ' + "9" * 4000
                     + "]"), "beam.EI_shape", id="a 4000-digit shape coefficient"),
        pytest.param('name = "bëam"\n' + _SCENE_HEAD, "ASCII", id="a non-ASCII name"),
        pytest.param(f'name = "{"a" * 300}"\n' + _SCENE_HEAD, "at most 64",
                     id="a 300-character name"),
    ],
)  # fmt: skip
def test_malformed_scene_is_a_named_scene_error_and_exits_2(
    tmp_path: Path, capsys: pytest.CaptureFixture, text: str, words: str
) -> None:
    path = tmp_path / "scene.toml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(SceneError) as caught:
        load_scene(path)
    message = str(caught.value)
    assert message.startswith(f"{path}: ") and words in message, message
    assert len(message) < 400, message  # the value is shown cut short
    assert fmubeam(["info", str(path)]) == 2
    assert f"fmubeam: error: {path}: " in capsys.readouterr().err


def test_scene_file_names_and_sizes_are_checked(tmp_path: Path) -> None:
    unnamed = tmp_path / "bëam.toml"  # no name key: the file's name is the scene's
    unnamed.write_text(_SCENE_HEAD, encoding="utf-8")
    with pytest.raises(SceneError, match=r"ASCII.*the scene has no name, so its file's is used"):
        load_scene(unnamed)
    huge = tmp_path / "huge.toml"
    huge.write_text(_SCENE_HEAD + "# " + "x" * (5 * 2**20) + "\n")
    with pytest.raises(SceneError, match="larger than 4 MiB"):
        load_scene(huge)


# -- files other users read, lock files, cache entries ---------------------------------


def other_user() -> tuple[int, int]:
    """uid and gid of an unprivileged account (root only): nobody, else one made with
    useradd."""
    import pwd

    if os.geteuid() != 0:
        pytest.skip("needs root to run code as another user")
    for name in ("nobody", "fmubeam-reader"):
        with contextlib.suppress(KeyError):
            account = pwd.getpwnam(name)
            return account.pw_uid, account.pw_gid
    if shutil.which("useradd") is None:
        pytest.skip("no unprivileged account and no useradd to make one")
    subprocess.run(["useradd", "--system", "--no-create-home", "fmubeam-reader"], check=True)
    account = pwd.getpwnam("fmubeam-reader")
    return account.pw_uid, account.pw_gid


def as_user(uid: int, gid: int, function: Callable[[], object]) -> tuple[int, str]:
    """Exit code and printed result of ``function()`` in a forked child that runs as the
    user ``uid`` (the interpreter and every module are already loaded: the other user
    needs no access to this Python installation, only to the files it is given)."""
    read_end, write_end = os.pipe()
    pid = os.fork()
    if pid == 0:
        code = 1
        try:
            os.close(read_end)
            os.setgroups([])
            os.setgid(gid)
            os.setuid(uid)
            assert os.geteuid() == uid != 0
            text, code = repr(function()), 0
        except BaseException as error:
            text = f"{type(error).__name__}: {error}"
        finally:
            os.write(write_end, text.encode())
            os._exit(code)
    os.close(write_end)
    with os.fdopen(read_end) as reader:
        output = reader.read()
    _, status = os.waitpid(pid, 0)
    return os.waitstatus_to_exitcode(status), output


def test_another_user_reads_a_shared_cache_and_the_delivered_units(tmp_path: Path) -> None:
    import tempfile

    uid, gid = other_user()
    shared = Path(tempfile.mkdtemp(prefix="fmubeam-shared-"))  # tmp_path is private
    try:
        shared.chmod(0o755)
        previous = os.umask(0o022)
        try:
            entry = build_fmu(oscillator_model(), cache_dir=shared / "cache")
            copy = build_fmu(oscillator_model(), shared / "o.fmu", cache_dir=shared / "cache")
        finally:
            os.umask(previous)
        for path in (entry, entry.with_suffix(".sha256"), copy):
            assert path.stat().st_mode & 0o777 == 0o644, path  # mkstemp gave 0600
        build.generate_unit_sources(oscillator_model())  # loads what it imports lazily
        work = shared / "work"  # the other user's temporary folder
        work.mkdir(mode=0o777)
        work.chmod(0o777)

        def read_as_other_user() -> tuple[str, int]:
            tempfile.tempdir = str(work)
            served = build_fmu(oscillator_model(), cache_dir=shared / "cache")
            with zipfile.ZipFile(copy) as archive:
                return str(served), len(archive.namelist())

        code, output = as_user(uid, gid, read_as_other_user)
        assert code == 0, output  # was: PermissionError on the .sha256 file
        assert output == repr((str(entry), len(zipfile.ZipFile(entry).namelist())))
        assert sorted(p.name for p in (shared / "cache").iterdir()) == sorted(
            [entry.name, entry.with_suffix(".sha256").name, entry.with_suffix(".lock").name]
        )  # the cache is read-only to the other user: it wrote nothing
    finally:
        shutil.rmtree(shared, ignore_errors=True)


def test_written_files_have_the_umask_mode(oscillator_fmu: Path, tmp_path: Path) -> None:
    from fmubeam.fmu.start_values import with_start_values
    from fmubeam.studies.cosim import System, write_ssp

    previous = os.umask(0o027)
    try:
        assert new_file_mode() == 0o640
        copy = build_fmu(oscillator_model(), tmp_path / "o.fmu", cache_dir=oscillator_fmu.parent)
        system = System(name="one", units={"osc": oscillator_fmu}, connections=[])
        ssp = write_ssp(system, tmp_path / "system.ssp")
        carrying = with_start_values(oscillator_fmu, {"c": 0.2}, tmp_path / "c.fmu")
    finally:
        os.umask(previous)
    assert copy.stat().st_mode & 0o777 == 0o640  # mkstemp gave 0600
    assert ssp.stat().st_mode & 0o777 == 0o640
    assert carrying.stat().st_mode & 0o777 == 0o640


def test_a_lock_file_that_is_a_link_is_replaced_not_followed(
    oscillator_fmu: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    cache = tmp_path / "cache"
    cache.mkdir()
    for suffix in (".fmu", ".sha256"):
        shutil.copy(oscillator_fmu.with_suffix(suffix), cache)
    elsewhere = tmp_path / "elsewhere" / "victim"
    elsewhere.parent.mkdir()
    lock = cache / oscillator_fmu.with_suffix(".lock").name
    lock.symlink_to(elsewhere)  # a dangling link: following it would create the victim
    assert build_fmu(oscillator_model(), cache_dir=cache) == cache / oscillator_fmu.name
    assert not elsewhere.exists() and not lock.is_symlink() and lock.is_file()
    assert "is a symbolic link" in caplog.text
    existing = tmp_path / "elsewhere" / "existing"
    existing.write_text("keep")
    lock.unlink()
    lock.symlink_to(existing)
    with locked(lock):
        pass
    assert existing.read_text() == "keep" and existing.stat().st_mode & 0o777 != 0
    fifo = tmp_path / "fifo.lock"
    os.mkfifo(fifo)
    with pytest.raises(LockFileError, match="not a regular file"):
        open_lock_file(fifo)


def test_a_build_waiting_for_another_builds_lock_says_so(
    oscillator_fmu: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture
) -> None:
    lock = tmp_path / "unit.lock"
    holder = subprocess.Popen(
        [sys.executable, "-c", "import fcntl, os, sys, time\n"
         f"fd = os.open({str(lock)!r}, os.O_RDWR | os.O_CREAT)\n"
         "fcntl.flock(fd, fcntl.LOCK_EX); print('locked', flush=True); time.sleep(1.5)"],
        stdout=subprocess.PIPE, text=True,
    )  # fmt: skip
    assert holder.stdout.readline().strip() == "locked"
    started = time.monotonic()
    with locked(lock, waiting="waiting for another process building unit.fmu"):
        waited = time.monotonic() - started
    holder.wait(timeout=10)
    assert "waiting for another process building unit.fmu" in caplog.text
    assert waited > 0.3  # it did wait for the holder


def test_another_units_entry_under_this_name_is_rebuilt_or_refused(
    oscillator_fmu: Path, cache: Path, tmp_path: Path, caplog: pytest.LogCaptureFixture,
    monkeypatch: pytest.MonkeyPatch,
) -> None:  # fmt: skip
    stiff_fmu = build_fmu(stiff_model(), cache_dir=cache)
    forged = tmp_path / "cache"
    forged.mkdir()
    entry = forged / oscillator_fmu.name  # the stiff unit under the oscillator's name
    shutil.copy(stiff_fmu, entry)
    checksum = stiff_fmu.with_suffix(".sha256").read_text()
    entry.with_suffix(".sha256").write_text(checksum)
    # read-only: refused, not served
    real_access = os.access
    monkeypatch.setattr(
        build.os, "access", lambda p, mode: False if Path(p) == forged else real_access(p, mode)
    )
    with pytest.raises(CacheNotWritableError):
        build_fmu(oscillator_model(), cache_dir=forged)
    assert "was not written for this build" in caplog.text
    monkeypatch.undo()
    # writable: rebuilt
    assert build_fmu(oscillator_model(), cache_dir=forged) == entry
    assert entry.read_bytes() != stiff_fmu.read_bytes()
    assert build._archive_guid(entry) == build._archive_guid(oscillator_fmu)
    # a checksum file that names this entry's key but whose archive is another unit
    key_line = next(line for line in entry.with_suffix(".sha256").read_text().splitlines()
                    if line.startswith("key "))  # fmt: skip
    shutil.copy(stiff_fmu, entry)
    entry.with_suffix(".sha256").write_text(
        f"sha256 {build._file_sha256(entry)}\n{key_line}\n"
        + next(line for line in checksum.splitlines() if line.startswith("guid "))
        + "\n"
    )
    caplog.clear()
    assert build_fmu(oscillator_model(), cache_dir=forged) == entry
    assert "is another unit" in caplog.text
    assert build._archive_guid(entry) == build._archive_guid(oscillator_fmu)


# -- sweeps: one writer per results file, integer variables ----------------------------


def test_a_second_sweep_into_a_locked_results_file_is_refused(
    oscillator_fmu: Path, tmp_path: Path
) -> None:
    output = tmp_path / "sweep.csv"
    options = dict(stop_time=0.5, output_interval=0.1, output=output)
    first = sweep({"osc": oscillator_fmu}, {"c": [0.1, 0.2]}, **options)
    columns = list(first[0])  # another sweep of the same table (header with units) holds it
    holder = ResultsFile(output, columns, column_units({"osc": oscillator_fmu}, columns))
    try:
        with pytest.raises(SweepBusyError, match=f"another sweep is writing {tmp_path}"):
            sweep({"osc": oscillator_fmu}, {"c": [0.3]}, **options)
    finally:
        holder.close()
    again = sweep({"osc": oscillator_fmu}, {"c": [0.1, 0.2, 0.3]}, **options)
    with output.open(newline="") as handle:
        lines = list(csv.reader(handle))
    assert len(lines) == 1 + 3 and {len(line) for line in lines} == {len(first[0])}
    assert [r["key"] for r in again[:2]] == [r["key"] for r in first]


def test_two_sweep_commands_into_one_folder_lose_no_row(
    kane_unit: Path, cache: Path, tmp_path: Path, capsys: pytest.CaptureFixture,
    leftovers: list[int],
) -> None:  # fmt: skip
    if not LINUX:
        pytest.skip("polls /proc")
    folder = tmp_path / "out"
    arguments = [
        "sweep", "--formulation", "kane", "--modes", "2", "--grid", "spinup.Omega_s=1:60:1",
        "--stop-time", "100", "--output-interval", "0.02", "--workers", "1", "--plot", "none",
        "--no-progress", "-o", str(folder),
    ]  # fmt: skip
    first = fmubeam_process(arguments, tmp_path, FMUBEAM_CACHE=str(cache))
    leftovers.append(first.pid)
    csv_file = folder / "sweep.csv"
    wait_for(lambda: csv_file.exists() and csv_file.read_text().count("\n") >= 2, 60,
             "the first sweep writing rows")  # fmt: skip
    assert fmubeam(arguments) == 1
    assert f"another sweep is writing {folder}" in capsys.readouterr().err
    _, errors = first.communicate(timeout=120)
    assert first.returncode == 0, errors
    with csv_file.open(newline="") as handle:
        lines = list(csv.reader(handle))
    assert len(lines) == 61 and len({len(line) for line in lines}) == 1
    assert len({line[0] for line in lines[1:]}) == 60  # every run once


def test_integer_variables_refuse_non_integers_in_a_sweep(
    oscillator_fmu: Path, tmp_path: Path, capsys: pytest.CaptureFixture
) -> None:
    with pytest.raises(ValueError, match=r"solver.method of unit 'osc' is an Integer variable: "
                       r"0.9 is not an integer"):  # fmt: skip
        sweep({"osc": oscillator_fmu}, {"solver.method": [0.9, 1.7, 2.99]}, stop_time=0.1)
    with pytest.raises(ValueError, match=r"solver\.method .* nan is not an integer"):
        sweep({"osc": oscillator_fmu}, {"solver.method": [float("nan")]}, stop_time=0.1)
    rows = sweep({"osc": oscillator_fmu}, {"solver.method": [0.0, 2.0]}, stop_time=0.1)
    assert [r["solver.method"] for r in rows] == [0, 2] and rows[0]["status"] == "ok"
    status = fmubeam([
        "sweep", "--formulation", "kane", "--modes", "2", "--grid", "solver.method=0.9,1.7,2.99",
        "--stop-time", "0.1", "--workers", "1", "--plot", "none", "--no-progress",
        "-o", str(tmp_path / "out"),
    ])  # fmt: skip
    # the command checks the swept values against the settings' ranges before building
    assert status == 2 and not (tmp_path / "out").exists()
    assert "solver.method must be an integer" in capsys.readouterr().err


# -- builds: too large to start, interrupted, terminated ---------------------------------


def test_a_build_estimated_too_large_is_refused_before_any_code_is_generated(
    oscillator_fmu: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from fmubeam.fmu import BuildTooLargeError, estimate_build_cost

    def never(*args, **kwargs):
        raise AssertionError("code was generated")

    cost = estimate_build_cost(oscillator_model())
    assert 0 < cost.instructions < 1000 and cost.minutes < 0.1
    monkeypatch.setenv("FMUBEAM_BUILD_MINUTES", "1e-6")
    with monkeypatch.context() as patched:
        patched.setattr(build, "generate_unit_sources", never)
        with pytest.raises(BuildTooLargeError) as caught:
            build_fmu(oscillator_model(), cache_dir=oscillator_fmu.parent)
    message = str(caught.value)
    assert message.startswith("generating the code of "), message
    assert f"{cost.instructions:,} instructions" in message and "FMUBEAM_BUILD_MINUTES" in message
    monkeypatch.setenv("FMUBEAM_BUILD_MINUTES", "none")
    monkeypatch.setenv("FMUBEAM_BUILD_GB", "1e-6")
    with pytest.raises(BuildTooLargeError, match="GB of memory"):
        build_fmu(oscillator_model(), cache_dir=oscillator_fmu.parent)
    monkeypatch.setenv("FMUBEAM_BUILD_GB", "none")
    assert build_fmu(oscillator_model(), cache_dir=oscillator_fmu.parent) == oscillator_fmu
    monkeypatch.setenv("FMUBEAM_BUILD_GB", "lots")
    with pytest.raises(ValueError, match="FMUBEAM_BUILD_GB = 'lots': allowed"):
        build_fmu(oscillator_model(), cache_dir=oscillator_fmu.parent)


def test_a_cached_unit_is_served_when_only_its_compilation_passes_the_limits(
    oscillator_fmu: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch
) -> None:
    from fmubeam.fmu import BuildTooLargeError, estimate_build_cost

    def never(*args, **kwargs):
        raise AssertionError("the compiler was run")

    cost = estimate_build_cost(oscillator_model())
    between = (cost.generation_seconds / 60 + cost.minutes) / 2  # above generation alone
    monkeypatch.setenv("FMUBEAM_BUILD_MINUTES", repr(between))
    monkeypatch.setattr(build, "write_fmu", never)
    assert build_fmu(oscillator_model(), cache_dir=oscillator_fmu.parent) == oscillator_fmu
    empty = tmp_path / "cache"
    with pytest.raises(BuildTooLargeError, match=r"^building "):
        build_fmu(oscillator_model(), cache_dir=empty)
    assert not list(empty.glob("*.fmu"))
    with pytest.raises(BuildTooLargeError, match=r"^building "):
        build_fmu(oscillator_model(), tmp_path / "o.fmu", use_cache=False)


def test_long_code_generation_runs_in_a_child_process() -> None:
    from fmubeam.fmu import estimate_build_cost
    from fmubeam.model.assembly import build_model

    small = build_model("kane", modes=Modes(inplane=2))
    # The modal (locked) DF-1 model has a large expression graph; 0.2 s to build, no code.
    large = build_model(
        "nonlinear", modes=Modes(inplane=16, axial_basis="rod", axial_field="dynamic")
    )
    assert estimate_build_cost(small).generation_seconds < build.ISOLATE_ABOVE_SECONDS
    assert estimate_build_cost(large).generation_seconds > build.ISOLATE_ABOVE_SECONDS


def _slow_compiler(tmp_path: Path) -> tuple[Path, Path]:
    """A "compiler" that records its process id and sleeps, and the file of the ids (asked
    for its version, as the unit cache key does, it answers at once)."""
    pids = tmp_path / "compiler.pids"
    script = tmp_path / "slowcc"
    script.write_text('#!/bin/sh\n[ "$1" = --version ] && echo "slowcc 1.0" && exit 0\n'
                      f'echo $$ >> "{pids}"\nexec sleep 60\n')  # fmt: skip
    script.chmod(0o755)
    return script, pids


def test_sigterm_during_a_build_kills_the_compilers_and_leaves_nothing(
    tmp_path: Path, leftovers: list[int]
) -> None:
    if not LINUX:
        pytest.skip("polls /proc")
    scene = tmp_path / "tiny.toml"
    scene.write_text(SMALL_SCENE)
    compiler, pids = _slow_compiler(tmp_path)
    cache = tmp_path / "cache"
    process = fmubeam_process(["build", str(scene), "-o", str(tmp_path / "out")], tmp_path,
                              FMUBEAM_CACHE=str(cache), CC=str(compiler))  # fmt: skip
    leftovers.append(process.pid)
    wait_for(lambda: pids.exists() and len(pids.read_text().split()) == 2, 60,
             "both compilers running")  # fmt: skip
    process.send_signal(signal.SIGTERM)
    _, errors = process.communicate(timeout=15)
    assert process.returncode == 128 + signal.SIGTERM and "terminated" in errors, errors
    compilers = [int(pid) for pid in pids.read_text().split()]
    leftovers.extend(compilers)
    wait_for(lambda: not any(map(alive, compilers)), 30, "the compilers ending")
    assert not [p.name for p in cache.iterdir() if p.name.startswith(".build-")]
    assert not list(tmp_path.glob("fmubeam-*"))  # object and child folders removed
    assert not (tmp_path / "out").exists() or not list((tmp_path / "out").iterdir())


DRIVER = """\
import os, signal, sys, time
import fmubeam.fmu.build as build

build.ISOLATE_ABOVE_SECONDS = -1.0  # every code generation in a child process


def stuck(*args, **kwargs):
    # like CasADi's code generator: busy in native code, no signal is handled here
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT, signal.SIGTERM})
    with open(sys.argv[2], "w") as handle:
        handle.write(str(os.getpid()))
    time.sleep(60)


build.generate_unit_sources = stuck
from fmubeam.cli import main

sys.exit(main(["build", sys.argv[1], "-o", sys.argv[3]]))
"""


@pytest.mark.parametrize("number", [signal.SIGINT, signal.SIGTERM], ids=["Ctrl-C", "SIGTERM"])
def test_a_build_stops_at_once_during_code_generation(
    tmp_path: Path, number: int, leftovers: list[int]
) -> None:
    if not LINUX:
        pytest.skip("polls /proc")
    scene = tmp_path / "tiny.toml"
    scene.write_text(SMALL_SCENE)
    driver, flag = tmp_path / "driver.py", tmp_path / "generating.pid"
    driver.write_text(DRIVER)
    env = {**os.environ, "PYTHONPATH": str(ROOT), "TMPDIR": str(tmp_path),
           "FMUBEAM_CACHE": str(tmp_path / "cache")}  # fmt: skip
    process = subprocess.Popen(
        [sys.executable, str(driver), str(scene), str(flag), str(tmp_path / "out")], env=env,
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, preexec_fn=as_in_a_terminal,
    )  # fmt: skip
    leftovers.append(process.pid)
    wait_for(lambda: flag.exists() and flag.read_text(), 60, "code generation starting")
    generator = int(flag.read_text())
    leftovers.append(generator)
    assert generator != process.pid
    process.send_signal(number)
    _, errors = process.communicate(timeout=10)  # the generation would take 60 s
    assert process.returncode == (130 if number == signal.SIGINT else 143), errors
    wait_for(lambda: not alive(generator), 30, "the generating child ending")
    assert not list(tmp_path.glob("fmubeam-*"))  # the child's temporary folder removed


# -- sweeps: SIGTERM, SIGKILL of the parent ----------------------------------------------


def _busy_sweep(
    tmp_path: Path, cache: Path, leftovers: list[int]
) -> tuple[subprocess.Popen, list[int], Path]:
    """A sweep command with two pool workers busy on long runs; its process, the workers
    and its temporary folder, once both workers have extracted the unit (all three
    processes are in ``leftovers``)."""
    if not LINUX:
        pytest.skip("polls /proc")
    temporary = tmp_path / "tmp"
    temporary.mkdir()
    process = fmubeam_process(
        ["sweep", "--formulation", "kane", "--modes", "2", "--grid", "spinup.Omega_s=1:8:1",
         "--stop-time", "1e5", "--output-interval", "0.01", "--workers", "2",
         "--chunk-size", "1", "--plot", "none", "--no-progress", "-o", str(tmp_path / "out")],
        temporary, FMUBEAM_CACHE=str(cache),
    )  # fmt: skip
    leftovers.append(process.pid)

    def ready() -> list[int] | None:
        workers = children_of(process.pid)
        units = list(temporary.rglob("modelDescription.xml"))  # extracted units
        return workers if len(workers) == 2 and len(units) == 2 else None

    workers = wait_for(ready, 90, "two workers with their units")
    leftovers.extend(workers)
    return process, workers, temporary


def test_sigterm_during_a_sweep_stops_the_workers_and_deletes_the_units(
    kane_unit: Path, cache: Path, tmp_path: Path, leftovers: list[int]
) -> None:
    process, workers, temporary = _busy_sweep(tmp_path, cache, leftovers)
    process.send_signal(signal.SIGTERM)
    _, errors = process.communicate(timeout=20)
    assert process.returncode == 128 + signal.SIGTERM, errors
    wait_for(lambda: not any(map(alive, workers)), 10, "the workers ending")
    assert list(temporary.iterdir()) == []  # no extracted unit left behind
    lines = (tmp_path / "out" / "sweep.csv").read_text().splitlines()
    assert len(lines) == 1  # the header; no run finished, no fragment


def test_workers_end_when_the_sweep_is_killed(
    kane_unit: Path, cache: Path, tmp_path: Path, leftovers: list[int]
) -> None:
    process, workers, temporary = _busy_sweep(tmp_path, cache, leftovers)
    process.kill()  # SIGKILL: the sweep itself cannot clean up
    process.communicate(timeout=10)
    wait_for(lambda: not any(map(alive, workers)), 10, "the orphaned workers ending")
    assert list(temporary.iterdir()) == []  # the workers deleted their extracted units


WATCHED = """\
import os, sys, time
import fmubeam.fmu.processes as processes

pid = os.fork()
if pid == 0:
    if sys.argv[1] == "watch":
        processes.sys.platform = "elsewhere"  # no prctl: the watching thread alone
    processes.die_with_parent(os.getppid())
    time.sleep(30)
    os._exit(0)
print(pid, flush=True)
time.sleep(0.3)
os._exit(0)  # the parent goes; its child must follow
"""


@pytest.mark.parametrize("how", ["prctl", "watch"])
def test_a_process_ends_when_its_parent_is_gone(
    tmp_path: Path, how: str, leftovers: list[int]
) -> None:
    if not LINUX:
        pytest.skip("polls /proc")
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    done = subprocess.run([sys.executable, "-c", WATCHED, how], env=env, capture_output=True,
                          text=True, timeout=30)  # fmt: skip
    child = int(done.stdout.split()[0])
    leftovers.append(child)
    wait_for(lambda: not alive(child), 30, f"the orphan ending ({how})")


def test_a_signal_during_a_deferred_step_is_raised_when_the_step_ends() -> None:
    """Starting a compiler is such a step (``subprocess.Popen`` raising after its fork would
    lose the child, which then outlives the interrupted build)."""
    from fmubeam.fmu.processes import signals_deferred

    class Stop(Exception):
        pass

    def stop(number: int, frame: object) -> None:
        raise Stop

    previous = signal.signal(signal.SIGTERM, stop)
    steps = []
    try:
        with pytest.raises(Stop), signals_deferred():
            os.kill(os.getpid(), signal.SIGTERM)
            time.sleep(0.01)  # a handler would run here
            steps.append("finished")
        assert steps == ["finished"]
        assert signal.getsignal(signal.SIGTERM) is stop
    finally:
        signal.signal(signal.SIGTERM, previous)
