"""Stage 2, enumerate: the loading space cut into fixed batches, one task per
(case, batch) whose part file is not finished yet.

The batches are the same whatever the number of workers (``[run] batch_size``
configurations each, in enumeration order), so a part file names its content:
parts/<case>/<product>-NNNNNN.parquet holds batch NNNNNN of that case, and
parts/<case>/batch-NNNNNN.json, its receipt, says it is finished.  The folder's
manifest.json records what the parts were computed from (config, database, code,
batch size, modes); parts of another manifest are discarded.  A batch is kept only
when its receipt and parts prove to be that batch's (:mod:`.integrity`).
"""

from __future__ import annotations

import json
import logging
import shutil
from collections.abc import Iterator
from dataclasses import dataclass, replace
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from sweep import __version__
from sweep.fingerprint import code_fingerprint
from sweep.io.atomic import write_text
from sweep.runner.integrity import BatchId, Rejected, check_batch, read_receipt, receipt_name
from sweep.runner.prepare import Prepared

if TYPE_CHECKING:
    from sweep.inputs.aerospec import FlutterSpec

__all__ = ["SolveSettings", "Task", "PartsFolder", "RUN_CODE", "tasks"]

log = logging.getLogger("sweep.run")

#: the entry module of a part's content: its import closure is fingerprinted (sweep.fingerprint)
RUN_CODE = ("sweep.runner.worker",)


@dataclass(frozen=True)
class SolveSettings:
    """What every task of a run shares.

    database : path of the HDF5 database (local workers open it once per process)
    database_sha256 : its content hash (cluster workers get the database shipped and
        find it by this hash)
    modes : coupled modes kept per configuration (rigid-body modes included)
    max_frequency_hz : modes above it are not written (None: all kept)
    min_label_mac : a mode is identified with its candidate reference at this MAC or more
    flutter : the config's [flutter] (None: no flutter product)
    """

    database: str
    database_sha256: str
    modes: int
    max_frequency_hz: float | None
    min_label_mac: float
    flutter: FlutterSpec | None = None


@dataclass(frozen=True)
class Task:
    """One (case, batch): the loadings as store codes (b, S) and their config IDs, the
    part file of each product (product name -> path) its results go to and the
    batch's receipt (written last)."""

    settings: SolveSettings
    case: str
    batch: int
    codes: np.ndarray
    config_ids: tuple[str, ...]
    parts: dict[str, str]
    receipt: str
    #: mirror-image copying (a config with station pairs on a symmetric aircraft):
    #: which loadings of the batch are solved (None: all), the ones that are not (their
    #: rows are their mirror image's, written by that one's batch), and for solved ones
    #: whose mirror image is in the space, (config_id, mirror's config_id)
    solve: np.ndarray | None = None
    mirrored: tuple[str, ...] = ()
    copies: tuple[tuple[str, str], ...] = ()

    @property
    def size(self) -> int:
        return len(self.config_ids)

    def __getstate__(self) -> dict:
        """The task as it travels to a worker (pickle: loky's processes, Dask's
        scheduler): the store codes in the narrowest unsigned integer type that holds
        them and the config IDs as 8 bytes each (their 16 hex digits), so that a batch of
        8,192 loadings on 4 stations is about 100 kB, not the 0.45 MB of int64 codes and
        Python strings (docs/cluster.md, "The client's memory").  :meth:`__setstate__`
        restores every field exactly: dtype, values, IDs."""
        state = dict(self.__dict__)
        state["codes"] = _Codes.pack(self.codes)
        for name in ("config_ids", "mirrored"):
            state[name] = _pack_ids(state[name])
        if self.copies:
            state["copies"] = tuple(_pack_ids(c) for c in zip(*self.copies, strict=True))
        return state

    def __setstate__(self, state: dict) -> None:
        state = dict(state)
        if isinstance(state["codes"], _Codes):
            state["codes"] = state["codes"].unpack()
        for name in ("config_ids", "mirrored"):
            state[name] = _unpack_ids(state[name])
        if state["copies"] and not isinstance(state["copies"][0][0], str):
            state["copies"] = tuple(zip(*(_unpack_ids(c) for c in state["copies"]), strict=True))
        for name, value in state.items():
            object.__setattr__(self, name, value)

    def solved(self) -> Task:
        """This task restricted to the loadings it solves."""
        if self.solve is None or bool(self.solve.all()):
            return self
        keep = np.nonzero(self.solve)[0]
        return replace(self, codes=self.codes[keep], config_ids=tuple(self.config_ids[i] for i in keep), solve=None)


@dataclass(frozen=True)
class _Codes:
    """Store codes packed for shipping: the values in ``packed`` (the narrowest unsigned
    type), the array's own dtype in ``dtype``."""

    packed: np.ndarray
    dtype: str

    @classmethod
    def pack(cls, codes: np.ndarray) -> _Codes | np.ndarray:
        if codes.dtype.kind not in "iu" or codes.size == 0 or int(codes.min()) < 0:
            return codes
        top = int(codes.max())
        narrow = next(t for t in (np.uint8, np.uint16, np.uint32, np.uint64) if top <= np.iinfo(t).max)
        return cls(np.ascontiguousarray(codes, dtype=narrow), codes.dtype.str)

    def unpack(self) -> np.ndarray:
        return self.packed.astype(np.dtype(self.dtype))


def _pack_ids(ids: tuple[str, ...]) -> tuple[str, ...] | bytes:
    """Config IDs (16 lowercase hex digits each, :func:`sweep.loadings.space.config_id`)
    as their bytes, 8 each; any other tuple as it is (so the round trip is exact)."""
    if not ids or not all(type(i) is str and len(i) == 16 for i in ids):
        return ids
    text = "".join(ids)
    if text != text.lower():
        return ids
    try:
        raw = bytes.fromhex(text)
    except ValueError:
        return ids
    return raw if len(raw) == 8 * len(ids) else ids  # fromhex skips whitespace: then not hex


def _unpack_ids(packed: tuple[str, ...] | bytes) -> tuple[str, ...]:
    if not isinstance(packed, bytes):
        return packed
    text = packed.hex()
    return tuple(text[i : i + 16] for i in range(0, len(text), 16))


class PartsFolder:
    """reports/NAME/parts: the finished part files of a run and their manifest.

    parts/<case>/<product>-NNNNNN.parquet holds batch NNNNNN of that case for one
    product; a (case, batch) is finished when its receipt batch-NNNNNN.json is the
    batch's of ``expected`` (the enumeration's, :func:`.integrity.batch_identities`)
    and every product's part has the size and SHA-256 the receipt records."""

    def __init__(
        self,
        root: Path,
        cases: tuple[str, ...],
        count: int,
        batch_size: int,
        products: tuple[str, ...] = ("frequencies",),
        expected: list[BatchId] | None = None,
    ):
        self.root = root
        self.cases = cases
        self.count = count
        self.batch_size = batch_size
        self.products = products
        self.expected = expected if expected is not None else []
        #: the batches :meth:`finished` found damaged or foreign the last time (not the merely unfinished)
        self.rejected: list[Rejected] = []
        self._said: set[str] = set()

    @property
    def batches(self) -> int:
        return (self.count + self.batch_size - 1) // self.batch_size

    def path(self, case: str, batch: int, product: str = "frequencies") -> Path:
        return self.root / case / f"{product}-{batch:06d}.parquet"

    def paths(self, case: str, batch: int) -> dict[str, str]:
        return {p: str(self.path(case, batch, p)) for p in self.products}

    def receipt(self, case: str, batch: int) -> Path:
        return self.root / case / receipt_name(batch)

    def all_parts(self, product: str = "frequencies") -> list[Path]:
        """Every part of one product, case by case, in batch order (the merge order)."""
        return [self.path(c, b, product) for c in self.cases for b in range(self.batches)]

    def batch_size_of(self, batch: int) -> int:
        return min(self.batch_size, self.count - batch * self.batch_size)

    def open(self, manifest: dict, fresh: bool) -> None:
        """Keep the finished parts when the manifest is unchanged (resume), else
        discard them; clear temporary files a killed worker left; write the manifest."""
        mfile = self.root / "manifest.json"
        if self.root.exists():
            old = None
            try:
                old = json.loads(mfile.read_text())
            except (OSError, ValueError):
                pass
            if fresh or old != manifest:
                if not fresh and old is not None:
                    log.info("config, database or tool changed since the finished parts were written: starting over")
                shutil.rmtree(self.root)
        self.root.mkdir(parents=True, exist_ok=True)
        for tmp in self.root.rglob(".*.tmp-*"):
            tmp.unlink(missing_ok=True)  # left by a killed worker
        for case in self.cases:
            (self.root / case).mkdir(exist_ok=True)
        write_text(mfile, json.dumps(manifest, indent=1))

    def check(self, case: str, batch: int) -> tuple[dict | None, Rejected | None]:
        """(receipt, None) when the (case, batch) is finished, (None, why) when its
        files are there but do not prove it, (None, None) when it was never solved."""
        return check_batch(self.root, case, self.expected[batch], self.products, self.root.parent)

    def read_receipt(self, case: str, batch: int) -> tuple[dict | None, Rejected | None]:
        """As :meth:`check`, the parts' bytes not read (the merge hashes them as it reads them)."""
        return read_receipt(self.root, case, self.expected[batch], self.products, self.root.parent)

    def finished(self) -> set[tuple[str, int]]:
        """The (case, batch) pairs already finished (:meth:`check`); every batch whose
        files are rejected is logged once, with the file and the reason."""
        done = set()
        self.rejected = []
        for c in self.cases:
            for b in range(self.batches):
                receipt, rejected = self.check(c, b)
                if receipt is not None:
                    done.add((c, b))
                elif rejected is not None:
                    self.say(rejected)
                    if not rejected.incomplete:
                        self.rejected.append(rejected)
        return done

    def say(self, rejected: Rejected) -> None:
        """Log a rejected batch once per run (a warning unless it was only left
        unfinished by a stopped run)."""
        text = str(rejected)
        if text not in self._said:
            self._said.add(text)
            log.log(logging.INFO if rejected.incomplete else logging.WARNING, "%s", text)

    def discard(self, case: str, batch: int) -> None:
        """Make a (case, batch) unfinished: its receipt goes, so it is solved again."""
        self.receipt(case, batch).unlink(missing_ok=True)


def manifest(prep: Prepared, settings: SolveSettings) -> dict:
    """What the parts are computed from: a change of any entry discards them."""
    cfg = prep.cfg
    return {
        "config_sha256": cfg.sha256,
        "database_sha256": settings.database_sha256,
        "batch_size": cfg.batch_size,
        "modes": settings.modes,
        "max_frequency_hz": settings.max_frequency_hz,
        "min_label_mac": settings.min_label_mac,
        "cases": list(prep.cases),
        "configurations": prep.space.count(),
        "tool_version": __version__,
        "products": list(parts_products(settings)),
        "code_sha256": code_fingerprint(RUN_CODE),
    }


def parts_products(settings: SolveSettings) -> tuple[str, ...]:
    from sweep.runner.products import products_for

    return tuple(p.name for p in products_for(settings))


def tasks(prep: Prepared, parts: PartsFolder, settings: SolveSettings) -> Iterator[Task]:
    """One task per unfinished (case, batch); the space is enumerated once for all
    cases and each batch's codes and IDs are made once."""
    finished = parts.finished()
    for b, batch in enumerate(prep.space.iter_batches(prep.cfg.batch_size)):
        todo = [c for c in prep.cases if (c, b) not in finished]
        if not todo:
            continue
        codes = prep.encode(batch)
        ids = tuple(prep.space.config_ids(batch))
        solve: np.ndarray | None = None
        mirrored: tuple[str, ...] = ()
        copies: tuple[tuple[str, str], ...] = ()
        if prep.mirror:
            m = prep.space.mirrors(batch, ids)
            solve = m.solve
            mirrored = tuple(ids[i] for i in np.nonzero(~m.solve)[0])
            pair = m.solve & m.mirror_in_space & ~m.self_symmetric
            copies = tuple((ids[i], m.mirror_id[i]) for i in np.nonzero(pair)[0])
        for case in todo:
            yield Task(
                settings=settings,
                case=case,
                batch=b,
                codes=codes,
                config_ids=ids,
                parts=parts.paths(case, b),
                receipt=str(parts.receipt(case, b)),
                solve=solve,
                mirrored=mirrored,
                copies=copies,
            )
