"""Partitioned result tables: a table too big for one file, written as a folder of
Parquet files, one per (case, batch), with a manifest that proves what it holds.

Above ``[run] partition_above`` configuration-cases (docs/results.md, "Partitioned
tables") the merge writes ``reports/NAME/frequencies.parquet`` (and flutter.parquet)
as a folder instead of one file::

    frequencies.parquet/
        _manifest.json                     every file: case, batch, rows, bytes, SHA-256
        symmetric/part-000000.parquet      the verified part of symmetric batch 0
        symmetric/part-000001.parquet
        ...
        symmetric/mirror-000003.parquet    mirror-image rows copied from batch 3 (pairs only)

The folder keeps the file's name, so ``pandas.read_parquet``, ``pyarrow.parquet.read_table``
and ``pyarrow.dataset.dataset`` read it as they read the file (they skip names that begin
with ``_``), and DuckDB reads ``'frequencies.parquet/*/*.parquet'``.  Every file has the
table's schema, page checksums and units, as the merged file has.

Exactly once.  The manifest lists every (case, batch) of the run's enumeration once as a
``part`` (an empty file for a batch without rows, so that a missing batch is visible), and
:func:`verify` checks, before a reader trusts the folder: the manifest's own SHA-256 (run.json
records it as the table's ``sha256``), every listed file's size and SHA-256, no (case, batch)
twice and none missing, and no Parquet file in the folder that the manifest does not list
(a duplicated or stray file, which a dataset reader would read as well).  The rows of each
part were checked for exactly-once by the merge (:func:`sweep.runner.integrity.check_rows`)
before they were written, so a folder that passes holds every key once.

A part whose table already has the dataset's schema is adopted as it is
(:meth:`DatasetWriter.adopt`, a hard link to the verified part file), not encoded again.

The folder is written under a temporary name and takes the table's name only when complete
(the old table, file or folder, is moved aside first and removed after).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
from dataclasses import dataclass
from pathlib import Path

from sweep.errors import DamagedTableError, SweepError
from sweep.io.atomic import temporary_name, write_bytes

__all__ = [
    "MANIFEST",
    "DatasetError",
    "DatasetWriter",
    "Manifest",
    "verify",
    "is_dataset",
    "parquet_file",
    "read_schema",
    "replace",
]

MANIFEST = "_manifest.json"
#: the manifest's format (its key ``format``)
FORMAT = "sweep.dataset/1"


class DatasetError(SweepError):
    """A partitioned table that does not prove what it holds (one line naming the file)."""


@dataclass(frozen=True)
class Manifest:
    """A verified dataset: the table's name, its cases, batches per case, total rows and
    bytes, file count and the SHA-256 of the manifest's bytes."""

    table: str
    cases: tuple[str, ...]
    batches: int
    rows: int
    bytes: int
    files: int
    sha256: str


def file_name(case: str, batch: int, kind: str = "part") -> str:
    """A data file's path inside the folder: ``<case>/<kind>-NNNNNN.parquet``."""
    return f"{case}/{kind}-{batch:06d}.parquet"


def is_dataset(path: str | Path) -> bool:
    return Path(path).is_dir()


def replace(tmp: Path, path: Path) -> None:
    """Put ``tmp`` (a file or a folder) in the place of ``path``, whatever ``path`` is now
    (missing, a file, a folder): a file onto a file is one rename; otherwise the old one is
    moved aside, ``tmp`` renamed, and the old one removed."""
    if not path.exists() or (tmp.is_file() and path.is_file()):
        os.replace(tmp, path)
        return
    aside = path.with_name(f".{path.name}.old-{os.getpid()}")
    os.replace(path, aside)
    os.replace(tmp, path)
    if aside.is_dir():
        shutil.rmtree(aside, ignore_errors=True)
    else:
        aside.unlink(missing_ok=True)


class DatasetWriter:
    """Writes one table as a dataset folder (the merge's counterpart of
    :class:`sweep.io.results.StreamWriter`): :meth:`write` one file per (case, batch),
    :meth:`close` the manifest and the rename into place."""

    def __init__(self, path: str | Path, schema, table: str, cases: tuple[str, ...], batches: int):
        self.path = Path(path)
        self.schema = schema
        self.table = table
        self.cases = tuple(cases)
        self.batches = int(batches)
        self.tmp = temporary_name(self.path)
        for stale in self.path.parent.glob(f".{self.path.name}.*-*"):  # a killed run's (the folder's lock is ours)
            if stale.is_dir() and (".tmp-" in stale.name or ".old-" in stale.name):
                shutil.rmtree(stale, ignore_errors=True)
        self.tmp.mkdir(parents=True)
        self.rows = 0
        self.entries: list[dict] = []
        self.sha256: str | None = None

    def write(self, table, case: str, batch: int, kind: str = "part") -> None:
        """The rows of (case, batch) in the table's schema, as one file (also when empty)."""
        from sweep.io.results import parquet_bytes

        data = parquet_bytes(table)
        name = file_name(case, batch, kind)
        write_bytes(self.tmp / name, data)
        self.entries.append(
            {
                "file": name,
                "case": case,
                "batch": batch,
                "kind": kind,
                "rows": table.num_rows,
                "bytes": len(data),
                "sha256": hashlib.sha256(data).hexdigest(),
            }
        )
        self.rows += table.num_rows

    def adopt(self, source: str | Path, table, size: int, sha256: str, case: str, batch: int) -> None:
        """The verified part file ``source`` (its rows ``table``, in the table's schema; ``size``
        bytes of SHA-256 ``sha256``, both checked by the caller against the file's own
        bytes) as the file of (case, batch), without rewriting it: a hard link (the part
        folder and the table are on one file system, reports/NAME), else a copy.  Parts
        are only ever replaced by rename (:mod:`sweep.io.atomic`), never written in place,
        so the linked file keeps the bytes that were verified."""
        name = file_name(case, batch)
        dest = self.tmp / name
        dest.parent.mkdir(parents=True, exist_ok=True)
        try:
            os.link(source, dest)
        except OSError:  # another file system, or no hard links there
            shutil.copyfile(source, dest)
        self.entries.append(
            {
                "file": name,
                "case": case,
                "batch": batch,
                "kind": "part",
                "rows": table.num_rows,
                "bytes": size,
                "sha256": sha256,
            }
        )
        self.rows += table.num_rows

    def manifest_bytes(self) -> bytes:
        body = {
            "format": FORMAT,
            "table": self.table,
            "cases": list(self.cases),
            "batches": self.batches,
            "rows": self.rows,
            "files": self.entries,
        }
        return json.dumps(body, indent=0).encode("utf-8")

    def close(self) -> Path:
        try:
            data = self.manifest_bytes()
            write_bytes(self.tmp / MANIFEST, data)
            self.sha256 = hashlib.sha256(data).hexdigest()
            verify(self.tmp, self.sha256)  # what was written, read back
            replace(self.tmp, self.path)
        except BaseException:
            self.abort()
            raise
        return self.path

    def abort(self) -> None:
        shutil.rmtree(self.tmp, ignore_errors=True)


def _sha256_file(path: Path) -> str:
    h = hashlib.sha256()
    with path.open("rb") as f:
        for chunk in iter(lambda: f.read(1 << 20), b""):
            h.update(chunk)
    return h.hexdigest()


def verify(path: str | Path, sha256: str | None = None) -> Manifest:
    """The dataset at ``path``, checked (module docstring): DatasetError naming the file
    and what is wrong otherwise.  ``sha256``: the manifest's, as run.json records it."""
    root = Path(path)
    mpath = root / MANIFEST
    try:
        data = mpath.read_bytes()
    except FileNotFoundError:
        raise DatasetError(f"{mpath}: missing (not a complete sweep dataset)") from None
    digest = hashlib.sha256(data).hexdigest()
    if sha256 is not None and digest != sha256:
        raise DatasetError(
            f"{mpath}: SHA-256 {digest[:12]}, run.json records {sha256[:12]} (changed since the run wrote it)"
        )
    try:
        body = json.loads(data)
        if body.get("format") != FORMAT:
            raise ValueError(f"format {body.get('format')!r}")
        cases, batches, entries = tuple(body["cases"]), int(body["batches"]), list(body["files"])
        table, rows = str(body["table"]), int(body["rows"])
    except (ValueError, KeyError, TypeError) as exc:
        raise DatasetError(f"{mpath}: unreadable manifest ({exc})") from None
    listed, total_rows, total_bytes = _check_files(root, mpath, entries)
    _check_coverage(mpath, entries, cases, batches)
    if total_rows != rows:
        raise DatasetError(f"{mpath}: its files hold {total_rows} rows, it records {rows}")
    _check_strays(root, listed)
    return Manifest(table, cases, batches, rows, total_bytes, len(entries), digest)


def _check_files(root: Path, mpath: Path, entries: list[dict]) -> tuple[set[str], int, int]:
    """Each listed file once, present, of its recorded size and SHA-256; returns the
    listed names, their rows and bytes."""
    listed: set[str] = set()
    total_rows = total_bytes = 0
    for e in entries:
        if e["file"] in listed:
            raise DatasetError(f"{mpath}: lists {e['file']} twice")
        listed.add(e["file"])
        f = root / e["file"]
        try:
            size = f.stat().st_size
        except FileNotFoundError:
            raise DatasetError(f"{f}: missing ({e['case']} batch {e['batch']}, listed in {MANIFEST})") from None
        if size != int(e["bytes"]) or _sha256_file(f) != e["sha256"]:
            raise DatasetError(
                f"{f}: not the file its manifest records ({e['bytes']} bytes, SHA-256 {e['sha256'][:12]}): "
                f"changed since it was written"
            )
        total_rows += int(e["rows"])
        total_bytes += size
    return listed, total_rows, total_bytes


def _check_coverage(mpath: Path, entries: list[dict], cases: tuple[str, ...], batches: int) -> None:
    """Every (case, batch) of the run exactly once as a part, at most once as a mirror
    file, and nothing outside the run's cases and batches."""
    seen: set[tuple[str, int, str]] = set()
    for e in entries:
        where = (e["case"], int(e["batch"]), e["kind"])
        if where in seen:
            raise DatasetError(f"{mpath}: lists {e['case']} batch {e['batch']} ({e['kind']}) twice")
        if e["case"] not in cases or not 0 <= where[1] < batches or e["kind"] not in ("part", "mirror"):
            raise DatasetError(f"{mpath}: lists {e['case']} batch {e['batch']} ({e['kind']}), not one of the run's")
        seen.add(where)
    for case in cases:
        for b in range(batches):
            if (case, b, "part") not in seen:
                raise DatasetError(f"{mpath}: {case} batch {b} is missing (every batch has a part, empty or not)")


def _check_strays(root: Path, listed: set[str]) -> None:
    """No file in the folder that its manifest does not list (names starting with ``_`` or
    ``.`` aside: dataset readers skip them)."""
    for p in root.rglob("*"):
        rel = p.relative_to(root)
        if not p.is_file() or any(part.startswith(("_", ".")) for part in rel.parts):
            continue
        if rel.as_posix() not in listed:
            raise DatasetError(
                f"{p}: not in {MANIFEST} (a duplicated or stray file: readers of the folder would read it too)"
            )


def parquet_file(path: str | Path):
    """``pyarrow.parquet.ParquetFile`` of one file, a file that is not Parquet raising
    :class:`~sweep.errors.DamagedTableError` naming it (pyarrow's own message for a bad
    footer, "Parquet file size is 15 bytes, smaller than ...", does not say which file).
    Opened without pyarrow's pre-buffering, so that reading it batch by batch holds one row
    group: with it, ``iter_batches`` over a 10^7-row configurations.parquet held 110 MB of
    buffers ahead (5.6 MB without, and no slower: 0.51-0.55 s against 0.57-0.72 s for the scan)."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    try:
        return pq.ParquetFile(path, pre_buffer=False)
    except (pa.ArrowException, ValueError) as exc:
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise DamagedTableError(path, first) from None


def read_matching(path: str | Path, column: str, values, columns: list[str] | None = None):
    """The rows of a table (a file or a dataset folder) whose ``column`` is one of
    ``values``, as a pandas DataFrame with ``columns`` (default: all), read one row group at
    a time: its memory is a row group and the matches, not the table's columns, which
    pyarrow's own ``filters`` read ahead (264 MB over the process's start for 20 of the
    10,556,001 loadings of cluster-1e7's configurations.parquet, against 32 MB this way).
    No ``values``: no rows (the table's columns, empty)."""
    import pyarrow as pa
    import pyarrow.compute as pc

    p = Path(path)
    schema = read_schema(p)
    cols = list(columns) if columns is not None else list(schema.names)
    read = cols if column in cols else [column, *cols]
    want = pa.array(sorted({str(v) for v in values}), pa.string())
    files = [p / e["file"] for e in json.loads((p / MANIFEST).read_bytes())["files"]] if p.is_dir() else [p]
    batches = []
    for f in files if len(want) else []:
        for b in parquet_file(f).iter_batches(batch_size=65_536, columns=read):
            key = b.column(read.index(column))
            hit = pc.is_in(key if key.type == pa.string() else key.cast(pa.string()), value_set=want)
            if pc.any(hit).as_py():
                batches.append(b.filter(hit))
    if batches:
        table = pa.Table.from_batches(batches)
    else:
        table = pa.schema([schema.field(c) for c in read], metadata=schema.metadata).empty_table()
    return table.select(cols).to_pandas()


def read_schema(path: str | Path):
    """The Arrow schema of a table, a file or a dataset folder."""
    p = Path(path)
    if p.is_dir():
        entries = json.loads((p / MANIFEST).read_bytes())["files"]
        return parquet_file(p / entries[0]["file"]).schema_arrow
    return parquet_file(p).schema_arrow
