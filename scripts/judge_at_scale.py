"""The judge stage (and ``sweep report``) on a synthetic partitioned run of about N loadings.

A real sweep of 10^6 loadings with flutter takes hours on a small machine; the judge's cost
does not depend on where the rows came from.  This script takes a finished run of a config
(by default the example's, ``reports/example-fighter``), copies its loadings K times under new
ids (``<config_id>-<k>``) into a new run folder whose frequencies.parquet and flutter.parquet
are partitioned datasets (:class:`sweep.io.dataset.DatasetWriter`, one file per (case,
batch), batches of ``--batch`` loadings), writes configurations.parquet to match, and then runs
the judge stage on it in a fresh process, printing its time and its peak resident memory
(:class:`sweep.runner.judge.StagePeak`).  With ``--report`` it then times ``sweep report`` too.

    python scripts/judge_at_scale.py --loadings 1000000 --out /tmp/judge-1e6
    python scripts/judge_at_scale.py --out /tmp/judge-1e6 --judge-only      # again, on the same folder

The run folder also gets a run.json (the source run's, with the counts and tables of the copy),
so that ``sweep report`` can read it.
"""

from __future__ import annotations

import argparse
import json
import resource
import shutil
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

ROOT = Path(__file__).resolve().parents[1]


def _suffixed(t: pa.Table, suffix: str) -> pa.Table:
    i = t.schema.get_field_index("config_id")
    ids = pc.binary_join_element_wise(t.column(i).cast(pa.string()), pa.scalar(suffix), "")
    return t.set_column(i, t.schema.field(i), ids.cast(t.schema.field(i).type))


def build(source: Path, out: Path, loadings: int, batch: int) -> dict:
    """The copied run folder; returns its counts."""
    from sweep.io.dataset import DatasetWriter
    from sweep.io.results import write_table

    conf = pq.read_table(source / "configurations.parquet")
    ids = conf.column("config_id").to_pylist()
    n0 = len(ids)
    copies = max(1, -(-loadings // n0))
    per_copy = -(-n0 // batch)
    batches = copies * per_copy
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    run = json.loads((source / "run.json").read_text())
    cases = list(run["cases"])
    slices = [ids[j * batch : (j + 1) * batch] for j in range(per_copy)]
    t0 = time.perf_counter()
    for name in ("frequencies", "flutter"):
        path = source / f"{name}.parquet"
        if not path.exists():
            continue
        whole = pq.read_table(path)
        schema = whole.schema
        pieces = {}
        for case in cases:
            rows = whole.filter(pc.equal(whole.column("case").cast(pa.string()), case))
            cid = rows.column("config_id").cast(pa.string())
            for j, members in enumerate(slices):
                pieces[case, j] = rows.filter(pc.is_in(cid, pa.array(members)))
        del whole
        w = DatasetWriter(out / f"{name}.parquet", schema, name, tuple(cases), batches)
        for case in cases:
            for k in range(copies):
                for j in range(per_copy):
                    w.write(_suffixed(pieces[case, j], f"-{k}").cast(schema), case, k * per_copy + j)
        w.close()
        print(f"{name}: {batches * len(cases)} files ({time.perf_counter() - t0:.0f} s)", flush=True)
    write_table(pa.concat_tables([_suffixed(conf, f"-{k}") for k in range(copies)]), out / "configurations.parquet")
    for name in ("audit.parquet", "flutter_audit.parquet", "vg.parquet"):
        if (source / name).exists():
            shutil.copy(source / name, out / name)
    n = copies * n0
    return {"loadings": n, "copies": copies, "batches": batches, "cases": cases}


def judge(config: Path, out: Path) -> dict:
    """The judge stage on the folder ``out``, in this process: seconds and peak RSS (MB)."""
    import pandas as pd

    from sweep.inputs.config import load_config
    from sweep.records import CheckVerdict  # noqa: F401  (imports before the measurement)
    from sweep.runner.judge import StagePeak, judge_stage

    cfg = load_config(config)
    run = json.loads((out / "run.json").read_text()) if (out / "run.json").exists() else None
    conf_schema = pq.read_schema(out / "configurations.parquet")
    stations = [s for s in cfg.options if s in conf_schema.names]
    count = pq.ParquetFile(out / "configurations.parquet").metadata.num_rows
    cases = run["cases"] if run else list(cfg.cases)
    base = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    peak = StagePeak()
    t0 = time.perf_counter()
    j = judge_stage(out, cfg.checks, cases, count, cfg.flutter, stations)
    seconds = time.perf_counter() - t0
    peak.stop()
    clear = pq.ParquetFile(out / "clearance.parquet").metadata.num_rows
    del pd
    if run is not None:  # the copy's run.json gets the judge's figures, as sweep run writes them
        run["checks"] = [c.to_dict() for c in j.checks]
        run["violations"] = j.violations
        if j.flutter is not None:
            run["flutter"] = j.flutter.to_dict()
        (out / "run.json").write_text(json.dumps(run, indent=1))
    return {
        "judge_s": seconds,
        "judge_peak_rss_mb": peak.mb,
        "rss_before_mb": base,
        "loadings": count,
        "clearance_rows": clear,
        "violations": j.violations,
        "flutter_rows": j.flutter.rows if j.flutter else None,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--config", type=Path, default=ROOT / "configs" / "example-fighter.toml")
    ap.add_argument("--source", type=Path, default=ROOT / "reports" / "example-fighter")
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument("--loadings", type=int, default=1_000_000)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--judge-only", action="store_true", help="judge an existing copy (a fresh process)")
    ap.add_argument("--in-process", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--report-in-process", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--report", action="store_true", help="then time sweep report on it")
    a = ap.parse_args(argv)
    if a.in_process:
        print(json.dumps(judge(a.config, a.out)))
        return 0
    if a.report_in_process:
        print(json.dumps(report(a.config, a.out)))
        return 0
    if not a.judge_only:
        info = build(a.source, a.out, a.loadings, a.batch)
        run = json.loads((a.source / "run.json").read_text())
        run["configurations"] = info["loadings"]
        run["batch_size"] = a.batch
        (a.out / "run.json").write_text(json.dumps(run, indent=1))
        print(json.dumps(info))
    cmd = [sys.executable, __file__, "--in-process", "--config", str(a.config), "--out", str(a.out)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    sys.stderr.write(r.stderr)
    print(r.stdout.strip())
    if r.returncode or not a.report:
        return r.returncode
    tables(a.out)
    cmd = [sys.executable, __file__, "--report-in-process", "--config", str(a.config), "--out", str(a.out)]
    r = subprocess.run(cmd, capture_output=True, text=True, check=False)
    sys.stderr.write(r.stderr)
    print(r.stdout.strip())
    return r.returncode


def tables(out: Path) -> None:
    """run.json's ``tables`` of the copy (its folders' manifests, its files' bytes), so that
    ``sweep report`` verifies the copy as it would a run's own folder."""
    from sweep.runner.summary import table_checksums

    run = json.loads((out / "run.json").read_text())
    names = [n for n in run["tables"] if (out / n).exists()]
    got = table_checksums(out, names)
    run["tables"] = {k: {"bytes": v.bytes, "sha256": v.sha256, "files": v.files} for k, v in got.items()}
    (out / "run.json").write_text(json.dumps(run, indent=1))


def report(config: Path, out: Path) -> dict:
    """``sweep report`` of the copy in this process: seconds, peak RSS (MB), page bytes."""
    from sweep.inputs.config import load_config
    from sweep.report import write_report

    text = config.read_text()
    db = (config.parent / "..").resolve() / "databases" / "example-fighter.toml"
    text = text.replace('name = "example-fighter"', f'name = "{out.name}"\nreports = "{out.parent}"', 1)
    text = text.replace('database = "databases/example-fighter.toml"', f'database = "{db}"', 1)
    tmp = out.parent / f"{out.name}.toml"
    tmp.write_text(text)
    cfg = load_config(tmp)
    peak = None
    from sweep.runner.judge import StagePeak

    peak = StagePeak()
    t0 = time.perf_counter()
    page = write_report(cfg)
    seconds = time.perf_counter() - t0
    peak.stop()
    return {"report_s": seconds, "report_peak_rss_mb": peak.mb, "page_bytes": page.stat().st_size}


if __name__ == "__main__":
    raise SystemExit(main())
