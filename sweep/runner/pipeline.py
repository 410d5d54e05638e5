"""The runner's pipeline: the stages of :mod:`sweep.runner`, in order, for one run."""

from __future__ import annotations

import logging
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path

import numpy as np

from sweep import __version__
from sweep.errors import InputError, SweepError
from sweep.inputs.config import SweepConfig
from sweep.inputs.tomlio import file_sha256
from sweep.io.atomic import remove_stale_temporaries, storage_error
from sweep.modes.audit import AuditResult
from sweep.records import FlutterSummary
from sweep.runner.audit_stage import audit_stage
from sweep.runner.backends import Backend, ProcessBackend, SerialBackend
from sweep.runner.configurations import write_configurations
from sweep.runner.integrity import PartsRejected, batch_identities
from sweep.runner.judge import Judgement, StagePeak, judge_stage
from sweep.runner.lock import check_free, describe, hold
from sweep.runner.merge import merge
from sweep.runner.prepare import Prepared, check_jobs, prepare
from sweep.runner.products import products_for
from sweep.runner.solve import solve
from sweep.runner.summary import (
    RunSummary,
    audit_verdict,
    flutter_audit_verdict,
    run_record,
    table_checksums,
    write_run_json,
)
from sweep.runner.tasks import PartsFolder, SolveSettings, manifest, tasks

__all__ = ["run", "prepare", "Prepared", "RunSummary", "write_configurations", "choose_backend"]

log = logging.getLogger("sweep.run")

#: solve-and-merge rounds: a part rejected at merge is solved again, at most this many times in all
MERGE_ATTEMPTS = 3


def choose_backend(cfg: SweepConfig, jobs: int, scheduler: str | None):
    """The backend of a run: the Dask cluster of ``scheduler`` (else the config's
    ``[run] scheduler``; "local" means local workers), else ``jobs`` local processes."""
    address = cfg.scheduler if scheduler is None else scheduler
    if address is not None and address.strip() != "local":
        where = {"key": "--scheduler"} if scheduler is not None else {"file": str(cfg.path), "key": "run.scheduler"}
        try:
            from sweep.runner.cluster import connect
        except ImportError:
            raise InputError(
                f"running on the Dask scheduler {address.strip()} needs dask.distributed: install sweep's "
                f"`cluster` extra (pip install 'sweep[cluster]')",
                **where,
            ) from None
        return connect(address, where, jobs)
    return SerialBackend() if jobs <= 1 else ProcessBackend(jobs)


class _RunLogHandler(logging.FileHandler):
    """run.log: a record that cannot be written (a full disk) is dropped quietly; the
    write of the tables that follows reports the fault, in one line."""

    def handleError(self, record: logging.LogRecord) -> None:
        pass


def _is_local(cfg: SweepConfig, scheduler: str | None) -> bool:
    address = cfg.scheduler if scheduler is None else scheduler
    return address is None or address.strip() == "local"


@contextmanager
def _run_log(out: Path) -> Iterator[None]:
    """The run's log, reports/NAME/run.log, appended to for the duration of the run."""
    logger = logging.getLogger("sweep")
    handler = _RunLogHandler(out / "run.log")
    handler.setFormatter(logging.Formatter("%(asctime)s %(levelname)s %(message)s"))
    logger.addHandler(handler)
    logger.setLevel(logging.INFO)
    try:
        yield
    finally:
        logger.removeHandler(handler)
        handler.close()


def _audit_loadings(prep: Prepared, enum, sample_size: int) -> list[tuple[str, dict[str, str]]]:
    """The clean aircraft, the heaviest loading and the seeded sample, as loaded stations."""
    out: list[tuple[str, dict[str, str]]] = [("clean", {})]
    if enum.heaviest is not None:
        out.append(("heaviest", prep.loading(enum.heaviest)))
    for j in sorted(enum.sample)[:sample_size]:
        out.append(("sample", prep.loading(enum.sample[j])))
    return out


def _all_failed(status: dict[str, str], count: int) -> str | None:
    """The run's failure when every configuration failed: how many, and the first
    failure's reason (its case and the coupling's words)."""
    if not count or len(status) < count:
        return None
    cid = min(status)
    return f"every one of the {count} configurations failed, so nothing was audited; the first, {cid}, {status[cid]}"


def _vg_curves(prep: Prepared, enum, sample_size: int, judgement: Judgement) -> None:
    """vg.parquet: the V-g-f curves of the audited loadings and of each case's most
    critical loading (the judge stage's)."""
    from sweep.io.results import vg_table, write_table
    from sweep.runner.vg import vg_rows

    cfg, spec = prep.cfg, prep.cfg.flutter
    if spec is None or judgement.flutter is None:
        raise ValueError("_vg_curves needs a config with [flutter], judged")
    fl = judgement.flutter
    critical = {case: [c.loading for c in fl.least_cleared(case)] for case in prep.cases}
    rows = vg_rows(
        prep.db, prep.cases, _audit_loadings(prep, enum, sample_size), critical, spec, cfg.modes, cfg.min_label_mac
    )
    write_table(vg_table(rows), cfg.out_dir / "vg.parquet")


def _announce_flutter(fl: FlutterSummary, spec, announce) -> None:
    """The lowest flutter speed and the loadings not cleared, in one line."""
    low = fl.lowest
    text = (
        f"lowest flutter speed {low.flutter_speed_m_s:.1f} m/s at {low.flutter_frequency_hz:.2f} Hz ({low.case} "
        f"{low.config_id}, {low.condition}, {low.label or 'unlabelled'})"
        if low
        else "no flutter in the speed range"
    )
    cleared = ""
    if any(c.clearance_speed_m_s is not None for c in spec.conditions) or (
        spec.envelope is not None and spec.envelope.judges
    ):
        cleared = f"; {fl.loadings_not_cleared} of {fl.loadings} loadings not cleared at every case and condition"
    announce(
        f"flutter: {fl.rows} loading-case-conditions ({fl.loading_cases} loading-cases x "
        f"{len(spec.conditions)} condition(s)), {fl.with_crossing} with a crossing; {text}{cleared}"
    )
    log.info("flutter: %s", fl)


def run(
    cfg: SweepConfig,
    *,
    jobs: int | None = None,
    fresh: bool = False,
    audit: int | None = None,
    progress: bool = True,
    announce: Callable[[str], object] = print,
    scheduler: str | None = None,
    allow_large: bool = False,
) -> RunSummary:
    """Run a sweep config end to end (see the module docstring).

    ``jobs`` local worker processes (default: the config's); ``scheduler``: the address
    of a Dask scheduler (tcp://HOST:8786) whose workers solve the batches instead; the
    tables are the same (docs/cluster.md).  ``audit``: sample size per case (default:
    the config's).  ``allow_large``: take a loading space above
    :data:`~sweep.runner.prepare.MAX_LOADINGS`.  A file system that refuses a write is
    one StorageError naming the path and the cause."""
    t0 = time.perf_counter()
    check_free(cfg.out_dir, cfg.path, fresh=fresh)  # a folder another run holds: refused before the start-up
    n_jobs = cfg.jobs if jobs is None else int(jobs)
    early = None
    if _is_local(cfg, scheduler) and n_jobs > 1:
        # local workers start while the database is checked and the space enumerated
        check_jobs(cfg, n_jobs, jobs is not None)
        early = ProcessBackend(n_jobs)
        early.spawn(preload=_database_file(cfg))
    prep = prepare(
        cfg,
        announce,
        jobs=n_jobs if _is_local(cfg, scheduler) else None,  # 1. prepare
        jobs_from_cli=jobs is not None,
        allow_large=allow_large,
        writes_results=True,
    )
    backend: Backend = early if early is not None else choose_backend(cfg, n_jobs, scheduler)
    out = cfg.out_dir
    try:
        out.mkdir(parents=True, exist_ok=True)
        with hold(out, cfg.path, cfg.sha256, fresh=fresh) as held, _run_log(out):
            for stale in remove_stale_temporaries(out):  # a killed run's, or a full disk's: held, so none is live
                log.info("removed %s, a temporary file an earlier run left", stale.name)
            if held.stale is not None:
                log.warning(
                    "%s: taken over from the sweep run %s, which ended without releasing it (killed); its "
                    "finished parts are verified and kept",
                    held.path.name,
                    describe(held.stale),
                )
            return _run(
                prep,
                backend,
                jobs=n_jobs,
                fresh=fresh,
                sample_size=cfg.audit.sample if audit is None else int(audit),
                progress=progress,
                announce=announce,
                t0=t0,
            )
    except SweepError:
        raise
    except OSError as exc:  # a write outside the atomic layer (run.log, a streamed table) refused
        raise storage_error(exc.filename or out, exc, "cannot write the results") from None
    finally:
        backend.close()


def _database_file(cfg: SweepConfig) -> str | None:
    """The database file a config's run will use, when it exists already (the workers
    open it while the main process checks it); None when unknown."""
    from sweep.inputs.recipe import load_recipe

    try:
        path = load_recipe(cfg.database).database_path
    except (SweepError, OSError):  # a bad recipe: prepare() says so
        return None
    return str(path) if Path(path).is_file() else None


def _run(
    prep: Prepared, backend: Backend, *, jobs: int, fresh: bool, sample_size: int, progress: bool, announce, t0: float
) -> RunSummary:
    cfg, db, space = prep.cfg, prep.db, prep.space
    out = cfg.out_dir
    log.info("sweep %s: config %s (sha256 %s), database %s", __version__, cfg.path, cfg.sha256[:12], db.path)
    settings = SolveSettings(
        database=str(db.path),
        database_sha256=file_sha256(db.path),
        modes=cfg.modes,
        max_frequency_hz=cfg.max_frequency_hz,
        min_label_mac=cfg.min_label_mac,
        flutter=cfg.flutter,
    )
    count = space.count()
    backend.start(db, settings.database_sha256, settings, prep.cases)
    announce(
        f"{cfg.name}: {count} configuration{'' if count == 1 else 's'} x {len(prep.cases)} "
        f"case{'' if len(prep.cases) == 1 else 's'} ({', '.join(prep.cases)}), "
        f"{cfg.modes} modes each, {backend.describe()}"
    )
    log.info("%d configurations (raw %d) x cases %s", count, space.raw_count, list(prep.cases))

    t_solve = time.perf_counter()  # 2. enumerate
    products = products_for(settings)
    parts = PartsFolder(
        out / "parts",
        prep.cases,
        count,
        cfg.batch_size,
        tuple(p.name for p in products),
        expected=batch_identities(space, cfg.batch_size),
    )
    parts.open(manifest(prep, settings), fresh)
    finished = parts.finished()
    if finished:
        announce(f"resuming: {len(finished)} finished batch(es) kept from an earlier run")
        log.info("resuming: %d finished parts kept", len(finished))
    if parts.rejected:
        announce(
            f"resuming: {len(parts.rejected)} batch(es) rejected and solved again ({parts.rejected[0]}); "
            f"see {out / 'run.log'}"
        )
    done = sum(parts.batch_size_of(b) for _, b in finished)
    if cfg.flutter is not None:  # the Newton kernels compiled here once, not by each worker
        from sweep.flutter.batch import compile_kernels

        compile_kernels()
    solved_now, peak, busy, cpu = 0, 0.0, 0.0, 0.0
    rejected: PartsRejected | None = None
    for attempt in range(1, MERGE_ATTEMPTS + 1):
        solved = solve(
            lambda: tasks(prep, parts, settings),
            backend,
            total=count * len(prep.cases),  # 3. solve
            done=done,
            progress=progress,
        )
        solved_now, peak = solved_now + solved.configurations, max(peak, solved.peak_worker_rss_mb)
        busy += solved.worker_busy_s
        cpu += solved.worker_cpu_s
        t_merge = time.perf_counter()
        try:
            merged = merge(  # 4. merge
                parts,
                out,
                products,
                settings,
                prep.station_mirror() if prep.mirror else None,
                partitioned=count * len(prep.cases) > cfg.partition_above,
            )
            break
        except PartsRejected as exc:
            rejected = exc
            for r in exc.rejected:
                parts.say(r)
                parts.discard(r.case, r.batch)
            if attempt < MERGE_ATTEMPTS:
                announce(f"merge: {len(exc.rejected)} part(s) rejected ({exc.rejected[0]}); solving them again")
            done = count * len(prep.cases) - sum(parts.batch_size_of(r.batch) for r in exc.rejected)
    else:
        raise SweepError(
            f"{out}: the merged tables would not hold every configuration exactly once after "
            f"{MERGE_ATTEMPTS} attempts ({rejected}); the previous tables are kept"
        )
    t_enum = time.perf_counter()
    rng = np.random.default_rng(cfg.audit.seed)
    sample = rng.choice(count, size=min(sample_size, count), replace=False) if count else np.zeros(0, dtype=np.int64)
    enum = write_configurations(
        space, out / "configurations.parquet", sample=sample, status=merged.status, mirrors=prep.mirror
    )
    t_audit = time.perf_counter()
    failure = _all_failed(merged.status, count)
    flutter_audit, t_fa = None, 0.0
    if failure is not None:  # nothing to audit: a passing audit of nothing would mislead
        from sweep.io.results import audit_table, write_table

        log.info("%s", failure)  # in run.log; the command line prints it as its error
        result = AuditResult(notes=["not audited: every configuration failed"], passed=False, failure=failure)
        write_table(audit_table([]), out / "audit.parquet")  # no stale table of an earlier run
    else:
        result = audit_stage(
            db,
            prep.cases,
            _audit_loadings(prep, enum, sample_size),
            cfg.modes,
            cfg.audit,  # 5. audit
            settings.database_sha256,
            out,
            progress,
            reuse=not fresh,
        )
        if cfg.flutter is not None:
            from sweep.runner.flutter_audit_stage import flutter_audit_stage

            t_fa = time.perf_counter()
            flutter_audit = flutter_audit_stage(
                db,
                prep.cases,
                _audit_loadings(prep, enum, sample_size),
                cfg.modes,
                cfg.min_label_mac,
                cfg.flutter,
                cfg.audit.flutter_tolerance_percent,
                settings.database_sha256,
                out,
                progress,
                reuse=not fresh,
                calls=backend.calls,
            )
            t_fa = time.perf_counter() - t_fa
    t_judge = time.perf_counter()
    judged_flutter = cfg.flutter if failure is None else None  # every configuration failed: no clearance
    judge_peak = StagePeak()  # the judge's own peak memory (run.json peak_rss_mb.judge)
    judgement = judge_stage(  # 6. judge
        out, cfg.checks, prep.cases, count, judged_flutter, list(space.stations)
    )
    judge_peak.stop()
    t_vg = time.perf_counter()
    if judgement.flutter is not None and cfg.flutter is not None:
        _announce_flutter(judgement.flutter, cfg.flutter, announce)
        _vg_curves(prep, enum, sample_size, judgement)
    t_end = time.perf_counter()
    timings = {
        "total_s": t_end - t0,
        "solve_s": t_merge - t_solve,
        "merge_s": t_enum - t_merge,
        "enumerate_s": t_audit - t_enum,
        "audit_s": t_judge - t_audit,
        "flutter_audit_s": t_fa,
        "judge_s": t_vg - t_judge,
        "vg_s": t_end - t_vg,
        "worker_busy_s": busy,  # the workers' own task timings, summed (of jobs x solve_s core-seconds)
        "worker_cpu_s": cpu,  # their CPU time (the tasks' threads), summed
    }
    from sweep.io.results import written_tables

    envelope = cfg.flutter is not None and cfg.flutter.envelope is not None
    written = written_tables(judged_flutter is not None, envelope)
    if cfg.flutter is not None and judged_flutter is None:  # merged, but neither audited nor judged
        written.insert(written.index("audit.parquet") + 1, "flutter.parquet")
    record = run_record(  # 7. summarise
        prep=prep,
        settings=settings,
        rows=merged.rows["frequencies"],
        jobs=jobs,
        backend=backend,
        failed=len(merged.status),
        failure=failure,
        solved_now=solved_now,
        resumed=len(finished),
        mirror_copies=enum.mirror_copies,
        timings=timings,
        audit=audit_verdict(result, cfg.audit.tolerance_percent, cfg.audit.mass_tolerance_percent),
        flutter_audit=flutter_audit_verdict(flutter_audit),
        judgement=judgement,
        peak_rss_mb={"main": judge_peak.process_peak_mb(), "worker": peak, "judge": judge_peak.mb},
        tables=table_checksums(out, written),
    )
    write_run_json(out / "run.json", record)
    summary = RunSummary(record=record, out_dir=out, failed=merged.status, audit=result, flutter_audit=flutter_audit)
    log.info(
        "done: %d rows, %d failed, audit worst %.4f %% (tolerance %.4f %%)",
        merged.rows["frequencies"],
        len(merged.status),
        result.worst_frequency_percent or 0.0,
        cfg.audit.tolerance_percent,
    )
    return summary
