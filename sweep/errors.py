"""One root exception for everything sweep reports to a user.

Every error that sweep raises on purpose derives from :class:`SweepError`, so
the command line catches exactly one type, prints its one-line message and
exits with status 2.  The children say *where* the fault lies:

- :class:`InputError`: a recipe, sweep config or data file says something
  invalid (the message names the file, the key and the value);
- :class:`ModelError`: matrices or a store model are physically invalid
  (non-symmetric, indefinite, NaN, a connection that is not statically
  determinate; the message names the object and the offending number);
- :class:`DatabaseError`: an HDF5 database is missing, truncated, corrupt or
  of another schema version (the message says what to run);
- :class:`StorageError`: a file or folder cannot be written (a read-only or
  full file system, a missing folder; the message names the path and the cause);
- :class:`DamagedTableError`: a result table of reports/NAME is not the Parquet
  file its run wrote (damaged or replaced since; the message names the file).
"""

from __future__ import annotations


class SweepError(Exception):
    """Root of every error sweep raises deliberately."""


class InputError(SweepError):
    """Invalid user input: names the file, the key and the value."""

    def __init__(self, message: str, *, file: str | None = None, key: str | None = None):
        parts = []
        if file:
            parts.append(str(file))
        if key:
            parts.append(str(key))
        prefix = ": ".join(parts)
        super().__init__(f"{prefix}: {message}" if prefix else message)
        self.file = file
        self.key = key


class ModelError(SweepError):
    """Physically invalid structural data (matrices, store connections)."""


class DatabaseError(SweepError):
    """An unreadable, stale or incompatible HDF5 database."""


class StorageError(SweepError):
    """A file or folder that cannot be written: names the path and the cause."""


class DamagedTableError(SweepError):
    """A result table that pyarrow cannot open as Parquet: names the file and pyarrow's
    reason; the command line adds how to rewrite it (run the sweep again)."""

    def __init__(self, path: object, reason: str):
        super().__init__(f"{path}: a damaged Parquet table ({reason})")
        self.path = path
