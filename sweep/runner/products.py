"""What a task produces: one table per product, one part file per (product, case, batch).

Every run has the ``frequencies`` product (frequencies.parquet: the coupled modes of
every loading); other stages of the per-loading work plug in as further products:
``flutter`` (flutter.parquet, from the same coupled modes and the database's Q_FM)
when the config has a [flutter] table.  A product turns a batch's coupled
modes (:class:`~sweep.modes.coupling.BatchModes`, with the shapes when it asks for them) into
a table; its parts are merged, in enumeration order, into reports/NAME/<name>.parquet.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from sweep.flutter.aero.gaf import GAFTable
from sweep.modes.coupling import BatchModes, Coupler

__all__ = ["CaseData", "Product", "Frequencies", "Flutter", "products_for"]


@dataclass(frozen=True)
class CaseData:
    """What a worker holds for one case: the coupler and the case's Q_FM(M, k) (None
    when the database has no aerodynamics)."""

    coupler: Coupler
    gaf: GAFTable | None = None


class Product:
    """One table per task.  ``needs_shapes``: whether :meth:`table` needs the coupled
    mode shapes X of the batch (solve_batch's ``keep_shapes``).  ``key``: the columns
    that name a row, each key at most once in the merged table (the exactly-once
    check, :mod:`.integrity`; the table needs a ``config_id`` column)."""

    name = ""
    needs_shapes = False
    #: columns holding station names or labels that start with one: swapped to the mirror
    #: station when a loading's rows are copied to its mirror image
    station_columns: tuple[str, ...] = ()
    key: tuple[str, ...] = ("config_id", "case")

    def rows_optional(self, settings) -> bool:
        """Whether a configuration that did not fail may have no row (else the merge
        rejects a part that leaves one out)."""
        return False

    def rows_per_configuration(self, settings) -> int | None:
        """How many rows each configuration with rows has, when that is fixed (the merge
        rejects a part where one has another number); None: any."""
        return None

    def schema(self):
        raise NotImplementedError

    def table(self, data: CaseData, task, modes: BatchModes):
        """The product's table of one task (pyarrow.Table) from the batch's modes."""
        raise NotImplementedError


class Frequencies(Product):
    """frequencies.parquet: one row per (configuration, case, mode)."""

    name = "frequencies"
    station_columns = ("label", "label_station", "candidate", "station_max")
    key = ("config_id", "case", "mode")

    def rows_optional(self, settings) -> bool:
        return settings.max_frequency_hz is not None  # no mode below the cut-off: no row

    def schema(self):
        from sweep.io.results import frequency_schema

        return frequency_schema()

    def table(self, data: CaseData, task, modes: BatchModes):
        from sweep.io.results import frequency_table

        keep = modes.ok[:, None] & np.isfinite(modes.frequency_hz)
        fmax = task.settings.max_frequency_hz
        if fmax is not None:
            keep &= modes.frequency_hz <= fmax
        cp = data.coupler
        return frequency_table(list(task.config_ids), task.case, modes, cp.references, cp.stations, keep)


def mode_labels(cp: Coupler, modes: BatchModes) -> list[list[str | None]]:
    """The frequencies product's label text of every mode of a batch (None: unlabelled)."""
    text = [r.text for r in cp.references]
    return [[text[i] if i >= 0 else None for i in row] for row in modes.label.tolist()]


def mode_identities(cp: Coupler, modes: BatchModes, codes: np.ndarray, labels=None) -> list:
    """What every mode of a batch resembles (:class:`sweep.flutter.mechanism.ModeIdentity`),
    from the frequencies product's columns: label, candidate and its MAC, store energy share
    and the station holding most of it with the store the loading (``codes``, (B, S)) carries there."""
    from sweep.flutter.mechanism import ModeIdentity
    from sweep.modes.coupling import NO_STORE

    text = [r.text for r in cp.references]
    labels = mode_labels(cp, modes) if labels is None else labels
    stations = list(cp.stations)
    names = [s.name for s in cp.stores]
    cand = modes.candidate.tolist()  # the batch's columns as Python values once, not per mode
    cmac = modes.candidate_mac.tolist()
    energy = modes.store_energy_fraction.tolist()
    where = modes.station_max.tolist()
    carried = np.asarray(codes).tolist()
    out = []
    for b in range(modes.frequency_hz.shape[0]):
        st: list[str | None] = []
        so: list[str | None] = []
        row = carried[b]
        for j in where[b]:
            code = row[j] if j >= 0 else NO_STORE
            if j < 0 or code == NO_STORE:
                st.append(None)
                so.append(None)
            else:
                st.append(stations[j])
                so.append(names[code])
        out.append(
            ModeIdentity(
                label=tuple(labels[b]),
                candidate=tuple(text[i] if i >= 0 else None for i in cand[b]),
                candidate_mac=tuple(cmac[b]),
                store_energy=tuple(energy[b]),
                station=tuple(st),
                store=tuple(so),
            )
        )
    return out


class Flutter(Product):
    """flutter.parquet: one row per (loading, case, flight condition) for the loadings
    the [flutter] fraction selects, from the coupled modes of the batch
    (Q_c = X_A^T Q_FM X_A per loading and Mach number, every loading and condition of
    the batch solved together: :func:`sweep.flutter.coupled.batch_flutter`)."""

    name = "flutter"
    needs_shapes = True
    station_columns = ("label", "min_damping_label", "dominant_station")
    key = ("config_id", "case", "condition")

    def __init__(self, spec):
        self.spec = spec

    def rows_optional(self, settings) -> bool:
        return self.spec.fraction < 1.0  # the loadings the fraction leaves out have no row

    def rows_per_configuration(self, settings) -> int | None:
        return len(self.spec.conditions)  # one per flight condition

    def meta(self) -> dict:
        meta = {k: v for k, v in asdict(self.spec).items() if k != "file"}
        meta["conditions"] = [{k: v for k, v in c.items() if k != "key"} for c in meta["conditions"]]
        return meta

    def schema(self):
        from sweep.io.results import flutter_schema

        return flutter_schema(self.meta())

    def table(self, data: CaseData, task, modes: BatchModes):
        from sweep.flutter.coupled import batch_flutter
        from sweep.io.results import flutter_table

        if data.gaf is None:  # prepare() refuses a [flutter] without aerodynamics; a database edited since
            raise ValueError(f"case {task.case}: the database has no aerodynamics for [flutter]")
        pick = np.array([i for i, cid in enumerate(task.config_ids) if self.spec.selects(cid)], dtype=np.int64)
        rows = []
        if pick.size:
            assert modes.X is not None  # needs_shapes: solve_batch kept them
            labels = mode_labels(data.coupler, modes)
            idents = mode_identities(data.coupler, modes, task.codes, labels)
            res = batch_flutter(
                data.gaf,
                modes.frequency_hz[pick],
                modes.X[pick],
                modes.ok[pick],
                [modes.message[i] for i in pick],
                data.coupler.n,
                self.spec,
                [labels[i] for i in pick],
                idents=[idents[i] for i in pick],
            )
            for r in res:
                rows.append({"config_id": task.config_ids[int(pick[r.b])], **r.row})
        return flutter_table(rows, task.case, self.meta())


def products_for(settings) -> tuple[Product, ...]:
    """The products of a run, the frequencies first; flutter with a [flutter] table."""
    flutter = getattr(settings, "flutter", None)
    return (Frequencies(),) + ((Flutter(flutter),) if flutter is not None else ())
