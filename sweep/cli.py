"""The ``sweep`` command: build, enumerate, run, report, export.

This is the only module that reads argv or the environment.  Every error
sweep raises on purpose (a SweepError) is printed as one line on stderr with
exit status 2, as is a file system that refuses a write (read-only, full) and a
run in which every configuration failed; a run whose audit exceeds its
tolerance exits with status 3.
"""

from __future__ import annotations

import argparse
import logging
import sys
from pathlib import Path

from sweep import __version__
from sweep.errors import DamagedTableError, SweepError

EXIT_INPUT = 2
EXIT_AUDIT = 3


def _output_file(value: str, flag: str) -> Path:
    """An output file whose folder must exist (nothing is created silently)."""
    p = Path(value)
    if p.is_dir():
        raise SweepError(f"{flag}: {value} is a folder; name the file to write")
    if not p.parent.is_dir():
        raise SweepError(f"{flag}: folder {p.parent} does not exist (create it first)")
    return p


def _build(a) -> int:
    from sweep.builder import build

    path = build(a.recipe, _output_file(a.output, "-o") if a.output else None, announce=print)
    from sweep.io.database import Database

    db = Database.open(path)
    print(f"wrote {path}: cases {', '.join(db.case_names)}; {len(db.stations)} stations; {len(db.stores)} stores")
    for case in db.case_names:
        m = db.aircraft_modes(case)
        sup, tol = db.supported_modes(case)
        audit = f"; the self-audit supports {sup} coupled modes within {tol} %" if sup is not None else ""
        print(
            f"  {case}: {m.n_modes} aircraft modes ({m.n_rigid} rigid-body) up to {m.frequency_hz[-1]:.1f} Hz with "
            f"fictitious masses{audit}"
        )
    if db.aero is not None:
        s = db.aero.spec
        boxes = f", {db.aero.mesh.n} boxes" if db.aero.mesh is not None else ""
        print(
            f"  aerodynamics: {s.method}{boxes}; Q_FM at Mach {', '.join(f'{x:g}' for x in s.mach)}, "
            f"{len(s.reduced_frequencies)} reduced frequencies, every case"
        )
    for w in db.warnings:
        print(f"  guideline warning: {w}")
    return 0


def _enumerate(a) -> int:
    import json

    from sweep.inputs.config import load_config
    from sweep.runner.configurations import write_configurations
    from sweep.runner.prepare import prepare

    cfg = load_config(a.config)
    prep = prepare(cfg, allow_large=a.allow_large, writes_results=True)
    space = prep.space
    n = space.count()
    out = cfg.out_dir / "configurations.parquet"
    print(f"{cfg.name}: {n} configurations (of {space.raw_count} raw combinations)")
    for c in prep.cases:
        print(f"  {c}: {n} configurations")
    first = next(space.iter_batches(min(n, 5) or 1))  # a few examples
    for cid, L, m in zip(space.config_ids(first), space.names(first), space.masses(first)):
        print(f"  {cid}  {m:7.1f} kg  " + ", ".join(f"{k}={v}" for k, v in L.items()))
    try:
        finished = json.loads((cfg.out_dir / "run.json").read_text()).get("config_sha256") == cfg.sha256
    except (OSError, ValueError):
        finished = False
    if finished and out.exists():
        # the finished run's table has the status column: keep it
        print(f"kept {out}: the finished run of this config wrote it, with its status column")
        return 0
    write_configurations(space, out)
    print(f"wrote {out}")
    return 0


def _run(a) -> int:
    from sweep.inputs.config import load_config
    from sweep.runner.pipeline import run

    cfg = load_config(a.config)
    s = run(
        cfg,
        jobs=a.jobs,
        fresh=a.fresh,
        audit=a.audit,
        progress=not a.quiet,
        scheduler=a.scheduler,
        allow_large=a.allow_large,
    )
    out = s.out_dir
    print(
        f"{cfg.name}: {s.configurations} configuration{'' if s.configurations == 1 else 's'} x {len(s.cases)} "
        f"case{'' if len(s.cases) == 1 else 's'} in {s.timings['total_s']:.1f} s "
        f"(solve {s.timings['solve_s']:.1f} s); {len(s.failed)} failed"
    )
    from sweep.io.results import written_tables

    envelope = cfg.flutter is not None and cfg.flutter.envelope is not None
    tables = written_tables(s.flutter is not None, envelope and s.flutter is not None)
    print(f"  tables: {', '.join(str(out / t) for t in tables)}")
    print(f"  log: {out / 'run.log'}; summary: {out / 'run.json'}")
    if s.audit_worst_percent is not None:  # each measure against its own tolerance
        tol, mtol = cfg.audit.tolerance_percent, cfg.audit.mass_tolerance_percent
        verdict = "within" if s.audit_worst_percent <= tol else "EXCEEDS"
        mass = ""
        if s.audit_worst_mass_percent is not None:
            mass = f", generalized mass {s.audit_worst_mass_percent:.2f} %"
            if mtol is not None:
                mass += f" ({'within' if s.audit_worst_mass_percent <= mtol else 'EXCEEDS'} the tolerance {mtol} %)"
        print(f"  audit: largest frequency error {s.audit_worst_percent:.4f} % ({verdict} the tolerance {tol} %){mass}")
    fa = s.flutter_audit
    if fa is not None and fa.worst_percent is not None:
        verdict = "within" if fa.passed else "EXCEEDS"
        print(
            f"  flutter audit: largest flutter-speed error against direct flutter {fa.worst_percent:.4f} % ({verdict} "
            f"the tolerance {fa.tolerance_percent} %), {len(fa.rows)} loading-case-conditions"
        )
    if s.failure is not None:
        print(f"error: {cfg.path}: {s.failure} (see {out / 'configurations.parquet'})", file=sys.stderr)
    elif not s.audit_ok:
        print(f"error: {cfg.path}: {s.audit.failure} (see {out / 'audit.parquet'})", file=sys.stderr)
    if fa is not None and not fa.passed:
        print(f"error: {cfg.path}: {fa.failure} (see {out / 'flutter_audit.parquet'})", file=sys.stderr)
    return s.exit_code


def _report(a) -> int:
    from sweep.inputs.config import load_config
    from sweep.report import write_report

    cfg = load_config(a.config)
    path = write_report(cfg)
    print(f"wrote {path}")
    return 0


def _export(a) -> int:
    from sweep.io.export import export

    if not a.config_id and a.critical is None:
        raise SweepError("export: name the loadings with --config-id ID (repeat for several) or --critical N")
    out, ex = export(
        a.config,
        a.config_id,
        a.format,
        _output_file(a.output, "-o"),
        a.case,
        grids=a.grids,
        critical=a.critical,
    )
    print(f"wrote {out}: {len(ex.groups)} group(s) (configuration, case), grids: {ex.grids}")
    for i, g in enumerate(ex.groups, start=1):
        top = f"{g.frequency_hz[-1]:.2f} Hz" if g.frequency_hz.size else "-"
        q = f", QHH at {g.qhh.shape[0]} Mach x {g.qhh.shape[1]} k" if g.qhh is not None else ""
        print(
            f"  {i:04d}  {g.config_id}  {g.case}: {g.frequency_hz.size} modes up to {top}, "
            f"{g.grid_ids.size} grids, {g.shapes.shape[0]} shape rows{q}"
        )
    return 0


#: what each command's memory scales with, to lower when it runs out (a recipe has no [run] table)
MEMORY_KNOBS = {
    "build": "the recipe's [aircraft] modes, its [aero] span_panels x chord_panels, or its Mach numbers x "
    "reduced frequencies",
    "run": "the config's [run] batch_size, modes or jobs",
    "enumerate": "the loading space (its stations, options and rules)",
    "report": "the loadings shown (a smaller config)",
    "export": "the configuration IDs (or --critical N) exported at once, or the grids (--grids spline or a list)",
}


def out_of_memory(command: str, path: str | None) -> str:
    """The one line of a command that ran out of memory: what to lower is the command's own."""
    where = f"{path}: " if path else ""
    return f"{where}out of memory during `sweep {command}`; lower {MEMORY_KNOBS.get(command, 'the problem size')}"


def damaged_table(exc: BaseException) -> bool:
    """Whether ``exc`` is pyarrow's word for a Parquet file that is not one (a table of
    reports/NAME damaged or replaced after its run): ArrowInvalid / ArrowIOError from
    ``read_table`` / ``read_parquet``, which name the file (the openers that do not,
    ``ParquetFile`` and ``read_schema``, go through :func:`sweep.io.dataset.parquet_file`,
    which raises :class:`DamagedTableError`)."""
    return type(exc).__module__.startswith("pyarrow") and "arquet" in str(exc)


def _run_again(a: argparse.Namespace) -> str:
    """The hint after a damaged table's message: the run that rewrites it."""
    return f"; run `sweep run {a.config}` again to rewrite it" if getattr(a, "config", None) else ""


def _one_line(text: str) -> str:
    """A message on one line: a name with a newline in it cannot break the promise."""
    return " ".join(text.splitlines()) if "\n" in text or "\r" in text else text


class _Parser(argparse.ArgumentParser):
    """argparse with sweep's rule for bad input: one line on stderr naming the command and
    the argument, exit status 2 (argparse's own error prints the usage first)."""

    def error(self, message: str):
        self.exit(EXIT_INPUT, f"error: {self.prog}: {_one_line(message)}\n")


def parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="sweep",
        description=(
            "Vibration modes and flutter of an aircraft under every external-store loading "
            "(Karpel's fictitious-mass coupling)."
        ),
    )
    p.add_argument("--version", action="version", version=f"sweep {__version__}")
    p.add_argument("-v", "--verbose", action="store_true", help="log progress details to stderr")
    sub = p.add_subparsers(dest="command", required=True)
    b = sub.add_parser("build", help="build databases/NAME.h5 from a recipe")
    b.add_argument("recipe", help="databases/NAME.toml")
    b.add_argument("-o", "--output", help="database file (default: NAME.h5 beside the recipe)")
    b.set_defaults(func=_build)
    e = sub.add_parser("enumerate", help="count the loadings of a sweep config and write configurations.parquet")
    e.add_argument("config", help="configs/NAME.toml")
    e.add_argument("--allow-large", action="store_true", help="take a loading space above the limit of 10^8 loadings")
    e.set_defaults(func=_enumerate)
    r = sub.add_parser("run", help="solve every loading and write the Parquet tables")
    r.add_argument("config", help="configs/NAME.toml")
    r.add_argument("--jobs", type=int, default=None, help="worker processes (default: the config's, else 2)")
    r.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        default=None,
        help=(
            "solve on the Dask cluster of this scheduler, e.g. tcp://HOST:8786, or 'local' for local workers "
            "(default: the config's [run] scheduler, else local workers; needs the cluster extra)"
        ),
    )
    r.add_argument("--fresh", action="store_true", help="discard finished parts and start over")
    r.add_argument(
        "--audit",
        type=int,
        default=None,
        metavar="K",
        help="configurations per case checked against the direct solution",
    )
    r.add_argument("--allow-large", action="store_true", help="take a loading space above the limit of 10^8 loadings")
    r.add_argument("-q", "--quiet", action="store_true", help="no progress bar")
    r.set_defaults(func=_run)
    rp = sub.add_parser("report", help="write reports/NAME/report.html")
    rp.add_argument("config", help="configs/NAME.toml")
    rp.set_defaults(func=_report)
    x = sub.add_parser(
        "export",
        help="write chosen loadings' modes, modal matrices and QHH (op4, npz, uff) for a flutter code or a modal test",
    )
    x.add_argument("config", help="configs/NAME.toml")
    x.add_argument(
        "--config-id",
        action="append",
        default=None,
        metavar="ID",
        help="a configuration ID of reports/NAME/configurations.parquet (repeat for several)",
    )
    x.add_argument(
        "--critical",
        type=int,
        default=None,
        metavar="N",
        help="the N most critical loadings of reports/NAME/clearance.parquet (with or without --config-id)",
    )
    x.add_argument("--case", metavar="CASE", default=None, help="only this case (default: every case of the config)")
    x.add_argument(
        "--grids",
        default="all",
        metavar="all|output|spline|LIST",
        help="aircraft grids of the shapes: every grid with DOFs (default), the output grids, the spline grids, "
        "or grid ids separated by commas",
    )
    x.add_argument(
        "--format", default=None, metavar="op4|npz|uff", help="file format (default: from the output file's suffix)"
    )
    x.add_argument("-o", "--output", required=True, metavar="FILE", help="the file to write (its folder must exist)")
    x.set_defaults(func=_export)
    return p


def main(argv=None) -> int:
    try:
        a = parser().parse_args(argv)
    except SystemExit as exc:  # --help, --version, or a bad argument (one line, _Parser.error)
        return exc.code if isinstance(exc.code, int) else EXIT_INPUT
    console = logging.StreamHandler(sys.stderr)
    console.setLevel(logging.INFO if a.verbose else logging.WARNING)
    console.setFormatter(logging.Formatter("%(levelname)s %(message)s"))
    root = logging.getLogger()
    root.addHandler(console)
    try:
        return _main(a)
    finally:  # a second main() in the same process (tests, scripts) must not log twice, or to a closed stream
        root.removeHandler(console)


def _main(a) -> int:
    if getattr(a, "jobs", None) is not None and a.jobs < 1:
        print(f"error: --jobs: must be at least 1, got {a.jobs}", file=sys.stderr)
        return EXIT_INPUT
    if getattr(a, "audit", None) is not None and a.audit < 0:
        print(f"error: --audit: must be 0 or more, got {a.audit}", file=sys.stderr)
        return EXIT_INPUT
    from sweep.blas import one_blas_thread

    try:
        # compute pins BLAS to one thread: parallelism comes from worker processes
        with one_blas_thread():
            return a.func(a)
    except DamagedTableError as exc:
        print(f"error: {_one_line(str(exc))}{_run_again(a)}", file=sys.stderr)
        return EXIT_INPUT
    except SweepError as exc:
        print(f"error: {_one_line(str(exc))}", file=sys.stderr)
        return EXIT_INPUT
    except OSError as exc:  # a file system fault outside sweep's own checks: still one line
        from sweep.io.atomic import storage_error

        print(f"error: {storage_error(exc.filename or '?', exc, 'cannot read or write')}", file=sys.stderr)
        return EXIT_INPUT
    except MemoryError:
        print(
            f"error: {out_of_memory(a.command, getattr(a, 'recipe', None) or getattr(a, 'config', None))}",
            file=sys.stderr,
        )
        return EXIT_INPUT
    except Exception as exc:
        if not damaged_table(exc):
            raise
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        print(f"error: a damaged Parquet table: {first}{_run_again(a)}", file=sys.stderr)
        return EXIT_INPUT
    except KeyboardInterrupt:
        print("interrupted: finished batches are kept; run the same command again to continue", file=sys.stderr)
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
