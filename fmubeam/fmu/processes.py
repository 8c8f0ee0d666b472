"""Child processes that never outlive the work they do, or their parent.

- :func:`run_isolated` runs a function in a forked child and returns its result. CasADi's
  code generator holds the interpreter for as long as it works (minutes for a large
  model), so a Ctrl-C or SIGTERM would wait for it; in a child, the parent stays
  responsive: any interruption of the parent kills the child at once (SIGKILL) and removes
  the temporary files it made (the child's temporary folder is one the parent owns).
- :func:`die_with_parent` makes this process end when its parent does (also when the
  parent is killed with SIGKILL): ``prctl(PR_SET_PDEATHSIG)`` on Linux, and everywhere a
  thread that watches the parent's process id. The process receives ``signal_number``
  (SIGTERM by default), so its own handler cleans up as on a plain SIGTERM.
- :func:`signals_deferred` holds SIGINT and SIGTERM back for a step that must not be cut
  in two, such as starting a child whose id must be kept to kill it later: an exception
  raised by a signal handler inside ``subprocess.Popen``, after the fork, loses the child.
"""

from __future__ import annotations

import contextlib
import ctypes
import os
import pickle
import shutil
import signal
import sys
import tempfile
import threading
import time
import traceback
from collections.abc import Callable, Iterator
from typing import Any, TypeVar

T = TypeVar("T")

PR_SET_PDEATHSIG = 1  # <linux/prctl.h>
PARENT_POLL_SECONDS = 0.5


class ChildProcessDied(RuntimeError):
    """The child process ended without a result (killed, e.g. by the out-of-memory killer)."""


def run_isolated(function: Callable[..., T], *args: Any, **kwargs: Any) -> T:
    """``function(*args, **kwargs)`` computed in a forked child; its exception is raised here.

    Where ``os.fork`` is missing the function runs in this process.
    """
    if not hasattr(os, "fork"):  # pragma: no cover - not POSIX
        return function(*args, **kwargs)
    scratch = tempfile.mkdtemp(prefix="fmubeam-child-")
    read_end, write_end = os.pipe()
    parent = os.getpid()
    pid = os.fork()
    if pid == 0:  # the child: compute, send the pickled outcome, leave without cleanups
        code = 0
        try:
            os.close(read_end)
            signal.signal(signal.SIGINT, signal.SIG_DFL)
            signal.signal(signal.SIGTERM, signal.SIG_DFL)
            die_with_parent(parent, watch=False)
            tempfile.tempdir = scratch
            _send(write_end, _outcome(function, args, kwargs))
        except BaseException:
            code = 1
        finally:
            os._exit(code)
    try:  # an interruption from here on kills the child, also one before the first read
        os.close(write_end)
        data = _receive(read_end)
    except BaseException:
        with contextlib.suppress(ProcessLookupError):
            os.kill(pid, signal.SIGKILL)
        raise
    finally:
        os.close(read_end)
        _, status = os.waitpid(pid, 0)
        shutil.rmtree(scratch, ignore_errors=True)
    if not data:
        raise ChildProcessDied(f"the child process computing {function.__name__} ended "
                               f"without a result ({_describe(status)})")  # fmt: skip
    succeeded, value = pickle.loads(data)
    if succeeded:
        return value
    raise value


def _outcome(function: Callable[..., Any], args: tuple, kwargs: dict) -> bytes:
    try:
        return pickle.dumps((True, function(*args, **kwargs)))
    except Exception as error:
        error.add_note("(raised in a child process:)\n" + traceback.format_exc().rstrip())
        try:
            data = pickle.dumps((False, error))
            pickle.loads(data)  # some exceptions pickle but do not unpickle
            return data
        except Exception:  # keep the type's name and the message
            return pickle.dumps((False, RuntimeError(f"{type(error).__name__}: {error}")))


def _send(descriptor: int, data: bytes) -> None:
    view = memoryview(data)
    while view:
        view = view[os.write(descriptor, view) :]
    os.close(descriptor)


def _receive(descriptor: int) -> bytes:
    chunks = []
    while chunk := os.read(descriptor, 1 << 20):
        chunks.append(chunk)
    return b"".join(chunks)


def _describe(status: int) -> str:
    if os.WIFSIGNALED(status):
        number = os.WTERMSIG(status)
        hint = ": out of memory?" if number == signal.SIGKILL else ""
        return f"killed by signal {number} ({signal.Signals(number).name}{hint})"
    return f"exit code {os.waitstatus_to_exitcode(status)}"


def die_with_parent(
    parent: int, signal_number: int = signal.SIGTERM, *, watch: bool = True
) -> None:
    """End this process (by ``signal_number``) when the process ``parent`` is gone.

    ``watch`` adds the portable check: a daemon thread that compares ``os.getppid()``
    with ``parent`` every :data:`PARENT_POLL_SECONDS`.
    """
    if sys.platform.startswith("linux"):
        with contextlib.suppress(OSError, AttributeError):
            libc = ctypes.CDLL(None, use_errno=True)  # this process's symbols: libc's prctl
            libc.prctl(PR_SET_PDEATHSIG, int(signal_number), 0, 0, 0)
    if os.getppid() != parent:  # the parent ended before the request took effect
        os.kill(os.getpid(), signal_number)
        return
    if watch:
        threading.Thread(
            target=_watch_parent, args=(parent, signal_number), name="fmubeam-parent-watch",
            daemon=True,
        ).start()  # fmt: skip


def _watch_parent(parent: int, signal_number: int) -> None:
    while os.getppid() == parent:
        time.sleep(PARENT_POLL_SECONDS)
    os.kill(os.getpid(), signal_number)


@contextlib.contextmanager
def signals_deferred(numbers: tuple[int, ...] = (signal.SIGINT, signal.SIGTERM)) -> Iterator[None]:
    """Run the block with the signals ``numbers`` held back: one that arrives is raised
    again, to its own handler, when the block ends. Only the main thread runs Python's
    signal handlers, so in another thread nothing can interrupt the block: it just runs."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    received: list[int] = []
    previous = {
        number: signal.signal(number, lambda number, frame: received.append(number))
        for number in numbers
    }
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, signal.SIG_DFL if handler is None else handler)
        for number in dict.fromkeys(received):
            signal.raise_signal(number)
