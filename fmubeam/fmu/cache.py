"""The unit cache: where it is, what it holds, and emptying it.

Each unit is ``<identifier>-<key>.fmu`` with its checksum file ``.sha256`` (SHA-256, cache
key, GUID and the compiler that built it) and its lock file ``.lock``. Beside the units
live the compiled stepping loops of the runners (``runtime/``), the caches of batch
workers (``shipped/``) and error measurements made on demand (``measurements/``).
"""

from __future__ import annotations

import os
import shutil
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

CACHE_ENV = "FMUBEAM_CACHE"
UNKNOWN_COMPILER = "unknown (built before the compiler was recorded)"
# What fmubeam writes into a cache folder: what clear_cache removes, and nothing else.
CACHE_SUFFIXES = (".fmu", ".sha256", ".lock")
# references: the 3D rod's converged runs (fmubeam.studies.reference.rod_run)
CACHE_FOLDERS = ("runtime", "shipped", "measurements", "references")
LEFTOVER_PREFIXES = (".build-", ".copy-", ".sha-", ".stepper-")


def default_cache_dir() -> Path:
    """``$FMUBEAM_CACHE`` or ``~/.cache/fmubeam/fmus``."""
    configured = os.environ.get(CACHE_ENV)
    if configured:
        return Path(configured).expanduser()
    return Path.home() / ".cache" / "fmubeam" / "fmus"


def read_checksum(checksum: Path) -> dict[str, str]:
    """The fields of a checksum file (``name value`` lines)."""
    fields = {}
    for line in checksum.read_text(errors="replace").splitlines():
        name, _, value = line.partition(" ")
        fields[name] = value.strip()
    return fields


@dataclass
class CacheSummary:
    """What a unit cache holds."""

    folder: Path
    units: int = 0
    bytes: int = 0  # every file in the folder, units and the rest
    files: int = 0
    by_compiler: Counter[str] = field(default_factory=Counter)

    def text(self) -> str:
        """The summary as ``fmubeam cache info`` prints it."""
        lines = [
            f"unit cache {self.folder}",
            f"  units: {self.units}",
            f"  size: {self.bytes / 1e6:.1f} MB in {self.files} files",
        ]
        if self.by_compiler:
            lines.append("  units by compiler:")
            width = len(str(max(self.by_compiler.values())))
            for compiler, count in sorted(self.by_compiler.items()):
                lines.append(f"    {count:>{width}}  {compiler}")
        return "\n".join(lines)


def cache_summary(folder: str | os.PathLike | None = None) -> CacheSummary:
    """Count the units (also those of batch workers' caches) and the bytes of a cache
    folder (default :func:`default_cache_dir`), and which compiler built each unit."""
    folder = Path(folder) if folder is not None else default_cache_dir()
    summary = CacheSummary(folder.expanduser())
    if not summary.folder.is_dir():
        return summary
    for path in summary.folder.rglob("*"):
        if not path.is_file():
            continue
        summary.files += 1
        summary.bytes += path.stat().st_size
        if path.suffix == ".fmu":
            summary.units += 1
            checksum = path.with_suffix(".sha256")
            recorded = read_checksum(checksum) if checksum.is_file() else {}
            summary.by_compiler[recorded.get("compiler", UNKNOWN_COMPILER)] += 1
    return summary


def clear_cache(folder: str | os.PathLike | None = None) -> int:
    """Remove what fmubeam wrote into a cache folder (default :func:`default_cache_dir`):
    units, checksum and lock files, the runtime, worker and measurement folders and
    leftovers of interrupted builds; any other file stays. Returns the files removed."""
    folder = Path(folder).expanduser() if folder is not None else default_cache_dir()
    if not folder.is_dir():
        return 0
    removed = 0
    for path in folder.iterdir():
        if (
            path.is_dir()
            and not path.is_symlink()
            and (path.name in CACHE_FOLDERS or path.name.startswith(LEFTOVER_PREFIXES))
        ):
            removed += sum(1 for item in path.rglob("*") if item.is_file())
            shutil.rmtree(path)
        elif path.is_file() and (
            path.suffix in CACHE_SUFFIXES or path.name.startswith(LEFTOVER_PREFIXES)
        ):
            path.unlink()
            removed += 1
    return removed
