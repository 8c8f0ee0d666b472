"""The table of a sweep: the CSV file written row by row (and read back to resume), its
progress line, other formats and the plot.
"""

from __future__ import annotations

import csv
import io
import math
import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from fmubeam.studies.batch.plan import (
    OK,
    STATUS_COLUMNS,
    SUMMARY_NAMES,
    Row,
    column_label,
)


class SweepBusyError(RuntimeError):
    """Another sweep is writing the same results file."""


class ResultsFile:
    """A CSV file of rows, appended row by row, read back to resume; locked while open.

    The file is locked (``flock``) for as long as it is open, so two sweeps never write one
    file: the second raises SweepBusyError at once. It is only ever appended to (opened
    with ``O_APPEND``; the header is written when the file is empty), each row with one
    ``write``, so a finished row is never lost or overwritten and a killed sweep leaves at
    most one partial last line, which the next sweep drops before appending.

    The header names each column with its unit, ``peak_tip_v [m]``; the rows use the bare
    column names.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        columns: Sequence[str],
        units: Mapping[str, str] | None = None,
    ) -> None:
        self.path = Path(path)
        self.columns = list(columns)
        self.header = [column_label(c, units or {}) for c in self.columns]
        self.rows: dict[str, dict[str, str]] = {}
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._handle = self.path.open("a+b")
        try:
            self._lock()
            self._handle.seek(0)
            data = self._handle.read()
            if data:
                self._read_existing(data)
            else:
                self._write([self.header])
        except BaseException:
            self._handle.close()
            raise

    def _lock(self) -> None:
        try:
            import fcntl
        except ImportError:  # pragma: no cover - not POSIX
            return
        try:
            fcntl.flock(self._handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            raise SweepBusyError(
                f"another sweep is writing {self.path.parent} (it holds the lock on "
                f"{self.path.name}): wait for it to finish, or give another output"
            ) from None

    def _read_existing(self, data: bytes) -> None:
        if not data.endswith(b"\n"):  # an interrupted write: drop the partial last line
            data = data[: data.rfind(b"\n") + 1]
            self._handle.truncate(len(data))
        reader = csv.DictReader(io.StringIO(data.decode("utf-8", "replace"), newline=""))
        if reader.fieldnames != self.header:
            raise ValueError(
                f"{self.path} holds another sweep's columns ({reader.fieldnames}); "
                f"give another output file to run this one ({self.header})"
            )
        reader.fieldnames = self.columns
        for row in reader:
            if None not in row.values() and row.get("key"):
                self.rows[row["key"]] = row

    def _write(self, lines: Sequence[Sequence[Any]]) -> None:
        """Append whole lines with one write (the file is in append mode)."""
        text = io.StringIO(newline="")
        csv.writer(text).writerows(lines)
        os.write(self._handle.fileno(), text.getvalue().encode("utf-8"))

    def append(self, row: Row) -> None:
        self._write([[_csv_value(row.get(c)) for c in self.columns]])
        self.rows[row["key"]] = row

    def close(self) -> None:
        self._handle.close()  # releases the lock


def _csv_value(value: Any) -> Any:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return ""
    return value


def parse_value(text: str, kind: type) -> Any:
    if kind is str:
        return text
    if text == "":
        return math.nan
    return kind(float(text)) if kind is int else float(text)


def to_structured_array(rows: Sequence[Row]) -> np.ndarray:
    """The rows as a numpy structured array (text columns as unicode strings)."""
    if not rows:
        return np.zeros(0)
    columns = list(rows[0])
    dtypes = []
    for name in columns:
        values = [r.get(name) for r in rows]
        if all(isinstance(v, str) for v in values):
            dtypes.append((name, f"U{max(1, *(len(v) for v in values))}"))
        elif all(isinstance(v, int) and not isinstance(v, bool) for v in values):
            dtypes.append((name, "i8"))
        else:
            dtypes.append((name, "f8"))
    return np.array([tuple(r.get(c) for c in columns) for r in rows], dtype=dtypes)


def to_pandas(rows: Sequence[Row]):
    """The rows as a pandas DataFrame (pandas is optional)."""
    import pandas

    return pandas.DataFrame.from_records(list(rows))


def write_parquet(rows: Sequence[Row], path: Path) -> Path | None:
    """Write the rows as Parquet when pyarrow is installed; returns the path or None."""
    try:
        import pyarrow
        import pyarrow.parquet
    except ImportError:
        return None
    pyarrow.parquet.write_table(pyarrow.Table.from_pylist(list(rows)), str(path))
    return path


def plot_sweep(
    rows: Sequence[Row],
    x: str,
    y: str = "peak_tip_v",
    path: str | os.PathLike = "sweep.png",
    units: Mapping[str, str] | None = None,
) -> Path:
    """The summary ``y`` against the swept parameter ``x``: one line per unit (and per
    value of the other swept parameters); failed runs as red crosses on the x axis. Axes
    carry the columns' ``units`` (see :func:`~.plan.column_units`)."""
    units = units or {}
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    parameters = [c for c in rows[0] if c not in ("key", "unit", *SUMMARY_NAMES,
                  *STATUS_COLUMNS) and "@" not in c]  # fmt: skip
    others = [p for p in parameters if p != x and len({r[p] for r in rows}) > 1]
    groups: dict[tuple, list[Row]] = {}
    for row in rows:
        groups.setdefault((row["unit"], *(row[p] for p in others)), []).append(row)
    unit_names = list(dict.fromkeys(r["unit"] for r in rows))
    styles = ["-", "--", "-.", ":"]
    colours = plt.rcParams["axes.prop_cycle"].by_key()["color"]
    shades = sorted({g[1:] for g in groups})
    cmap = plt.get_cmap("viridis")
    scale = matplotlib.colors.Normalize(0, max(1, len(shades) - 1))
    if len(others) == 1:  # colour by the value itself, with a colour bar
        scale = matplotlib.colors.Normalize(shades[0][0], shades[-1][0])
    figure, axes = plt.subplots(figsize=(7.0, 4.5), layout="constrained")
    for (unit, *rest), members in groups.items():
        members = sorted(members, key=lambda r: r[x])
        xs = np.array([r[x] for r in members], dtype=float)
        ys = np.array([r[y] if r["status"] == OK else math.nan for r in members], dtype=float)
        u = unit_names.index(unit)
        if others:
            shade = rest[0] if len(others) == 1 else shades.index(tuple(rest))
            colour = cmap(scale(shade))
            style = styles[u % len(styles)]
            label = unit if tuple(rest) == shades[0] else None
        else:
            colour, style, label = colours[u % len(colours)], styles[u % len(styles)], unit
        axes.plot(xs, ys, style, color=colour, marker=".", label=label)
        failed = xs[[r["status"] != OK for r in members]]
        if failed.size:
            axes.plot(failed, np.zeros(failed.size), "x", color="red", clip_on=False,
                      transform=axes.get_xaxis_transform())  # fmt: skip
    if len(others) == 1:
        bar = figure.colorbar(matplotlib.cm.ScalarMappable(scale, cmap), ax=axes)
        bar.set_label(column_label(others[0], units))
    elif others:
        axes.set_title(f"one colour per combination of {', '.join(others)} (low to high)",
                       fontsize=9)  # fmt: skip
    ok_values = np.array([r[y] for r in rows if r["status"] == OK and r[y] == r[y]], dtype=float)
    if ok_values.size and ok_values.min() > 0 and ok_values.max() / ok_values.min() > 1e3:
        axes.set_yscale("log")
    if any(r["status"] != OK for r in rows):
        axes.plot([], [], "x", color="red", label="failed run")
    axes.set_xlabel(column_label(x, units))
    axes.set_ylabel(column_label(y, units))
    axes.grid(True, alpha=0.3)
    axes.legend(fontsize=8)
    path = Path(path)
    figure.savefig(path, dpi=120)
    plt.close(figure)
    return path
