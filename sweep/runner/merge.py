"""Stage 4, merge: the part files, in enumeration order, into reports/NAME/<product>.parquet;
the failed configurations of every part into a status per configuration.

Every part is checked again as it is read (:mod:`.integrity`): its receipt against
the batch at its place, its bytes against the receipt's size and SHA-256 (before
Parquet parses them), its page checksums, its Parquet identity, and its rows for
exactly once.  The merged tables are written under temporary names and replace the
old ones only when every part of every product passed; otherwise nothing is replaced
and :class:`~.integrity.PartsRejected` lists the batches to solve again.
"""

from __future__ import annotations

import json
import logging
from dataclasses import dataclass
from pathlib import Path

from sweep.errors import SweepError
from sweep.runner.integrity import FAILED_KEY, PartsRejected, Rejected, check_rows, load_part, part_identity
from sweep.runner.tasks import PartsFolder

__all__ = ["Merged", "merge"]

log = logging.getLogger("sweep.run")


@dataclass(frozen=True)
class Merged:
    """rows written per product (frequencies.parquet, ...); config_id -> "failed
    (case: reason; ...)"."""

    rows: dict[str, int]
    status: dict[str, str]


class _FileWriter:
    """One merged file (:class:`sweep.io.results.StreamWriter`), written as the merge goes."""

    def __init__(self, path: Path, schema):
        from sweep.io.results import StreamWriter

        self.w = StreamWriter(path, schema)
        self.schema = schema

    @property
    def rows(self) -> int:
        return self.w.rows

    def write(self, table, case: str, batch: int, kind: str = "part") -> None:
        self.w.write(table)

    def adopt(self, path: Path, table, size: int, sha256: str, case: str, batch: int) -> None:
        from sweep.io.results import conform

        self.w.write(conform(table, self.schema))  # one file: the part's rows are appended

    def close(self) -> None:
        self.w.close()

    def abort(self) -> None:
        if self.w.tmp.exists():
            self.w.abort()


def writer_for(path: Path, schema, name: str, parts: PartsFolder, partitioned: bool):
    """The merge's writer of one product: one file, or (``partitioned``) a dataset folder
    (:class:`sweep.io.dataset.DatasetWriter`) of the same name."""
    if partitioned:
        from sweep.io.dataset import DatasetWriter

        return DatasetWriter(path, schema, name, tuple(parts.cases), parts.batches)
    return _FileWriter(path, schema)


def merge(
    parts: PartsFolder,
    out_dir: Path,
    products,
    settings,
    station_mirror: dict[str, str] | None = None,
    partitioned: bool = False,
) -> Merged:
    """Every product's parts into out_dir/<product>.parquet, each verified; the
    failures from the frequencies parts' metadata.  PartsRejected when a part fails
    (no table is replaced then).  ``partitioned``: each product as a dataset folder, one
    file per (case, batch) (:mod:`sweep.io.dataset`), instead of one file.

    With mirror-image copying (``station_mirror``: station -> mirror station), the rows
    of every loading a part records under ``copies`` are written a second time, after
    all parts, as its mirror image's rows (:func:`sweep.io.results.mirrored_table`): each
    mirror image appears once, from its partner's batch; its own batch records it as
    ``mirrored``."""
    products = sorted(products, key=lambda p: p.name != "frequencies")  # the failures come from frequencies
    writers = {
        p.name: writer_for(out_dir / f"{p.name}.parquet", p.schema(), p.name, parts, partitioned) for p in products
    }
    schemas = {p.name: p.schema() for p in products}
    rejected: list[Rejected] = []
    reasons: dict[str, list[str]] = {}
    try:
        for case in parts.cases:
            for b in range(parts.batches):
                failed = _merge_batch(parts, case, b, products, writers, schemas, settings, rejected)
                for cid, msg in failed.items():
                    reasons.setdefault(cid, []).append(f"{case}: {msg}")
        if rejected:
            raise PartsRejected(rejected)
        if station_mirror:
            _write_mirrors(parts, products, writers, schemas, station_mirror, reasons)
        rows = {name: w.rows for name, w in writers.items()}
        for w in writers.values():
            w.close()
    finally:
        for w in writers.values():
            w.abort()  # nothing left once closed
    status = {cid: "failed (" + "; ".join(v) + ")" for cid, v in reasons.items()}
    if status:
        log.warning("%d configuration(s) failed; see the status column of configurations.parquet", len(status))
    return Merged(rows, status)


def _merge_batch(parts: PartsFolder, case: str, b: int, products, writers, schemas, settings, rejected: list) -> dict:
    """One (case, batch): each product's part verified (its hash, its Parquet, its rows)
    and, while nothing is rejected, written; the batch's failures (config_id -> message)
    from the frequencies part.  A part that fails is appended to ``rejected``."""
    from sweep.io.results import conform, metadata_of, read_part

    receipt, why = parts.read_receipt(case, b)
    if receipt is None:
        rejected.append(
            why
            or Rejected(case, b, str(parts.receipt(case, b).relative_to(parts.root.parent)), "missing after the run")
        )
        return {}
    failed: dict[str, str] = {}
    for product in products:
        path = parts.path(case, b, product.name)
        rel = str(path.relative_to(parts.root.parent))
        try:
            data = load_part(path, receipt["parts"][product.name])
        except ValueError as exc:
            rejected.append(Rejected(case, b, rel, f"{exc}: solving {case} batch {b} again"))
            break
        try:
            table = read_part(data)
        except Exception as exc:  # the hash matched, yet the Parquet does not read
            rejected.append(Rejected(case, b, rel, f"unreadable ({type(exc).__name__}: {exc})"))
            break
        if product.name == "frequencies":
            failed = json.loads(metadata_of(table).get(FAILED_KEY, "{}"))
        problem = check_rows(table, product, case, parts.expected[b], set(failed), settings)
        if problem is not None:
            rejected.append(Rejected(case, b, rel, problem))
            break
        if rejected:
            continue
        w, schema = writers[product.name], schemas[product.name]
        if table.schema.equals(schema, check_metadata=False):  # the part as it is: adopted, not rewritten
            e = receipt["parts"][product.name]
            w.adopt(path, table, int(e["bytes"]), str(e["sha256"]), case, b)
        else:
            w.write(conform(table, schema), case, b)
    return failed


def _write_mirrors(
    parts: PartsFolder, products, writers, schemas, station_mirror: dict[str, str], reasons: dict
) -> None:
    """The second pass of a mirrored merge (see :func:`merge`); every part was verified
    by the first pass and is verified again as it is read."""
    from sweep.io.results import conform, metadata_of, mirrored_table, read_part

    for case in parts.cases:
        for b in range(parts.batches):
            receipt, _ = parts.read_receipt(case, b)
            if receipt is None:
                raise SweepError(f"{parts.receipt(case, b)} vanished during the merge; run the same command again")
            for product in products:
                table = read_part(load_part(parts.path(case, b, product.name), receipt["parts"][product.name]))
                copies = dict(part_identity(metadata_of(table)).get("copies", []))
                if not copies:
                    break
                if product.name == "frequencies":
                    failed = json.loads(metadata_of(table).get(FAILED_KEY, "{}"))
                    for cid, msg in failed.items():
                        if cid in copies:
                            reasons.setdefault(copies[cid], []).append(f"{case}: as its mirror image {cid}: {msg}")
                writers[product.name].write(
                    conform(
                        mirrored_table(table, copies, station_mirror, product.station_columns), schemas[product.name]
                    ),
                    case,
                    b,
                    "mirror",
                )
