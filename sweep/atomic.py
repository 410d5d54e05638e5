"""Atomic file writes: a file appears under its real name only when complete.

Everything sweep writes (databases, Parquet tables and parts, run.json, the
report) is written under a temporary name in the same folder,
``.NAME.tmp-PID``, and renamed over the real name when complete; on any
failure the temporary file is removed.  A reader never sees half a file, and
a run killed mid-write leaves only a ``.tmp-`` file, which the runner clears.
"""

from __future__ import annotations

import os
from contextlib import contextmanager
from pathlib import Path

__all__ = ["temporary_name", "atomic_path", "write_text", "write_bytes"]


def temporary_name(path: str | Path) -> Path:
    path = Path(path)
    return path.with_name(f".{path.name}.tmp-{os.getpid()}")


@contextmanager
def atomic_path(path: str | Path):
    """Yield a temporary path to write; rename it to ``path`` on success,
    remove it on failure."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = temporary_name(path)
    try:
        yield tmp
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_text(path: str | Path, text: str) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_text(text, encoding="utf-8")
    return Path(path)


def write_bytes(path: str | Path, data: bytes) -> Path:
    with atomic_path(path) as tmp:
        tmp.write_bytes(data)
    return Path(path)
