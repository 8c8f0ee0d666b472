"""The C stepping loops of the runners (``c/stepper.c``), compiled once per machine.

:func:`run_cosimulation <fmubeam.runtime.simulate.run_cosimulation>` and the explicit
methods of the co-simulation master make the same FMI calls in the same order whether a
Python loop or these C loops make them; the C loops save the Python round trip of each
call (about a microsecond each on the project's machine, benchmarks/runner_overhead.py).
The library is compiled with the C compiler that builds units (``$CC``, cc, gcc, clang)
into the unit cache, ``<cache>/runtime/stepper-<hash>.so``; without a compiler, or with
``FMUBEAM_PYTHON_LOOPS=1`` in the environment, :func:`stepper` returns None and the Python
loops run.
"""

from __future__ import annotations

import contextlib
import ctypes
import functools
import hashlib
import logging
import os
import subprocess
import tempfile
from importlib import resources
from pathlib import Path

from fmubeam.fmu.cache import default_cache_dir
from fmubeam.fmu.toolchain import CompilerNotFoundError, compiler_identity, find_c_compiler

log = logging.getLogger(__name__)

PYTHON_LOOPS_ENV = "FMUBEAM_PYTHON_LOOPS"
# -ffp-contract=off: the C loops compute what the Python loops do, bit for bit
FLAGS = ("-O2", "-shared", "-fPIC", "-std=c99", "-ffp-contract=off")
# failing call codes of c/stepper.c
FAILED_CALLS = {1: "fmi2SetReal", 2: "fmi2DoStep", 3: "fmi2GetReal", 4: "not finite"}


class UnitPlan(ctypes.Structure):
    """One unit's part of an explicit co-simulation step (``UnitPlan`` of stepper.c)."""

    _fields_ = [
        ("component", ctypes.c_void_p),
        ("do_step", ctypes.c_void_p),
        ("get_real", ctypes.c_void_p),
        ("set_real", ctypes.c_void_p),
        ("inputs", ctypes.c_size_t),
        ("input_references", ctypes.c_void_p),
        ("input_source", ctypes.c_void_p),
        ("input_known", ctypes.c_void_p),
        ("input_buffer", ctypes.c_void_p),
        ("sources", ctypes.c_size_t),
        ("source_references", ctypes.c_void_p),
        ("first", ctypes.c_long),
        ("recorded", ctypes.c_size_t),
        ("record_references", ctypes.c_void_p),
        ("column", ctypes.c_long),
    ]


def function_address(function: ctypes._CFuncPtr) -> int:
    """The C address of a function taken from a unit's library."""
    return ctypes.cast(function, ctypes.c_void_p).value or 0


@functools.lru_cache(maxsize=1)
def stepper() -> ctypes.CDLL | None:
    """The compiled stepping loops, or None (no compiler, or Python loops asked for)."""
    if os.environ.get(PYTHON_LOOPS_ENV, "") not in ("", "0"):
        return None
    source = resources.files("fmubeam.runtime").joinpath("c", "stepper.c").read_text()
    try:
        compiler = find_c_compiler()
    except CompilerNotFoundError:
        log.debug("no C compiler: the runners use their Python loops")
        return None
    identity = compiler_identity(tuple(compiler))
    digest = hashlib.sha256("\0".join([source, identity, *FLAGS]).encode()).hexdigest()
    library = default_cache_dir() / "runtime" / f"stepper-{digest[:20]}.so"
    try:
        if not library.is_file():
            _compile(compiler, source, library)
        kernel = ctypes.CDLL(str(library))
    except (OSError, subprocess.CalledProcessError) as error:
        log.debug("the C stepping loops are not available (%s): Python loops run", error)
        return None
    kernel.fmubeam_run_steps.restype = ctypes.c_int
    kernel.fmubeam_run_steps.argtypes = [ctypes.c_void_p] * 5 + [ctypes.c_long] * 2 + [
        ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_size_t,
        ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
    ]  # fmt: skip
    kernel.fmubeam_explicit_steps.restype = ctypes.c_int
    kernel.fmubeam_explicit_steps.argtypes = [
        ctypes.c_void_p, ctypes.c_size_t, ctypes.c_int, ctypes.c_double, ctypes.c_double,
        ctypes.c_long, ctypes.c_long, ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p,
        ctypes.c_void_p, ctypes.c_size_t, ctypes.c_void_p, ctypes.c_void_p, ctypes.c_void_p,
    ]  # fmt: skip
    return kernel


def _compile(compiler: list[str], source: str, library: Path) -> None:
    """Compile ``source`` into ``library`` (written atomically: concurrent first uses)."""
    library.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".stepper-", dir=library.parent) as work:
        path = Path(work, "stepper.c")
        path.write_text(source)
        partial = Path(work, "stepper.so")
        subprocess.run([*compiler, *FLAGS, str(path), "-o", str(partial), "-lm"], check=True,
                       capture_output=True)  # fmt: skip
        with contextlib.suppress(FileExistsError):
            os.replace(partial, library)
