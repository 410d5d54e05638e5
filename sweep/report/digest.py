"""The report of a large run, in bounded memory: one streaming pass over each table.

Above ``[run] partition_above`` configuration-cases (10^6 by default) frequencies.parquet and
flutter.parquet are folders (:mod:`sweep.io.dataset`) and clearance, boundary and violations
hold their rows batch by batch (:mod:`sweep.runner.judge`).  ``sweep report`` then does not
read any table whole.  It reads each part, or each row group of a single file, once, with
the columns it needs, and keeps only:

- **exact aggregates**, each a few numbers per (case, condition), per (station, store), per
  (case, mode label) or per check: counts, verdicts, least values and where they are, and
  margin medians from a histogram of 0.05 % bins;
- **the loadings the page shows**: the :data:`~sweep.report.explore.MAX_LOADINGS` // 2 least
  cleared (clearance order, merged batch by batch) and as many more drawn at random (bottom-k
  of a seeded hash of config_id: a uniform sample that does not depend on the order of the
  rows), the audited ones, the ten lowest flutter speeds, each check's
  :data:`~sweep.report.page.SHOWN` worst violations; with their rows of every table;
- configurations.parquet as a sorted 64-bit hash of config_id with each station's store code
  and the store mass: 8 + 4 + one byte per station, about 17 bytes per loading (170 MB at 10^7).

Medians of the mode frequencies, the frequency figures and the per-station medians are of the
shown loadings' rows (the page says so); every count, least and largest value is over all.
The peak memory is one part (or row group) of the largest table plus the above.
"""

from __future__ import annotations

import json
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq

from sweep.io.dataset import read_matching

__all__ = ["Digest", "digest", "is_large", "MARGIN_BIN"]

#: margin histogram bin, % (the medians of "Flutter by station store" are exact to this)
MARGIN_BIN = 0.05
_MARGIN_LO, _MARGIN_HI = -100.0, 400.0
_NBINS = int(round((_MARGIN_HI - _MARGIN_LO) / MARGIN_BIN)) + 2  # with one bin below and one above
_ROWS = 65_536  # rows per batch read from a single file
_ORDER = ["margin_percent", "flutter_speed_m_s", "config_id"]


def is_large(out: Path) -> bool:
    """Whether the run's per-loading tables are partitioned (the report streams them)."""
    from sweep.io.dataset import is_dataset

    return any(is_dataset(out / n) for n in ("frequencies.parquet", "flutter.parquet"))


def _hash(ids) -> np.ndarray:
    """A 64-bit hash of each config_id (pandas' hash_array: stable across runs)."""
    return pd.util.hash_array(np.asarray(ids, dtype=object), categorize=False)


def _sample_key(h: np.ndarray) -> np.ndarray:
    """The seeded random key of each loading (bottom-k sampling): a mix of its hash."""
    x = (h ^ np.uint64(0x9E3779B97F4A7C15)) * np.uint64(0xBF58476D1CE4E5B9)
    return x ^ (x >> np.uint64(31))


def _chunks(path: Path, columns: list[str]) -> Iterator[pd.DataFrame]:
    """A table's rows in bounded pieces with ``columns`` (those it has): a dataset folder
    file by file, a single file row group by row group (at most ``_ROWS`` rows)."""
    from sweep.io.dataset import MANIFEST, is_dataset, parquet_file, read_schema

    names = set(read_schema(path).names)
    cols = [c for c in columns if c in names]
    if is_dataset(path):
        for e in json.loads((path / MANIFEST).read_bytes())["files"]:
            yield pq.read_table(path / e["file"], columns=cols).to_pandas()
        return
    f = parquet_file(path)
    for b in f.iter_batches(batch_size=_ROWS, columns=cols):
        yield pa.Table.from_batches([b]).to_pandas()


def _keep_first(have: pd.DataFrame | None, more: pd.DataFrame, by: list[str], n: int) -> pd.DataFrame:
    """The first ``n`` rows by ``by`` (nulls last) of the rows kept so far and ``more``."""
    both = more if have is None else pd.concat([have, more], ignore_index=True)
    return both.sort_values(by, na_position="last", kind="stable").head(n).reset_index(drop=True)


@dataclass
class _Conf:
    """configurations.parquet compacted: sorted id hashes, each station's store code, mass."""

    h: np.ndarray
    codes: dict[str, np.ndarray]
    stores: dict[str, list[str]]
    mass: np.ndarray

    @classmethod
    def read(cls, path: Path, stations: list[str]) -> _Conf:
        hs: list[np.ndarray] = []
        masses: list[np.ndarray] = []
        codes: dict[str, list[np.ndarray]] = {s: [] for s in stations}
        stores: dict[str, list[str]] = {s: [] for s in stations}
        for c in _chunks(path, ["config_id", "total_store_mass_kg", *stations]):
            hs.append(_hash(c["config_id"].astype(str)))
            masses.append(c["total_store_mass_kg"].to_numpy(dtype=np.float32))
            for s in stations:
                vals = c[s].astype(str).to_numpy(dtype=object)
                stores[s] += [v for v in pd.unique(vals) if v not in set(stores[s])]
                codes[s].append(pd.Categorical(vals, categories=stores[s]).codes.astype(np.int16))
        h = np.concatenate(hs) if hs else np.zeros(0, np.uint64)
        order = np.argsort(h, kind="stable")
        h = h[order]
        if len(h) > 1 and (h[1:] == h[:-1]).any():
            raise ValueError(f"{path}: two config_ids share a 64-bit hash; the report cannot stream this run")
        return cls(
            h,
            {s: np.concatenate(codes[s])[order] if codes[s] else np.zeros(0, np.int16) for s in stations},
            stores,
            (np.concatenate(masses) if masses else np.zeros(0, np.float32))[order],
        )

    def rows(self, ids) -> np.ndarray:
        """Positions of the loadings ``ids`` (-1: not in configurations.parquet)."""
        h = _hash(ids)
        i = np.searchsorted(self.h, h)
        i = np.minimum(i, max(len(self.h) - 1, 0))
        ok = (len(self.h) > 0) & (self.h[i] == h) if len(self.h) else np.zeros(len(h), bool)
        return np.where(ok, i, -1)


@dataclass
class _StationAgg:
    """Per (station, store): loadings, not cleared, least flutter speed and margin, margin
    histogram (clearance.parquet joined with configurations.parquet)."""

    n: dict = field(default_factory=dict)

    def add(self, station: str, code: np.ndarray, clear: pd.DataFrame) -> None:
        nc = clear["cleared"].eq(False).to_numpy(dtype=bool)
        v = clear["flutter_speed_m_s"].to_numpy(dtype=float)
        m = clear["margin_percent"].to_numpy(dtype=float)
        for k in np.unique(code):
            sel = code == k
            a = self.n.setdefault((station, int(k)), [0, 0, np.inf, np.inf, np.zeros(_NBINS, np.int64)])
            a[0] += int(sel.sum())
            a[1] += int(nc[sel].sum())
            vs, ms = v[sel], m[sel]
            if np.isfinite(vs).any():
                a[2] = min(a[2], float(np.nanmin(vs)))
            fm = ms[np.isfinite(ms)]
            if len(fm):
                a[3] = min(a[3], float(fm.min()))
                b = np.clip(np.floor((fm - _MARGIN_LO) / MARGIN_BIN).astype(np.int64) + 1, 0, _NBINS - 1)
                a[4] += np.bincount(b, minlength=_NBINS)


def _hist_median(h: np.ndarray) -> float:
    """The median of the margins of a histogram (the centre of the bin holding it)."""
    n = int(h.sum())
    if n == 0:
        return float("nan")
    k = int(np.searchsorted(np.cumsum(h), (n + 1) / 2.0))
    if k == 0:
        return _MARGIN_LO
    if k == _NBINS - 1:
        return _MARGIN_HI
    return _MARGIN_LO + (k - 1 + 0.5) * MARGIN_BIN


@dataclass
class Digest:
    """What the report of a large run shows (module docstring)."""

    loadings: int  # clearance rows
    shown: pd.Index  # the loadings embedded: the least cleared first, then the sample
    least: int  # how many of ``shown`` are the least cleared
    clear: pd.DataFrame  # clearance rows of ``shown``, in that order
    flutter: pd.DataFrame | None  # flutter rows of ``shown`` and of the lowest flutter speeds
    boundary: pd.DataFrame | None  # boundary rows of ``shown``
    lowest: pd.DataFrame | None  # the TOP lowest flutter rows (all columns the page uses)
    conditions: pd.DataFrame  # per condition: rows, crossings, not cleared, lowest speed and where
    verdicts: pd.DataFrame  # per (case, condition): rows, not cleared, cleared, no verdict, failed bits, lowest
    groups: pd.DataFrame  # what flutters at the critical rows of the loadings not cleared
    stations: pd.DataFrame  # per (station, store): loadings, not cleared, lowest speed, median/least margin
    labelled: dict[str, pd.DataFrame]  # per case: labelled frequency rows of the shown and audited loadings
    modes: dict[str, pd.DataFrame]  # per case, per label: count, min, max, argmin id, argmax id (all loadings)
    solved: dict[str, int]  # per case: loadings with a labelled row
    violations: pd.DataFrame  # per check its SHOWN worst violations
    conf: pd.DataFrame  # configurations.parquet rows of every loading the page names


def digest(out: Path, info, stations: list[str], cases: list[str], *, shown_max: int, top: int, worst: int) -> Digest:
    """Stream the run's tables in ``out`` once each (module docstring).  ``shown_max``: the
    loadings embedded (half least cleared, half sampled); ``top``: the lowest flutter speeds
    listed; ``worst``: violations per check listed."""
    conf = _Conf.read(out / "configurations.parquet", stations)
    has_flutter = (out / "flutter.parquet").exists() and (out / "clearance.parquet").exists()
    cl = _clearance_pass(out / "clearance.parquet", conf, stations, shown_max) if has_flutter else None
    picked = [] if cl is None else list(cl.clear["config_id"])
    fp = _flutter_pass(out, set(picked), top) if has_flutter else None
    audited: set[str] = set()
    if (out / "audit.parquet").exists():
        audited = set(pd.read_parquet(out / "audit.parquet", columns=["config_id"])["config_id"].astype(str))
    want = set(picked) | audited
    labelled, modes, solved = {}, {}, {}
    for case in cases:
        labelled[case], modes[case], solved[case] = _frequencies(out / "frequencies.parquet", case, want)
    worst_v = _violations_pass(out / "violations.parquet", worst)
    # configurations.parquet: the rows of every loading the page names
    named = want | set(worst_v["config_id"].astype(str))
    if fp is not None:
        if fp.lowest is not None:
            named |= set(fp.lowest["config_id"])
        named |= {x for x in fp.conditions["at"] if isinstance(x, str)}
    for m in modes.values():
        named |= set(m["argmin"]) | set(m["argmax"])
    conf_rows = read_matching(out / "configurations.parquet", "config_id", named).set_index("config_id")
    empty = pd.DataFrame()
    return Digest(
        loadings=0 if cl is None else cl.loadings,
        shown=pd.Index(picked),
        least=0 if cl is None else cl.least,
        clear=empty if cl is None else cl.clear,
        flutter=None if fp is None else fp.rows,
        boundary=None if fp is None else fp.boundary,
        lowest=None if fp is None else fp.lowest,
        conditions=empty if fp is None else fp.conditions,
        verdicts=empty if fp is None else fp.verdicts,
        groups=empty if cl is None else cl.groups,
        stations=empty if cl is None else cl.stations(conf, stations),
        labelled=labelled,
        modes=modes,
        solved=solved,
        violations=worst_v,
        conf=conf_rows,
    )


@dataclass
class _Clearance:
    loadings: int
    least: int
    clear: pd.DataFrame  # the least cleared, then the sample
    groups: pd.DataFrame
    agg: _StationAgg

    def stations(self, conf: _Conf, stations: list[str]) -> pd.DataFrame:
        rows = []
        order = sorted(self.agg.n.items(), key=lambda kv: (stations.index(kv[0][0]), conf.stores[kv[0][0]][kv[0][1]]))
        for (s, code), a in order:
            rows.append((s, conf.stores[s][code], a[0], a[1], a[2], _hist_median(a[4]), a[3]))
        cols = ["station", "store", "loadings", "not_cleared", "v_min", "margin_median", "margin_min"]
        return pd.DataFrame(rows, columns=cols)


def _clearance_pass(path: Path, conf: _Conf, stations: list[str], shown_max: int) -> _Clearance:
    """clearance.parquet once: the least cleared, the sample, per station store, what flutters."""
    from sweep.report.explore import mechanism_words

    least = sample = None
    agg = _StationAgg()
    grp: dict[str, list] = {}
    n = 0
    for c in _chunks(path, list(_clearance_columns())):
        n += len(c)
        c = c.assign(config_id=c["config_id"].astype(str))
        least = _keep_first(least, c, _ORDER, shown_max // 2)
        sample = _keep_first(sample, c.assign(_k=_sample_key(_hash(c["config_id"]))), ["_k"], shown_max)
        pos = conf.rows(c["config_id"])
        inside = pos >= 0
        for s in stations:
            agg.add(s, conf.codes[s][pos[inside]], c[inside])
        bad = c[c["cleared"].eq(False) & c["mechanism"].notna()]
        for what, g in bad.groupby(bad["mechanism"].astype(str).map(mechanism_words), sort=False):
            a = grp.setdefault(str(what), [0, np.inf, -np.inf, np.inf])
            a[0] += len(g)
            a[1] = min(a[1], float(g["flutter_frequency_hz"].min()))
            a[2] = max(a[2], float(g["flutter_frequency_hz"].max()))
            a[3] = min(a[3], float(g["flutter_speed_m_s"].min()))
    if least is None:
        least = pd.DataFrame({c: pd.Series(dtype=object) for c in _clearance_columns()})
    rows = least
    if sample is not None:
        rest = sample[~sample["config_id"].isin(set(least["config_id"]))].head(shown_max - len(least))
        rows = pd.concat([least, rest.drop(columns="_k")], ignore_index=True)
    groups = pd.DataFrame([(w, *a) for w, a in grp.items()], columns=["what", "loadings", "f_min", "f_max", "v_min"])
    groups = groups.sort_values(["loadings", "v_min"], ascending=[False, True], kind="stable").reset_index(drop=True)
    return _Clearance(n, len(least), rows.reset_index(drop=True), groups, agg)


@dataclass
class _Flutter:
    rows: pd.DataFrame | None  # the shown loadings' rows and the lowest ones
    boundary: pd.DataFrame | None
    lowest: pd.DataFrame | None
    conditions: pd.DataFrame
    verdicts: pd.DataFrame


def _flutter_pass(out: Path, keep: set[str], top: int) -> _Flutter:
    """flutter.parquet and boundary.parquet once: per condition, per (case, condition), the
    lowest rows, the rows of the shown loadings."""
    cond_acc: dict[str, list] = {}
    ver_acc: dict[tuple[str, str], list] = {}
    pieces, lowest = [], None
    for f in _chunks(out / "flutter.parquet", _flutter_columns()):
        f = f.assign(
            config_id=f["config_id"].astype(str), case=f["case"].astype(str), condition=f["condition"].astype(str)
        )
        for cond, g in f.groupby("condition", sort=False):
            _condition_add(cond_acc, str(cond), g)
        for (case, cond), g in f.groupby(["case", "condition"], sort=False):
            if str(cond).startswith("matched ISA "):  # its verdicts are boundary.parquet's (below)
                a = ver_acc.setdefault((case, cond), [0, 0, 0, 0, {}, np.inf, float(g["density_kg_m3"].iloc[0])])
                a[5] = min(a[5], _least(g["flutter_speed_m_s"]))
            else:
                _verdict_add(ver_acc, case, cond, g, g["cleared"], np.where(g["cleared"].eq(False), 1, 0))
        found = f[f["flutter_speed_m_s"].notna()]
        if len(found):
            lowest = _keep_first(lowest, found, ["flutter_speed_m_s", "case", "condition", "config_id"], top)
        pieces.append(f[f["config_id"].isin(keep)])
    rows = pd.concat(pieces, ignore_index=True) if pieces else None
    if lowest is not None and rows is not None:
        extra = lowest[~lowest["config_id"].isin(keep)]
        rows = pd.concat([rows, extra], ignore_index=True) if len(extra) else rows
    bnd = _boundary_pass(out / "boundary.parquet", keep, ver_acc) if (out / "boundary.parquet").exists() else None
    conds = pd.DataFrame(
        [(k, *v) for k, v in cond_acc.items()], columns=["condition", "rows", "hit", "not_cleared", "v_min", "at"]
    )
    verdicts = pd.DataFrame(
        [(c, k, *v) for (c, k), v in ver_acc.items()],
        columns=["case", "condition", "rows", "not_cleared", "cleared", "no_verdict", "bits", "v_min", "rho"],
    )
    return _Flutter(rows, bnd, lowest, conds, verdicts)


def _least(s: pd.Series) -> float:
    v = s.to_numpy(dtype=float)
    return float(np.nanmin(v)) if np.isfinite(v).any() else np.inf


def _condition_add(acc: dict, cond: str, g: pd.DataFrame) -> None:
    a = acc.setdefault(cond, [0, 0, 0, np.inf, None])
    v = g["flutter_speed_m_s"].to_numpy(dtype=float)
    a[0] += len(g)
    a[1] += int(np.isfinite(v).sum())
    a[2] += int(g["cleared"].eq(False).sum())
    if np.isfinite(v).any():
        i = int(np.nanargmin(v))
        if v[i] < a[3]:
            a[3], a[4] = float(v[i]), str(g["config_id"].iloc[i])


def _boundary_pass(path: Path, keep: set[str], ver_acc: dict) -> pd.DataFrame | None:
    """boundary.parquet once: the envelope rows' verdicts into ``ver_acc``; the shown rows."""
    from sweep.report.explore import CRITERIA

    pieces = []
    for b in _chunks(path, _boundary_columns()):
        b = b.assign(
            config_id=b["config_id"].astype(str), case=b["case"].astype(str), condition=b["condition"].astype(str)
        )
        for (case, cond), g in b.groupby(["case", "condition"], sort=False):
            bits = np.where(g["speed_cleared"].eq(False), CRITERIA["speed margin"], 0) | np.where(
                g["damping_cleared"].eq(False), CRITERIA["damping"], 0
            )
            on = (g["cleared"].notna() | g["margin_percent"].notna()).to_numpy()
            _verdict_add(ver_acc, case, cond, g, g["cleared"].where(on, None), np.where(on, bits, 0), lowest_from=False)
        pieces.append(b[b["config_id"].isin(keep)])
    return pd.concat(pieces, ignore_index=True) if pieces else None


def _violations_pass(path: Path, worst: int) -> pd.DataFrame:
    """violations.parquet once: each placement check's ``worst`` rows (smallest margin)."""
    from sweep.modes.placement import VIOLATION_COLUMNS

    kept = pd.DataFrame(columns=VIOLATION_COLUMNS)
    for v in _chunks(path, list(VIOLATION_COLUMNS)):
        v = v[~v["type"].astype(str).isin(["flutter", "damping"])]
        if not len(v):
            continue
        v = v.assign(check=v["check"].astype(str), case=v["case"].astype(str), config_id=v["config_id"].astype(str))
        both = pd.concat([kept, v], ignore_index=True) if len(kept) else v
        kept = pd.concat(
            [
                g.sort_values(["margin", "case", "config_id"], kind="stable").head(worst)
                for _, g in both.groupby("check")
            ],
            ignore_index=True,
        )
    return kept


def _verdict_add(acc, case, cond, g, cleared, bits, lowest_from: bool = True) -> None:
    a = acc.setdefault(
        (case, cond), [0, 0, 0, 0, 0, np.inf, float(g["density_kg_m3"].iloc[0]) if "density_kg_m3" in g else np.nan]
    )
    a[0] += len(g)
    a[1] += int(cleared.eq(False).sum())
    a[2] += int(cleared.eq(True).sum())
    a[3] += int(cleared.isna().sum())
    a[4] = _or_counts(a[4], bits)
    if lowest_from:
        gv = g["flutter_speed_m_s"].to_numpy(dtype=float)
        if np.isfinite(gv).any():
            a[5] = min(a[5], float(np.nanmin(gv)))


def _or_counts(have, bits) -> dict:
    """Rows per criterion bit (a dict bit -> count) plus ``bits``' rows."""
    out = dict(have) if isinstance(have, dict) else {}
    b = np.asarray(bits, dtype=int)
    for bit in (1, 2, 4):
        k = int(((b & bit) > 0).sum())
        if k:
            out[bit] = out.get(bit, 0) + k
    return out


def _frequencies(path: Path, case: str, want: set[str]) -> tuple[pd.DataFrame, pd.DataFrame, int]:
    """One case of frequencies.parquet, streamed: the labelled rows of the loadings ``want``;
    per label its count, min, max and the loadings at the two; the loadings with a label."""
    from sweep.io.dataset import MANIFEST, is_dataset

    cols = ["config_id", "mode", "label", "label_kind", "label_station", "label_store", "frequency_hz", "label_mac"]
    if is_dataset(path):
        files = [path / e["file"] for e in json.loads((path / MANIFEST).read_bytes())["files"] if e["case"] == case]
        chunks: Iterator[pd.DataFrame] = (pq.read_table(p, columns=cols).to_pandas() for p in files)
    else:
        from sweep.io.results import read_labelled

        chunks = iter([read_labelled(path, case)])
    acc: dict[str, list] = {}
    keep = []
    solved = 0
    for f in chunks:
        f = f[f["label"].notna()]
        if not len(f):
            continue
        ids = f["config_id"].astype(str)
        solved += int(ids.nunique())
        lab = f["label"].astype(str)
        hz = f["frequency_hz"].to_numpy(dtype=float)
        for label, idx in lab.groupby(lab, sort=False).indices.items():
            x = hz[idx]
            i, j = int(np.argmin(x)), int(np.argmax(x))
            a = acc.setdefault(label, [0, np.inf, None, -np.inf, None])
            a[0] += len(idx)
            if x[i] < a[1]:
                a[1], a[2] = float(x[i]), ids.iloc[idx[i]]
            if x[j] > a[3]:
                a[3], a[4] = float(x[j]), ids.iloc[idx[j]]
        keep.append(f[ids.isin(want).to_numpy()])
    modes = pd.DataFrame(
        [(k, a[0], a[1], a[3], a[2], a[4]) for k, a in acc.items()],
        columns=["label", "count", "min", "max", "argmin", "argmax"],
    ).set_index("label")
    rows = pd.concat(keep, ignore_index=True) if keep else pd.DataFrame(columns=cols)
    for c in ("label", "label_kind", "label_station", "label_store"):
        if c in rows:
            rows[c] = rows[c].astype("category")
    return rows.reset_index(drop=True), modes, solved


def _clearance_columns() -> tuple[str, ...]:
    from sweep.flutter.clearance import CLEARANCE_COLUMNS

    return tuple(CLEARANCE_COLUMNS)


def _flutter_columns() -> list[str]:
    return [
        "config_id",
        "case",
        "condition",
        "mach",
        "density_kg_m3",
        "altitude_m",
        "matched",
        "flutter_speed_m_s",
        "flutter_eas_m_s",
        "flutter_frequency_hz",
        "flutter_k",
        "mode",
        "label",
        "crossing",
        "cleared",
        "margin_percent",
        "limit_eas_m_s",
        "min_damping",
        "min_damping_mode",
        "min_damping_label",
        "min_damping_speed_m_s",
        "critical_damping",
        "critical_damping_mode",
        "mechanism",
        "store_energy_percent",
        "dominant_station",
        "dominant_store",
        "unconverged_points",
        "status",
    ]


def _boundary_columns() -> list[str]:
    from sweep.flutter.clearance import BOUNDARY_COLUMNS

    return list(BOUNDARY_COLUMNS) + ["density_kg_m3"]
