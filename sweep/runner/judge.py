"""Stage 6, judge: the run's tables against the config's limits.

After the merge and the audits, from the tables the run wrote (never the database):

- the ``[[checks]]`` (:mod:`sweep.modes.placement`), each judged on the labelled rows of
  frequencies.parquet of every case it applies to: their violations, and per (check,
  case) a :class:`~sweep.records.CheckVerdict` for run.json;
- with ``[flutter]``: clearance.parquet, one row per loading
  (:func:`sweep.flutter.clearance.clearance` of flutter.parquet and, with an
  ``[envelope]``, of boundary.parquet, :func:`sweep.flutter.clearance.boundary`), each case's most
  critical loading (the curves of vg.parquet and the report's figures are of it), the
  flutter violations (:func:`sweep.flutter.clearance.flutter_violations`: one per
  (loading, case, condition) not cleared), and flutter.parquet in figures
  (:class:`~sweep.records.FlutterSummary`);
- violations.parquet: the checks' violations, then the flutter ones.

The clearance logic stays in :mod:`sweep.flutter.clearance` as pure, column-wise functions
of tables; this stage reads, calls and writes.  ``sweep report`` only presents what it wrote.

**Memory.**  Every verdict is a function of one loading's rows, and a loading's rows never
span two (batch, kind) groups of a partitioned table (:mod:`sweep.io.dataset`: a batch holds
whole loadings, in every case; a mirror file the mirror images of one batch's loadings).  So
the stage reads a table part by part, with only the columns it uses:

- a single-file table (a run of at most ``[run] partition_above`` configuration-cases) in one
  piece, as before: frequencies.parquet one case at a time, flutter.parquet whole.  Its
  outputs are written in one piece, sorted as documented (docs/results.md);
- a partitioned folder one group at a time: the checks one (case, batch) file at a time, the
  flutter verdicts one batch (all its cases) at a time.  Their rows are appended to
  clearance.parquet, boundary.parquet and violations.parquet as each group is judged
  (:class:`sweep.io.results.StreamWriter`: the files appear under their names only when
  complete), each group's rows sorted as the single-file tables are, the groups in batch order.

What the stage holds beyond a group's rows and its outputs is O(cases x checks) counts and,
per case, its :data:`LEAST_CLEARED` least-cleared loadings: the peak is one group's tables
(in pandas, about 2 kB per flutter row read and 0.3 kB per labelled frequency row) plus the
fixed imports, whatever the number of loadings.
"""

from __future__ import annotations

import json
import resource
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import pandas as pd

from sweep.io.results import read_labelled
from sweep.loadings.space import EMPTY
from sweep.modes.placement import VIOLATION_COLUMNS, Check
from sweep.records import CheckVerdict, CriticalLoading, FlightConditionRecord, FlutterSummary, LowestFlutter

__all__ = [
    "LEAST_CLEARED",
    "FLUTTER_COLUMNS",
    "Judgement",
    "judge_stage",
    "evaluate_checks",
    "flutter_summary",
    "critical_loadings",
    "read_labelled",
    "table_groups",
    "StagePeak",
]

#: loadings per case whose curves vg.parquet keeps besides the audited ones: the most
#: critical (reason "critical") and the next ones in clearance order ("least cleared"),
#: so that the report can show the V-g of the loadings at the top of its table; bounded
#: so that vg.parquet stays small whatever the size of the sweep
LEAST_CLEARED = 10

#: the columns of flutter.parquet the judge reads (not the mechanism lists, the store
#: energy or the speed of the least damping, which it does not use)
FLUTTER_COLUMNS = (
    "config_id",
    "case",
    "condition",
    "mach",
    "altitude_m",
    "matched",
    "flutter_speed_m_s",
    "flutter_eas_m_s",
    "flutter_frequency_hz",
    "mode",
    "label",
    "crossing",
    "cleared",
    "margin_percent",
    "min_damping",
    "min_damping_mode",
    "min_damping_label",
    "critical_damping",
    "critical_damping_mode",
    "mechanism",
    "status",
)

#: rows a streamed output table gathers before it writes them as one row group
ROW_GROUP = 65_536

#: clearance.parquet's order (most critical first), the one the least-cleared lists keep
_ORDER = ["margin_percent", "flutter_speed_m_s", "config_id"]


@dataclass(frozen=True)
class Judgement:
    """What the judge stage found: a verdict per (check, case), the violation rows
    written to violations.parquet, and flutter in figures (None without [flutter])."""

    checks: tuple[CheckVerdict, ...]
    violations: int
    flutter: FlutterSummary | None


class StagePeak:
    """The peak resident memory of a stage of this process, MB: the kernel's high-water
    mark (VmHWM) reset when the stage starts (``/proc/self/clear_refs``, Linux) and read
    when it ends.  ``before``: the process's peak until then, kept so that the process's
    own peak (``ru_maxrss``, which the reset lowers too) can still be given.  Where the
    reset is not possible (not Linux) ``mb`` is the process's peak (an upper bound)."""

    def __init__(self) -> None:
        self.before = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        try:
            Path("/proc/self/clear_refs").write_text("5")
        except OSError:
            pass
        self.mb = 0.0

    def stop(self) -> float:
        self.mb = _vm_hwm_mb() or resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
        return self.mb

    def process_peak_mb(self) -> float:
        """The process's peak over its life (before the stage and within it)."""
        return max(self.before, self.mb, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0)


def _vm_hwm_mb() -> float | None:
    try:
        for line in Path("/proc/self/status").read_text().splitlines():
            if line.startswith("VmHWM:"):
                return float(line.split()[1]) / 1024.0  # kB
    except OSError:
        return None
    return None


# ---------------------------------------------------------------------------------------
# reading a table part by part


@dataclass(frozen=True)
class Group:
    """The files of one (batch, kind) of a partitioned table, by case; or, for a single
    file, the file itself (``files`` None)."""

    key: tuple[int, str] | None
    path: Path
    files: dict[str, Path] | None = None
    names: frozenset[str] = frozenset()  # the table's columns

    def read(self, columns: Sequence[str], case: str | None = None, **kw) -> pd.DataFrame:
        """The group's rows (of ``case`` only, when given) in ``columns`` (those the
        table has)."""
        cols = [c for c in columns if c in self.names]
        if self.files is None:
            filters = None if case is None else [("case", "==", case)]
            return pd.read_parquet(self.path, columns=cols, filters=filters, **kw)
        paths = [p for c, p in self.files.items() if case is None or c == case]
        if not paths:
            return pd.read_parquet(self.path / next(iter(self.files.values())), columns=cols, **kw).iloc[:0]
        frames = [pd.read_parquet(p, columns=cols, **kw) for p in paths]
        if len(frames) == 1:
            return frames[0]
        return pd.concat(frames, ignore_index=True)


def table_groups(path: Path) -> list[Group]:
    """A table's groups, in order: one for a single file; for a partitioned folder one per
    (batch, kind), parts before mirror files, each with its files by case (the manifest's
    order; :mod:`sweep.io.dataset`, which the merge verified when it wrote the folder)."""
    from sweep.io.dataset import MANIFEST, is_dataset, read_schema

    if not path.exists():
        return [Group(None, path)]
    names = frozenset(read_schema(path).names)
    if not is_dataset(path):
        return [Group(None, path, None, names)]
    body = json.loads((path / MANIFEST).read_bytes())
    by: dict[tuple[int, str], dict[str, Path]] = {}
    for e in body["files"]:
        by.setdefault((int(e["batch"]), str(e["kind"])), {})[str(e["case"])] = path / e["file"]
    keys = sorted(by, key=lambda k: (k[0], k[1] != "part", k[1]))
    return [Group(k, path, by[k], names) for k in keys]


class _Out:
    """One output table of the stage, built from DataFrames by ``build`` (its
    :mod:`sweep.io.results` table function): held and written in one piece for a single-file
    run (:func:`sweep.io.results.write_table`, the tables of an unpartitioned run as before),
    appended group by group to a :class:`~sweep.io.results.StreamWriter` for a partitioned one."""

    def __init__(self, path: Path, schema, build, empty: pd.DataFrame, streaming: bool):
        from sweep.io.results import StreamWriter

        self.path, self.schema, self.build, self.empty = path, schema, build, empty
        self.writer = StreamWriter(path, schema) if streaming else None
        self.held: list[pd.DataFrame] = []
        self.pending: list = []
        self.pending_rows = 0
        self.rows = 0

    def add(self, df: pd.DataFrame) -> None:
        if not len(df):
            return
        self.rows += len(df)
        if self.writer is None:
            self.held.append(df)
            return
        self.pending.append(self.build(df))
        self.pending_rows += len(df)
        if self.pending_rows >= ROW_GROUP:
            self._flush()

    def _flush(self) -> None:
        """The pending groups' rows as one row group: the writer keeps every row group's
        metadata until it closes, so few large ones keep that small at 10^7 loadings."""
        import pyarrow as pa

        if self.pending and self.writer is not None:
            t = (
                pa.concat_tables(self.pending, promote_options="permissive")
                if len(self.pending) > 1
                else self.pending[0]
            )
            self.writer.write(t)
        self.pending, self.pending_rows = [], 0

    def close(self) -> None:
        from sweep.io.results import write_table

        if self.writer is not None:
            self._flush()
            self.writer.close()
            return
        df = (
            self.held[0]
            if len(self.held) == 1
            else (pd.concat(self.held, ignore_index=True) if self.held else self.empty)
        )
        write_table(self.build(df), self.path)

    def abort(self) -> None:
        if self.writer is not None:
            self.writer.abort()


# ---------------------------------------------------------------------------------------
# the checks


def evaluate_checks(
    checks: Sequence[Check], case: str, long: pd.DataFrame, configurations: int
) -> tuple[pd.DataFrame, list[CheckVerdict]]:
    """Judge the checks that apply to ``case`` on its labelled rows ``long`` of a run of
    ``configurations`` loadings.  Returns the violations (VIOLATION_COLUMNS, each
    check's worst first) and a verdict per check (:meth:`sweep.modes.placement.Check.evaluate`)."""
    tally = _CheckTally(checks, case)
    v = tally.add(long)
    return v, tally.verdicts(configurations)


@dataclass
class _CheckTally:
    """The checks of one case judged part by part: each part's violations returned, the
    counts summed (loadings are whole in a part, so the counts of loadings add up)."""

    checks: Sequence[Check]
    case: str
    solved: int = 0
    counts: dict[str, dict] = field(default_factory=dict)

    def add(self, long: pd.DataFrame) -> pd.DataFrame:
        from sweep.modes.placement import keyed

        rows = []
        self.solved += int(long["config_id"].nunique())
        key = keyed(long)
        for c in self.checks:
            if not c.applies(self.case):
                continue
            v, st = c.evaluate(self.case, long, key)
            rows.append(v)
            n = self.counts.setdefault(c.name, {"judged": 0, "violations": 0, "loadings": 0, "worst": None})
            n["judged"] += int(st["judged"])
            n["violations"] += int(st["violations"])
            n["loadings"] += int(st["loadings"])
            if st["worst"] is not None and (n["worst"] is None or st["worst"] < n["worst"]):
                n["worst"] = st["worst"]
        return pd.concat(rows, ignore_index=True) if rows else pd.DataFrame(columns=VIOLATION_COLUMNS)

    def verdicts(self, configurations: int) -> list[CheckVerdict]:
        out = []
        for c in self.checks:
            if not c.applies(self.case):
                continue
            n = self.counts.get(c.name, {"judged": 0, "violations": 0, "loadings": 0, "worst": None})
            out.append(
                CheckVerdict(
                    check=c.name,
                    type=c.type,
                    case=self.case,
                    criterion=c.criterion(),
                    unit=c.unit,
                    judged=n["judged"],
                    not_judged=int(self.solved - n["judged"]),
                    failed=int(configurations - self.solved),
                    violations=n["violations"],
                    loadings=n["loadings"],
                    worst_margin=n["worst"],
                )
            )
        return out


# ---------------------------------------------------------------------------------------
# flutter


def critical_loadings(
    f: pd.DataFrame,
    conf: pd.DataFrame,
    stations: Sequence[str],
    n: int = LEAST_CLEARED,
    bnd: pd.DataFrame | None = None,
    envelope=None,
) -> tuple[CriticalLoading, ...]:
    """Per case of flutter.parquet's rows ``f``, its ``n`` least-cleared loadings: the
    first rows of the clearance order over that case's rows with a crossing (smallest
    margin, else lowest flutter speed, over every condition and, with the boundary
    ``bnd`` against ``envelope``, every envelope altitude), with their loaded stations
    from configurations.parquet ``conf`` (indexed by config_id).  A case without a
    crossing has none."""
    least = _least_cleared(f, bnd, envelope, n)
    return _criticals(least, conf, stations, n)


def _least_cleared(f: pd.DataFrame, bnd: pd.DataFrame | None, envelope, n: int) -> dict[str, pd.DataFrame]:
    """Per case of ``f``: the ``n`` first loadings of the clearance order over that case's
    rows with a crossing (:func:`sweep.flutter.clearance.least_cleared`)."""
    from sweep.flutter.clearance import least_cleared

    return least_cleared(f, bnd, n)


def _keep_least(have: dict[str, pd.DataFrame], more: dict[str, pd.DataFrame], n: int) -> dict[str, pd.DataFrame]:
    """The ``n`` least cleared per case of two groups' lists (their loadings are distinct, so
    the first ``n`` of the merged clearance order are those of all the loadings seen)."""
    out = dict(have)
    for case, m in more.items():
        if case in out and len(out[case]):
            both = pd.concat([out[case], m], ignore_index=True)
            out[case] = both.sort_values(_ORDER, na_position="last", kind="stable").head(n).reset_index(drop=True)
        else:
            out[case] = m
    return out


def _criticals(
    least: dict[str, pd.DataFrame], conf: pd.DataFrame, stations: Sequence[str], n: int
) -> tuple[CriticalLoading, ...]:
    out = []
    for case in sorted(least):
        for rank, (_, c) in enumerate(least[case].head(n).iterrows(), start=1):
            out.append(_critical(case, rank, c, conf.loc[str(c["config_id"])], stations))
    return tuple(out)


def _critical(case: str, rank: int, c: pd.Series, row: pd.Series, stations: Sequence[str]) -> CriticalLoading:
    return CriticalLoading(
        case=case,
        rank=rank,
        config_id=str(c["config_id"]),
        condition=str(c["critical_condition"]),
        mode=None if pd.isna(c["critical_mode"]) else int(c["critical_mode"]),
        flutter_speed_m_s=float(c["flutter_speed_m_s"]),
        flutter_frequency_hz=float(c["flutter_frequency_hz"]),
        margin_percent=None if pd.isna(c["margin_percent"]) else float(c["margin_percent"]),
        loading={s: str(row[s]) for s in stations if str(row[s]) != EMPTY},
    )


@dataclass
class _FlutterTally:
    """flutter.parquet and clearance.parquet in counts, summed group by group."""

    rows: int = 0
    loading_cases: int = 0
    failed: int = 0
    with_crossing: int = 0
    not_cleared: int = 0
    lowest: LowestFlutter | None = None
    loadings: int = 0
    loadings_cleared: int = 0
    loadings_not_cleared: int = 0

    def add(self, f: pd.DataFrame, clear: pd.DataFrame) -> None:
        found = f.dropna(subset=["flutter_speed_m_s"])
        if not found.empty:
            r = found.loc[found["flutter_speed_m_s"].idxmin()]
            if self.lowest is None or float(r["flutter_speed_m_s"]) < self.lowest.flutter_speed_m_s:
                self.lowest = LowestFlutter(
                    config_id=str(r["config_id"]),
                    case=str(r["case"]),
                    condition=str(r["condition"]),
                    flutter_speed_m_s=float(r["flutter_speed_m_s"]),
                    flutter_frequency_hz=float(r["flutter_frequency_hz"]),
                    label=None if pd.isna(r["label"]) else str(r["label"]),
                )
        self.rows += len(f)
        self.loading_cases += int(f.groupby(["config_id", f["case"].astype(str)], observed=True).ngroups)
        self.failed += int((f["status"] != "ok").sum())
        self.with_crossing += len(found)
        self.not_cleared += int(f["cleared"].eq(False).sum())
        self.loadings += len(clear)
        self.loadings_cleared += int(clear["cleared"].eq(True).sum())
        self.loadings_not_cleared += int(clear["cleared"].eq(False).sum())

    def summary(self, spec, critical: tuple[CriticalLoading, ...]) -> FlutterSummary:
        return FlutterSummary(
            rows=self.rows,
            loading_cases=self.loading_cases,
            failed=self.failed,
            with_crossing=self.with_crossing,
            not_cleared=self.not_cleared,
            lowest=self.lowest,
            loadings=self.loadings,
            loadings_cleared=self.loadings_cleared,
            loadings_not_cleared=self.loadings_not_cleared,
            critical=critical,
            fraction=float(spec.fraction),
            conditions=tuple(
                FlightConditionRecord(
                    name=c.name,
                    mach=None if c.mach is None else float(c.mach),
                    density_kg_m3=float(c.density_kg_m3),
                    altitude_m=c.altitude_m,
                    clearance_speed_m_s=c.clearance_speed_m_s,
                )
                for c in spec.conditions
            ),
            speed_min_m_s=float(spec.speed_min_m_s),
            speed_max_m_s=float(spec.speed_max_m_s),
            modes=int(spec.modes),
        )


def flutter_summary(
    f: pd.DataFrame, spec, clear: pd.DataFrame, critical: tuple[CriticalLoading, ...]
) -> FlutterSummary:
    """flutter.parquet's rows ``f`` and their clearance ``clear`` in figures (run.json):
    rows solved and failed, with a crossing, not cleared, the lowest flutter speed; the
    loadings cleared at every case and condition and those not; the settings solved."""
    t = _FlutterTally()
    t.add(f, clear)
    return t.summary(spec, critical)


def _flutter_groups(groups: list[Group]) -> Iterator[pd.DataFrame]:
    for g in groups:
        yield g.read(FLUTTER_COLUMNS)


def _judge_flutter(out: Path, spec, stations: Sequence[str], violations: _Out) -> FlutterSummary:
    """clearance.parquet (and with an ``[envelope]`` boundary.parquet,
    :func:`sweep.flutter.clearance.boundary`) written group by group, the flutter
    violations added to ``violations``; the summary returned."""
    from sweep.flutter.clearance import BOUNDARY_COLUMNS, CLEARANCE_COLUMNS, boundary, clearance, flutter_violations
    from sweep.io.results import BOUNDARY, CLEARANCE, boundary_table, clearance_table

    groups = table_groups(out / "flutter.parquet")
    streaming = groups[0].files is not None
    env = spec.envelope
    outs = [_Out(out / "clearance.parquet", CLEARANCE.schema(), clearance_table, _empty(CLEARANCE_COLUMNS), streaming)]
    bout = None
    if env is not None:
        bout = _Out(out / "boundary.parquet", BOUNDARY.schema(), boundary_table, _empty(BOUNDARY_COLUMNS), streaming)
    if bout is not None:
        outs.append(bout)
    tally = _FlutterTally()
    least: dict[str, pd.DataFrame] = {}
    try:
        for f in _flutter_groups(groups):
            bnd = boundary(f, env) if env is not None else None
            if bout is not None:
                bout.add(bnd)
            clear = clearance(f, bnd, env)
            outs[0].add(clear)
            tally.add(f, clear)
            least = _keep_least(least, _least_cleared(f, bnd, env, LEAST_CLEARED), LEAST_CLEARED)
            violations.add(flutter_violations(f, bnd=bnd))
        for o in outs:
            o.close()
    except BaseException:
        for o in outs:
            o.abort()
        raise
    from sweep.io.dataset import read_matching

    ids = {str(c) for m in least.values() for c in m["config_id"]}
    conf = read_matching(out / "configurations.parquet", "config_id", ids, ["config_id", *stations])
    conf = conf.set_index("config_id")
    return tally.summary(spec, _criticals(least, conf, stations, LEAST_CLEARED))


def judge_stage(
    out: Path, checks: Sequence[Check], cases: Sequence[str], configurations: int, spec, stations: Sequence[str]
) -> Judgement:
    """Judge the finished tables in ``out`` (see the module docstring): violations.parquet
    and, with a ``[flutter]`` ``spec``, clearance.parquet written (atomic)."""
    from sweep.io.results import VIOLATIONS, violations_table

    freq = table_groups(out / "frequencies.parquet")
    streaming = freq[0].files is not None
    if spec is not None and (out / "flutter.parquet").exists():
        streaming = streaming or table_groups(out / "flutter.parquet")[0].files is not None
    violations = _Out(
        out / "violations.parquet",
        VIOLATIONS.schema(),
        violations_table,
        pd.DataFrame(columns=VIOLATION_COLUMNS),
        streaming,
    )
    verdicts: list[CheckVerdict] = []
    flutter = None
    try:
        for case in cases:
            tally = _CheckTally(checks, case)
            if any(c.applies(case) for c in checks):
                for g in freq:
                    if g.files is not None and case not in g.files:
                        continue
                    violations.add(tally.add(_labelled(g, case)))
            verdicts += tally.verdicts(configurations)
        if spec is not None:
            flutter = _judge_flutter(out, spec, stations, violations)
        violations.close()
    except BaseException:
        violations.abort()
        raise
    return Judgement(checks=tuple(verdicts), violations=violations.rows, flutter=flutter)


def _empty(columns: Sequence[str]) -> pd.DataFrame:
    return pd.DataFrame({c: pd.Series(dtype=object) for c in columns})


def _labelled(g: Group, case: str) -> pd.DataFrame:
    """The identified rows of ``case`` in group ``g`` of frequencies.parquet
    (:func:`sweep.io.results.read_labelled`'s columns)."""
    if g.files is None:
        return read_labelled(g.path, case)
    f = g.read(
        ["config_id", "mode", "label", "label_kind", "label_station", "label_store", "frequency_hz", "label_mac"],
        case,
    )
    return f[f["label"].notna()].reset_index(drop=True)
