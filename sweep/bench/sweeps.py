"""Sweep section of ``make bench``: ``sweep run --fresh`` of the bench configs on 2 workers
against raw LAPACK dsygvd on the same coupled matrices in 2 processes.  The profile part
(:mod:`sweep.bench.profile`) reuses these measurements."""

from __future__ import annotations

import platform
import statistics
import time

import numpy as np
from scipy.linalg import lapack

from sweep.bench.common import commit as _commit

__all__ = ["coupled_matrices", "raw_dsygvd", "space_sample", "sweep_benchmark", "sweep_markdown"]


def space_sample(prep, count: int) -> tuple[list[str], np.ndarray]:
    """About ``count`` configurations spread evenly over ``prep``'s whole loading space
    (every k-th in enumeration order, k = size // count), as (config IDs, store codes)."""
    stride = max(1, prep.space.count() // max(int(count), 1))
    ids: list[str] = []
    codes = []
    seen = 0
    for batch in prep.space.iter_batches(65536):
        pick = np.nonzero((seen + np.arange(len(batch))) % stride == 0)[0]
        seen += len(batch)
        if pick.size:
            ids += list(prep.space.config_ids(batch[pick]))
            codes.append(prep.encode(batch[pick]))
    return ids, np.vstack(codes)


def coupled_matrices(cp, codes: np.ndarray) -> list[tuple[np.ndarray, np.ndarray]]:
    """(M_c, K_c as a full matrix) of Eq. 18 for each configuration of ``codes``: what
    raw dsygvd is given (:func:`raw_dsygvd`)."""
    mats = []
    for c in codes:
        M, K, _ = cp.assemble(c)
        mats.append((M, np.diag(K)))
    return mats


def raw_dsygvd(mats) -> float:
    """Seconds of LAPACK dsygvd alone on each (M, K) of ``mats``, BLAS on one thread."""
    return raw_dsygvd_times(mats)[0]


def raw_dsygvd_times(mats) -> tuple[float, float]:
    """(wall seconds, CPU seconds of this thread) of LAPACK dsygvd alone on each (M, K)
    of ``mats``, BLAS on one thread.  The CPU time is what other processes sharing the
    cores do not inflate, comparable with a sweep's ``worker_cpu_s``."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1):
        t0, c0 = time.perf_counter(), time.thread_time()
        for M, K in mats:
            lapack.dsygvd(K, M)
        return time.perf_counter() - t0, time.thread_time() - c0


def sweep_benchmark(config: str, repeats: int = 3, jobs: int = 2, raw_sample: int = 4000) -> dict:
    """End-to-end sweep throughput in a fresh process (``sweep run --fresh``
    with ``jobs`` workers; enumeration, Parquet parts, merge included) and
    the raw dsygvd rate on the same problem sizes in ``jobs`` processes,
    measured in this run.  Medians of ``repeats``."""
    import json
    import subprocess
    import sys

    from joblib import Parallel, delayed

    from sweep.inputs.config import load_config
    from sweep.runner.prepare import prepare

    load_start = _load()
    cfg = load_config(config)
    prep = prepare(cfg, announce=lambda *_: None)
    runs = []
    for _ in range(repeats):
        r = subprocess.run(
            [sys.executable, "-m", "sweep.cli", "run", config, "--fresh", "-q", "--jobs", str(jobs)],
            capture_output=True,
            text=True,
        )
        if r.returncode not in (0, 3):
            raise RuntimeError(f"sweep run {config} failed: {r.stderr.strip()}")
        runs.append(json.loads((cfg.out_dir / "run.json").read_text()))
    # raw LAPACK on the coupled matrices of configurations spread evenly over the same
    # space (the enumeration order is not random: the first configurations of a space
    # can be cheaper than its average, by half on bench-1e4)
    cp = prep.db.coupler(prep.cases[0])
    _, codes = space_sample(prep, raw_sample)
    mats = coupled_matrices(cp, codes)
    halves = [mats[i::jobs] for i in range(jobs)]
    raw: list[float] = []
    raw_cpu: list[float] = []  # CPU seconds per configuration
    with Parallel(n_jobs=jobs, backend="loky") as par:
        par(delayed(raw_dsygvd)(h[:8]) for h in halves)  # warm the workers
        for _ in range(repeats):
            # each worker times its own LAPACK loop (shipping the matrices is not
            # counted); the processes run on their own cores, so the 2-process
            # rate is N over the slowest worker's loop
            loops = par(delayed(raw_dsygvd_times)(h) for h in halves)
            raw.append(len(mats) / max(w for w, _ in loops))
            raw_cpu.append(sum(c for _, c in loops) / len(mats))
    # a loading given its mirror image's rows is delivered but not eigensolved: the ratio
    # to raw LAPACK counts eigensolutions only
    solve_rates = [
        r["throughput_configurations_per_s"] * (1 - r.get("mirror_copies", 0) / r["configurations"]) for r in runs
    ]
    delivered = [r["throughput_configurations_per_s"] for r in runs]
    # CPU seconds per eigensolved configuration-case in the workers (the whole task: coupling,
    # labels, energies, Parquet parts), which the load of other processes does not inflate
    eigensolved = [r["solved_this_run"] * (1 - r.get("mirror_copies", 0) / r["configurations"]) for r in runs]
    sweep_cpu = [r["timings_s"]["worker_cpu_s"] / max(n, 1) for r, n in zip(runs, eigensolved, strict=True)]
    total = [r["configurations"] * len(r["cases"]) / r["timings_s"]["total_s"] for r in runs]
    sizes = np.array([M.shape[0] for M, _ in mats])
    return {
        "config": config,
        "configurations": runs[0]["configurations"],
        "cases": runs[0]["cases"],
        "repeats": repeats,
        "jobs": jobs,
        "coupled_size_median": int(np.median(sizes)),
        "sweep_solve_rate": statistics.median(solve_rates),
        "sweep_delivered_rate": statistics.median(delivered),
        "mirror_copies": runs[0].get("mirror_copies", 0),
        "enumerate_s": statistics.median([r["timings_s"]["enumerate_s"] for r in runs]),
        "sweep_total_rate": statistics.median(total),
        "raw_rate": statistics.median(raw),
        "ratio": statistics.median(solve_rates) / statistics.median(raw),
        "sweep_cpu_ms": 1e3 * statistics.median(sweep_cpu),
        "raw_cpu_ms": 1e3 * statistics.median(raw_cpu),
        "cpu_ratio": statistics.median(raw_cpu) / statistics.median(sweep_cpu),
        "load": (load_start, _load()),
        "total_s": statistics.median([r["timings_s"]["total_s"] for r in runs]),
        "solve_s": statistics.median([r["timings_s"]["solve_s"] for r in runs]),
        "worker_busy_s": statistics.median([r["timings_s"].get("worker_busy_s", float("nan")) for r in runs]),
        "solved": runs[0]["solved_this_run"],
        "peak_rss_main_mb": max(r["peak_rss_mb"]["main"] for r in runs),
        "peak_rss_worker_mb": max(r["peak_rss_mb"]["worker"] for r in runs),
    }


def _load() -> float:
    """The 1-minute load average (``os.getloadavg``), or NaN where it is not known."""
    import os

    try:
        return os.getloadavg()[0]
    except OSError:
        return float("nan")


def sweep_markdown(results: list[dict], command: str) -> str:
    lines = [
        "## Sweep end to end (2 worker processes)",
        "",
        f"Command: `{command}` at commit {_commit()} on {platform.node()} ({platform.machine()}), "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "Each sweep runs in a fresh process (`sweep run CONFIG --fresh --jobs 2`); its rate is configuration-cases",
        "solved per second of the solve phase (batched coupling, labels, energies, Parquet parts).  The raw rate is",
        "LAPACK dsygvd alone on the coupled matrices (K_c, M_c) of 4000 configurations spread evenly over the same",
        "space, in 2 processes,",
        "each timing only its own dsygvd loop (nothing else counted), measured in the same run.  Medians of the",
        "repeats; peak RSS (main process / largest worker) is the largest over the repeats.  On the whole aircraft",
        "(station pairs) a loading whose mirror image is also in the space takes that image's rows, mirrored:",
        "the sweep rate counts eigensolved loadings only, the delivered rate every loading written.",
        "The CPU columns divide the workers' CPU time (`worker_cpu_s` of run.json: the whole task, coupling,",
        "labels, energies and Parquet parts) and raw dsygvd's own thread CPU time by the configurations solved;",
        "their ratio is the figure that other processes sharing the 2 cores do not move, while the wall-clock",
        "rates are measured minutes apart and each carries the load of its moment (load average, 1 min, at the",
        "start of the config's runs and after its raw measurement, in the last column).",
        "",
        "| config | configurations x cases | mirror copies | coupled size (median) | sweep rate (eigensolved) | "
        "delivered rate | raw dsygvd rate | sweep / raw | configurations.parquet | end to end (with enumeration, "
        "merge, audit) | peak RSS main / worker | CPU per configuration, sweep / raw | **sweep / raw (CPU)** | load |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in results:
        lines.append(
            f"| {r['config']} | {r['configurations']} x {len(r['cases'])} | {r['mirror_copies']} | "
            f"{r['coupled_size_median']} | "
            f"{r['sweep_solve_rate']:.0f} /s | {r['sweep_delivered_rate']:.0f} /s | "
            f"{r['raw_rate']:.0f} /s | **{r['ratio']:.2f}** | {r['enumerate_s']:.1f} s | {r['sweep_total_rate']:.0f} "
            f"/s ({r['total_s']:.1f} s) | "
            f"{r['peak_rss_main_mb']:.0f} MB / {r['peak_rss_worker_mb']:.0f} MB | "
            f"{r['sweep_cpu_ms']:.3f} / {r['raw_cpu_ms']:.3f} ms | **{r['cpu_ratio']:.2f}** | "
            f"{r['load'][0]:.1f}, {r['load'][1]:.1f} |"
        )
    worst = min(r["ratio"] for r in results)
    best = max(r["ratio"] for r in results)
    cworst = min(r["cpu_ratio"] for r in results)
    cbest = max(r["cpu_ratio"] for r in results)
    verdict = (
        f"The sweep reaches {worst:.2f}-{best:.2f} of the raw rate in wall-clock terms and {cworst:.2f}-{cbest:.2f} "
        "in CPU time (issue 27's goal: 1.2); the section 'Where a configuration's "
        "time goes' splits a configuration's cost into the worker's parts and what lies outside them.  A 10^4 "
        "sweep's solve phase lasts a few seconds and also carries the workers' one-off start (opening the "
        "database, building the couplers, their first calls)."
    )
    if cworst >= 1.0:
        verdict += (
            "  The sweep runs faster than raw dsygvd: the coupling condenses the rigid-body coordinates and solves "
            "the standard symmetric problem left for the kept modes only (sweep/modes/kept.py: a stacked kernel "
            "for condensed orders 16-89, dsyevr from 90), cheaper than dsygvd's every eigenpair of the "
            "generalized problem."
        )
    lines += ["", verdict]
    half = [r for r in results if not r["mirror_copies"]]  # the same half-aircraft model at two sizes
    if len(half) > 1:
        lo, hi = min(half, key=lambda r: r["configurations"]), max(half, key=lambda r: r["configurations"])
        lines.append(
            "Peak memory: the enumeration streams, parts are written per batch and merged one at a time; from "
            f"{lo['configurations']} to {hi['configurations']} configurations "
            f"({hi['configurations'] / lo['configurations']:.0f} times more) "
            f"the main process grows {hi['peak_rss_main_mb'] / lo['peak_rss_main_mb']:.2f} times, the largest worker "
            f"{hi['peak_rss_worker_mb'] / lo['peak_rss_worker_mb']:.2f} times."
        )
    lines.append("")
    return "\n".join(lines)
