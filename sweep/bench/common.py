"""What every benchmark shares: medians of repeats, random loadings, the commit and BLAS
measured, and writing a section of BENCHMARKS.md in place."""

from __future__ import annotations

import statistics
import time
from pathlib import Path

import numpy as np
from threadpoolctl import threadpool_info

__all__ = ["median_time", "random_codes", "commit", "blas", "replace_section", "seconds", "fixed_condition"]


def fixed_condition(spec, machs):
    """The first fixed-Mach flight condition of a [flutter] spec; for a spec of envelope
    altitudes only (matched conditions), the first altitude at the database's Mach number
    ``machs`` nearest 0.8 (the one-condition benchmarks time a fixed Mach number)."""
    from dataclasses import replace

    for c in spec.conditions:
        if c.mach is not None:
            return c
    c = spec.conditions[0]
    m = float(min(machs, key=lambda x: abs(x - 0.8)))
    return replace(c, name=f"M{m:g} ISA {c.altitude_m:g} m", mach=m, speed_of_sound_m_s=None)


def median_time(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return statistics.median(times)


def random_codes(coupler, count: int, seed: int) -> np.ndarray:
    rng = np.random.default_rng(seed)
    codes = np.empty((count, coupler.S), dtype=np.int64)
    for si, st in enumerate(coupler.stations):
        codes[:, si] = rng.choice(np.array([-1] + coupler.fits[st]), count)
    return codes


def commit() -> str:
    """The git commit measured (with '+changes' when the tree is dirty), or '?'."""
    import subprocess

    try:
        rev = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"], capture_output=True, text=True, check=True
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "status", "--porcelain", "--untracked-files=no", "--", ".", ":!BENCHMARKS.md"],
            capture_output=True,
            text=True,
        ).stdout.strip()  # the file being written does not count
        return rev + ("+changes" if dirty else "")
    except (OSError, subprocess.CalledProcessError):
        return "?"


def blas() -> str:
    return ", ".join(
        f"{i['internal_api']} {i.get('version', '')} ({i['num_threads']} thread)" for i in threadpool_info()
    )


def replace_section(path: Path, heading: str, text: str) -> None:
    """Replace the section starting at ``heading`` (up to the next '## ') or append it;
    the replaced section ends in one blank line before the heading that follows it."""
    old = (
        path.read_text()
        if path.exists()
        else "# Benchmarks\n\nMeasured with `make bench`; every figure is a ratio measured side by side in one run.\n\n"
    )
    start = old.find(heading)
    if start < 0:
        new = old.rstrip("\n") + "\n\n" + text
    else:
        nxt = old.find("\n## ", start + len(heading))
        new = old[:start] + (text.rstrip("\n") + "\n\n" + old[nxt + 1 :] if nxt >= 0 else text)
    from sweep.io.atomic import write_text

    write_text(path, new)


def seconds(x: float | None) -> str:
    return "-" if x is None else f"{x:.1f} s"
